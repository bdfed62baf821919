//! Two-node Timoshenko shaft element (Nelson 1980; Friswell et al. 2010, ch. 5).
//!
//! Each node carries `[x, y, theta_x, theta_y]`. The element is built from the
//! planar Timoshenko matrices of the two bending planes: in the x-z plane the
//! slope is `du/dz = theta_y`, in the y-z plane `dv/dz = -theta_x` (right-hand
//! rotations), so the y-z plane enters with a sign flip on its rotations.

use nalgebra::{SMatrix, SVector};

/// 8x8 element matrix in the DOF order `[x1 y1 tx1 ty1 x2 y2 tx2 ty2]`.
pub type Mat8 = SMatrix<f64, 8, 8>;
type Mat4 = SMatrix<f64, 4, 4>;

/// Diameters at the right end of a tapered element (m); the left end's
/// are the section's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taper {
    /// Outer diameter at the right end (m).
    pub outer_diameter_m: f64,
    /// Inner diameter at the right end (m).
    pub inner_diameter_m: f64,
}

/// Cross-section and material of one shaft element (SI): uniform, or
/// tapered with radii varying linearly to `taper`'s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSection {
    /// Element length (m).
    pub length_m: f64,
    /// Outer diameter (m), at the left end if tapered.
    pub outer_diameter_m: f64,
    /// Inner diameter (m), at the left end if tapered; 0 for a solid shaft.
    pub inner_diameter_m: f64,
    /// Young's modulus (Pa).
    pub youngs_modulus_pa: f64,
    /// Shear modulus (Pa).
    pub shear_modulus_pa: f64,
    /// Density (kg/m^3).
    pub density_kg_per_m3: f64,
    /// Shear correction factor kappa; `f64::INFINITY` gives Euler-Bernoulli.
    pub shear_factor: f64,
    /// The right end's diameters, for a tapered element.
    pub taper: Option<Taper>,
}

/// How area and inertia vary along a tapered element, as polynomials in
/// xi = z / L: A = A_l (1 + a1 xi + b1 xi^2), I = I_l (1 + a2 xi + b2 xi^2 +
/// gamma xi^3 + delta xi^4) (linear radii; ROSS's ShaftElement notation).
/// All zero for a uniform element.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Variation {
    a1: f64,
    b1: f64,
    a2: f64,
    b2: f64,
    gamma: f64,
    delta: f64,
}

impl BeamSection {
    fn right(&self) -> (f64, f64) {
        self.taper
            .map_or((self.outer_diameter_m, self.inner_diameter_m), |t| {
                (t.outer_diameter_m, t.inner_diameter_m)
            })
    }
    fn left_area_m2(&self) -> f64 {
        std::f64::consts::PI / 4.0 * (self.outer_diameter_m.powi(2) - self.inner_diameter_m.powi(2))
    }
    fn left_inertia_m4(&self) -> f64 {
        std::f64::consts::PI / 64.0
            * (self.outer_diameter_m.powi(4) - self.inner_diameter_m.powi(4))
    }
    fn variation(&self) -> Variation {
        let Some(t) = self.taper else {
            return Variation::default();
        };
        let pi = std::f64::consts::PI;
        let (roj, rij) = (self.outer_diameter_m / 2.0, self.inner_diameter_m / 2.0);
        let (dro, dri) = (
            t.outer_diameter_m / 2.0 - roj,
            t.inner_diameter_m / 2.0 - rij,
        );
        let (a, i) = (self.left_area_m2(), self.left_inertia_m4());
        Variation {
            a1: 2.0 * pi * (roj * dro - rij * dri) / a,
            b1: pi * (dro.powi(2) - dri.powi(2)) / a,
            a2: pi * (roj.powi(3) * dro - rij.powi(3) * dri) / i,
            b2: 3.0 * pi * (roj.powi(2) * dro.powi(2) - rij.powi(2) * dri.powi(2)) / (2.0 * i),
            gamma: pi * (roj * dro.powi(3) - rij * dri.powi(3)) / i,
            delta: pi * (dro.powi(4) - dri.powi(4)) / (4.0 * i),
        }
    }
    /// Cross-section area at mid-length (m^2).
    pub fn area_m2(&self) -> f64 {
        let v = self.variation();
        self.left_area_m2() * (1.0 + 0.5 * v.a1 + 0.25 * v.b1)
    }
    /// Second moment of area about a diameter at mid-length (m^4).
    pub fn inertia_m4(&self) -> f64 {
        let v = self.variation();
        self.left_inertia_m4()
            * (1.0 + 0.5 * v.a2 + 0.25 * v.b2 + 0.125 * v.gamma + 0.0625 * v.delta)
    }
    /// Mass of the element (kg): a hollow frustum when tapered.
    pub fn mass_kg(&self) -> f64 {
        let (odr, idr) = self.right();
        let (odl, idl) = (self.outer_diameter_m, self.inner_diameter_m);
        let outer = odl * odl + odl * odr + odr * odr;
        let inner = idl * idl + idl * idr + idr * idr;
        self.density_kg_per_m3 * std::f64::consts::PI * self.length_m / 12.0 * (outer - inner)
    }
    /// Shear-deformation parameter Phi = 12 E I / (kappa G A L^2), with the
    /// mid-length section.
    pub fn phi(&self) -> f64 {
        if self.shear_factor.is_infinite() {
            return 0.0;
        }
        12.0 * self.youngs_modulus_pa * self.inertia_m4()
            / (self.shear_factor * self.shear_modulus_pa * self.area_m2() * self.length_m.powi(2))
    }
    /// The section of the part from `t0` to `t1` (fractions of the length)
    /// of this element: a mesh refinement of a tapered element tapers each part.
    pub fn part(&self, t0: f64, t1: f64) -> BeamSection {
        let (odr, idr) = self.right();
        let at = |t: f64| {
            (
                self.outer_diameter_m + t * (odr - self.outer_diameter_m),
                self.inner_diameter_m + t * (idr - self.inner_diameter_m),
            )
        };
        let ((o0, i0), (o1, i1)) = (at(t0), at(t1));
        BeamSection {
            length_m: self.length_m * (t1 - t0),
            outer_diameter_m: o0,
            inner_diameter_m: i0,
            taper: self.taper.map(|_| Taper {
                outer_diameter_m: o1,
                inner_diameter_m: i1,
            }),
            ..*self
        }
    }
}

/// Cowper's (1966) shear coefficient of a hollow circular section with
/// inner/outer diameter ratio `r` and Poisson ratio `nu`, as ROSS uses it
/// (with the element's mean diameters).
pub fn cowper_shear_factor(r: f64, nu: f64) -> f64 {
    let r2 = r * r;
    let r12 = (1.0 + r2).powi(2);
    6.0 * r12 * (1.0 + nu) / (r12 * (7.0 + 6.0 * nu) + r2 * (20.0 + 12.0 * nu))
}

/// Hutchinson's (2001) shear coefficient of a hollow circular section
/// (J. Appl. Mech. 68, 87-92): with outer and inner radii `a`, `b`,
/// `6 (a^2 + b^2)^2 (1 + nu)^2 / [7 a^4 + 34 a^2 b^2 + 7 b^4
/// + nu (12 a^4 + 48 a^2 b^2 + 12 b^4) + nu^2 (4 a^4 + 16 a^2 b^2 + 4 b^4)]`,
/// here in the ratio `r = b / a`. A solid circle gets
/// `6 (1 + nu)^2 / (7 + 12 nu + 4 nu^2)` (0.925 at nu = 0.3), a thin tube
/// `(1 + nu) / (2 + nu)`.
pub fn hutchinson_shear_factor(r: f64, nu: f64) -> f64 {
    (1.0 + nu) * ross_hutchinson_shear_factor(r, nu)
}

/// What ROSS 2.3 computes under the name "hutchinson": Hutchinson's
/// formula with one factor `(1 + nu)` of the numerator missing (0.712
/// for a solid circle at nu = 0.3, against the published 0.925). The ROSS
/// import uses it (`shear_method = "ross_hutchinson"`) so that ROSS's
/// rotors keep ROSS's numbers.
pub fn ross_hutchinson_shear_factor(r: f64, nu: f64) -> f64 {
    let r2 = r * r;
    let r12 = (1.0 + r2).powi(2);
    6.0 * r12 * (1.0 + nu)
        / (r12 * (7.0 + 12.0 * nu + 4.0 * nu * nu) + 4.0 * r2 * (5.0 + 6.0 * nu + 2.0 * nu * nu))
}

/// Planar DOFs `[w1, phi1, w2, phi2]` of each bending plane inside the 8x8 order,
/// with the sign that maps the planar slope onto the node rotation.
const PLANE_U: ([usize; 4], [f64; 4]) = ([0, 3, 4, 7], [1.0, 1.0, 1.0, 1.0]);
const PLANE_V: ([usize; 4], [f64; 4]) = ([1, 2, 5, 6], [1.0, -1.0, 1.0, -1.0]);

fn place(
    out: &mut Mat8,
    rows: ([usize; 4], [f64; 4]),
    cols: ([usize; 4], [f64; 4]),
    p: &Mat4,
    scale: f64,
) {
    for i in 0..4 {
        for j in 0..4 {
            out[(rows.0[i], cols.0[j])] += scale * rows.1[i] * cols.1[j] * p[(i, j)];
        }
    }
}

fn both_planes(p: &Mat4) -> Mat8 {
    let mut out = Mat8::zeros();
    place(&mut out, PLANE_U, PLANE_U, p, 1.0);
    place(&mut out, PLANE_V, PLANE_V, p, 1.0);
    out
}

fn symmetric4(upper: [[f64; 4]; 4]) -> Mat4 {
    let mut m = Mat4::zeros();
    for i in 0..4 {
        for j in i..4 {
            m[(i, j)] = upper[i][j];
            m[(j, i)] = upper[i][j];
        }
    }
    m
}

// The planar matrices below are those of ROSS's ShaftElement (after
// Greenhill, Bickford and Nelson's tapered Timoshenko element), in the x-z
// plane's DOFs [x1, theta_y1, x2, theta_y2]. With no taper they are the
// textbook uniform element's (Friswell et al. 2010, section 5.4).

fn planar_stiffness(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let Variation {
        a1,
        b1,
        a2,
        b2,
        gamma: g,
        delta: d,
    } = s.variation();
    let k1 = 1260.0 + 630.0 * a2 + 504.0 * b2 + 441.0 * g + 396.0 * d;
    let shear = f * (105.0 * a2 + 105.0 * b2 + 94.5 * g + 84.0 * d);
    let k2 = (630.0 + 210.0 * a2 + 147.0 * b2 + 126.0 * g + 114.0 * d - shear) * l;
    let k3 = (630.0 + 420.0 * a2 + 357.0 * b2 + 315.0 * g + 282.0 * d + shear) * l;
    let f2 = f * f;
    let k4 = (420.0
        + 210.0 * f
        + 105.0 * f2
        + a2 * (105.0 + 52.5 * f2)
        + b2 * (56.0 - 35.0 * f + 35.0 * f2)
        + g * (42.0 - 42.0 * f + 26.25 * f2)
        + d * (36.0 - 42.0 * f + 21.0 * f2))
        * l
        * l;
    let k5 = (210.0 - 210.0 * f - 105.0 * f2
        + a2 * (105.0 - 105.0 * f - 52.5 * f2)
        + b2 * (91.0 - 70.0 * f - 35.0 * f2)
        + g * (84.0 - 52.5 * f - 26.25 * f2)
        + d * (78.0 - 42.0 * f - 21.0 * f2))
        * l
        * l;
    let k6 = (420.0
        + 210.0 * f
        + 105.0 * f2
        + a2 * (315.0 + 210.0 * f + 52.5 * f2)
        + b2 * (266.0 + 175.0 * f + 35.0 * f2)
        + g * (231.0 + 147.0 * f + 26.25 * f2)
        + d * (204.0 + 126.0 * f + 21.0 * f2))
        * l
        * l;
    let k7 = 12.0 + 6.0 * a1 + 4.0 * b1;
    let k8 = (6.0 + 3.0 * a1 + 2.0 * b1) * l;
    let k9 = (3.0 + 1.5 * a1 + b1) * l * l;
    let bending = symmetric4([
        [k1, k2, -k1, k3],
        [0.0, k4, -k2, k5],
        [0.0, 0.0, k1, -k3],
        [0.0, 0.0, 0.0, k6],
    ]) * (s.left_inertia_m4() / 105.0);
    let shearing = symmetric4([
        [k7, k8, -k7, k8],
        [0.0, k9, -k8, k9],
        [0.0, 0.0, k7, -k8],
        [0.0, 0.0, 0.0, k9],
    ]) * (s.inertia_m4() * f * s.left_area_m2() / s.area_m2());
    (bending + shearing) * (s.youngs_modulus_pa / (l.powi(3) * (1.0 + f).powi(2)))
}

fn planar_translational_mass(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let f2 = f * f;
    let Variation { a1, b1, .. } = s.variation();
    let m1 = (468.0 + 882.0 * f + 420.0 * f2)
        + a1 * (108.0 + 210.0 * f + 105.0 * f2)
        + b1 * (38.0 + 78.0 * f + 42.0 * f2);
    let m2 = ((66.0 + 115.5 * f + 52.5 * f2)
        + a1 * (21.0 + 40.5 * f + 21.0 * f2)
        + b1 * (8.5 + 18.0 * f + 10.5 * f2))
        * l;
    let m3 = (162.0 + 378.0 * f + 210.0 * f2)
        + a1 * (81.0 + 189.0 * f + 105.0 * f2)
        + b1 * (46.0 + 111.0 * f + 63.0 * f2);
    let m4 = ((39.0 + 94.5 * f + 52.5 * f2)
        + a1 * (18.0 + 40.5 * f + 21.0 * f2)
        + b1 * (9.5 + 21.0 * f + 10.5 * f2))
        * l;
    let m5 = ((12.0 + 21.0 * f + 10.5 * f2)
        + a1 * (4.5 + 9.0 * f + 5.25 * f2)
        + b1 * (2.0 + 4.5 * f + 3.0 * f2))
        * l
        * l;
    let m6 = ((39.0 + 94.5 * f + 52.5 * f2)
        + a1 * (21.0 + 54.0 * f + 31.5 * f2)
        + b1 * (12.5 + 34.5 * f + 21.0 * f2))
        * l;
    let m7 = ((9.0 + 21.0 * f + 10.5 * f2)
        + a1 * (4.5 + 10.5 * f + 5.25 * f2)
        + b1 * (2.5 + 6.0 * f + 3.0 * f2))
        * l
        * l;
    let m8 = (468.0 + 882.0 * f + 420.0 * f2)
        + a1 * (360.0 + 672.0 * f + 315.0 * f2)
        + b1 * (290.0 + 540.0 * f + 252.0 * f2);
    let m9 = ((66.0 + 115.5 * f + 52.5 * f2)
        + a1 * (45.0 + 75.0 * f + 31.5 * f2)
        + b1 * (32.5 + 52.5 * f + 21.0 * f2))
        * l;
    let m10 = ((12.0 + 21.0 * f + 10.5 * f2)
        + a1 * (7.5 + 12.0 * f + 5.25 * f2)
        + b1 * (5.0 + 7.5 * f + 3.0 * f2))
        * l
        * l;
    symmetric4([
        [m1, m2, m3, -m4],
        [0.0, m5, m6, -m7],
        [0.0, 0.0, m8, -m9],
        [0.0, 0.0, 0.0, m10],
    ]) * (s.density_kg_per_m3 * s.left_area_m2() * l / (1260.0 * (1.0 + f).powi(2)))
}

/// Rotary-inertia mass of one plane: rho I times the integral of the
/// rotation shape functions' products.
fn planar_rotary_mass(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let f2 = f * f;
    let Variation {
        a2,
        b2,
        gamma: g,
        delta: d,
        ..
    } = s.variation();
    let m11 = 252.0 + 126.0 * a2 + 72.0 * b2 + 45.0 * g + 30.0 * d;
    let m12 = (21.0 - 105.0 * f
        + a2 * (21.0 - 42.0 * f)
        + b2 * (15.0 - 21.0 * f)
        + g * (10.5 - 12.0 * f)
        + d * (7.5 - 7.5 * f))
        * l;
    let m13 = (21.0
        - 105.0 * f
        - 63.0 * a2 * f
        - b2 * (6.0 + 42.0 * f)
        - g * (7.5 + 30.0 * f)
        - d * (7.5 + 22.5 * f))
        * l;
    let m14 = (28.0
        + 35.0 * f
        + 70.0 * f2
        + a2 * (7.0 - 7.0 * f + 17.5 * f2)
        + b2 * (4.0 - 7.0 * f + 7.0 * f2)
        + g * (2.75 - 5.0 * f + 3.5 * f2)
        + d * (2.0 - 3.5 * f + 2.0 * f2))
        * l
        * l;
    let m15 = (7.0 + 35.0 * f - 35.0 * f2
        + a2 * (3.5 + 17.5 * f - 17.5 * f2)
        + b2 * (3.0 + 10.5 * f - 10.5 * f2)
        + g * (2.75 + 7.0 * f - 7.0 * f2)
        + d * (2.5 + 5.0 * f - 5.0 * f2))
        * l
        * l;
    let m16 = (28.0
        + 35.0 * f
        + 70.0 * f2
        + a2 * (21.0 + 42.0 * f + 52.5 * f2)
        + b2 * (18.0 + 42.0 * f + 42.0 * f2)
        + g * (16.25 + 40.0 * f + 35.0 * f2)
        + d * (15.0 + 37.5 * f + 30.0 * f2))
        * l
        * l;
    symmetric4([
        [m11, m12, -m11, m13],
        [0.0, m14, -m12, -m15],
        [0.0, 0.0, m11, -m13],
        [0.0, 0.0, 0.0, m16],
    ]) * (s.density_kg_per_m3 * s.left_inertia_m4() / (210.0 * l * (1.0 + f).powi(2)))
}

/// Stiffness matrix (N/m, N/rad, N m/rad).
pub fn stiffness(s: &BeamSection) -> Mat8 {
    both_planes(&planar_stiffness(s))
}

/// Consistent mass matrix with rotary inertia (kg, kg m, kg m^2).
pub fn mass(s: &BeamSection) -> Mat8 {
    both_planes(&(planar_translational_mass(s) + planar_rotary_mass(s)))
}

/// Consistent mass matrix without rotary inertia (kg, kg m, kg m^2).
pub fn translational_mass(s: &BeamSection) -> Mat8 {
    both_planes(&planar_translational_mass(s))
}

/// Gyroscopic matrix per unit spin speed (kg m^2), skew-symmetric; enters
/// the equation of motion as `+ Omega G q'`.
///
/// The polar inertia per length is twice the diametral one, so the coupling
/// between the planes is twice the rotary mass; a spinning section obeys
/// `Id theta_x'' + Omega Ip theta_y' = M_x`, `Id theta_y'' - Omega Ip theta_x' = M_y`.
pub fn gyroscopic(s: &BeamSection) -> Mat8 {
    let r = planar_rotary_mass(s);
    let mut out = Mat8::zeros();
    place(&mut out, PLANE_U, PLANE_V, &r, 2.0);
    place(&mut out, PLANE_V, PLANE_U, &r, -2.0);
    out
}

/// Consistent nodal load of the element's own weight for an acceleration
/// `(ax, ay)` (m/s^2): the mass matrix applied to the rigid translation.
pub fn weight_load(s: &BeamSection, ax: f64, ay: f64) -> SVector<f64, 8> {
    let rigid = SVector::<f64, 8>::from_column_slice(&[ax, ay, 0.0, 0.0, ax, ay, 0.0, 0.0]);
    mass(s) * rigid
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> BeamSection {
        BeamSection {
            length_m: 0.125,
            outer_diameter_m: 0.025,
            inner_diameter_m: 0.015,
            youngs_modulus_pa: 207e9,
            shear_modulus_pa: 207e9 / 2.6,
            density_kg_per_m3: 7840.0,
            shear_factor: 0.65,
            taper: None,
        }
    }

    // Truth: Hutchinson (2001)'s published values: a solid circle
    // 6 (1 + nu)^2 / (7 + 12 nu + 4 nu^2) (0.925 at nu = 0.3, the value
    // Stephen's 2001 discussion of the paper also gives), a thin tube
    // (1 + nu) / (2 + nu), and the hollow formula in radii a, b at
    // b / a = 0.6; ROSS's variant lacks one factor (1 + nu) (0.712).
    #[test]
    fn hutchinson_shear_factor_is_the_published_one() {
        let nu: f64 = 0.3;
        let solid = 6.0 * (1.0 + nu).powi(2) / (7.0 + 12.0 * nu + 4.0 * nu * nu);
        assert!((hutchinson_shear_factor(0.0, nu) - solid).abs() < 1e-15);
        assert!((hutchinson_shear_factor(0.0, nu) - 0.925).abs() < 5e-4);
        let thin = (1.0 + nu) / (2.0 + nu);
        assert!((hutchinson_shear_factor(1.0 - 1e-9, nu) - thin).abs() < 1e-8);
        let (a, b): (f64, f64) = (1.0, 0.6);
        let (a2, b2) = (a * a, b * b);
        let hollow = 6.0 * (a2 + b2).powi(2) * (1.0 + nu).powi(2)
            / (7.0 * a2 * a2
                + 34.0 * a2 * b2
                + 7.0 * b2 * b2
                + nu * (12.0 * a2 * a2 + 48.0 * a2 * b2 + 12.0 * b2 * b2)
                + nu * nu * (4.0 * a2 * a2 + 16.0 * a2 * b2 + 4.0 * b2 * b2));
        assert!((hutchinson_shear_factor(b / a, nu) - hollow).abs() < 1e-14);
        assert!((ross_hutchinson_shear_factor(0.0, nu) - 0.712).abs() < 5e-4);
        assert!((ross_hutchinson_shear_factor(0.6, nu) * (1.0 + nu) - hollow).abs() < 1e-14);
    }

    // Truth: energy matrices are symmetric, the gyroscopic one skew; the mass
    // matrix reproduces the element mass under a rigid translation.
    #[test]
    fn symmetry_and_rigid_body_mass() {
        let s = section();
        let (k, m, g) = (stiffness(&s), mass(&s), gyroscopic(&s));
        assert!((k - k.transpose()).norm() <= 1e-12 * k.norm());
        assert!((m - m.transpose()).norm() <= 1e-14 * m.norm());
        assert!((g + g.transpose()).norm() <= 1e-14 * g.norm());
        let load = weight_load(&s, 1.0, 0.0);
        let fx = load[0] + load[4];
        assert!((fx - s.mass_kg()).abs() < 1e-12 * s.mass_kg());
        // a rigid translation and a rigid rotation carry no strain energy
        let t = SVector::<f64, 8>::from_column_slice(&[1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]);
        assert!((k * t).norm() < 1e-6 * k.norm());
        let l = s.length_m;
        // rotation about y by a: x = a z, theta_y = a; about x by b: y = -b z, theta_x = b
        let r = SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 1.0, 1.0, l, -l, 1.0, 1.0]);
        assert!((k * r).norm() < 1e-6 * k.norm());
    }

    // Truth: the mass matrix is positive definite and the element's
    // rotary inertia about a diameter, summed, equals rho I L.
    #[test]
    fn mass_positive_and_rotary_total() {
        let s = section();
        let m = mass(&s);
        let e = m.symmetric_eigenvalues();
        assert!(e.iter().all(|&v| v > 0.0));
        let r = planar_rotary_mass(&s);
        // a uniform rotation phi = 1 along the element: w = z => rigid rotation;
        // kinetic energy of rotary inertia: rho I L
        let l = s.length_m;
        let rot = SVector::<f64, 4>::from_column_slice(&[0.0, 1.0, l, 1.0]);
        let e_rot = (rot.transpose() * r * rot)[(0, 0)];
        let expect = s.density_kg_per_m3 * s.inertia_m4() * l;
        assert!(
            (e_rot - expect).abs() < 1e-10 * expect,
            "{e_rot} vs {expect}"
        );
    }
}
