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

/// Cross-section and material of one uniform shaft element (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSection {
    /// Element length (m).
    pub length_m: f64,
    /// Outer diameter (m).
    pub outer_diameter_m: f64,
    /// Inner diameter (m); 0 for a solid shaft.
    pub inner_diameter_m: f64,
    /// Young's modulus (Pa).
    pub youngs_modulus_pa: f64,
    /// Shear modulus (Pa).
    pub shear_modulus_pa: f64,
    /// Density (kg/m^3).
    pub density_kg_per_m3: f64,
    /// Shear correction factor kappa; `f64::INFINITY` gives Euler-Bernoulli.
    pub shear_factor: f64,
}

impl BeamSection {
    /// Cross-section area (m^2).
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI / 4.0 * (self.outer_diameter_m.powi(2) - self.inner_diameter_m.powi(2))
    }
    /// Second moment of area about a diameter (m^4).
    pub fn inertia_m4(&self) -> f64 {
        std::f64::consts::PI / 64.0
            * (self.outer_diameter_m.powi(4) - self.inner_diameter_m.powi(4))
    }
    /// Mass of the element (kg).
    pub fn mass_kg(&self) -> f64 {
        self.density_kg_per_m3 * self.area_m2() * self.length_m
    }
    /// Shear-deformation parameter Phi = 12 E I / (kappa G A L^2).
    pub fn phi(&self) -> f64 {
        if self.shear_factor.is_infinite() {
            return 0.0;
        }
        12.0 * self.youngs_modulus_pa * self.inertia_m4()
            / (self.shear_factor * self.shear_modulus_pa * self.area_m2() * self.length_m.powi(2))
    }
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

fn planar_stiffness(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let c = s.youngs_modulus_pa * s.inertia_m4() / ((1.0 + f) * l.powi(3));
    symmetric4([
        [12.0, 6.0 * l, -12.0, 6.0 * l],
        [0.0, (4.0 + f) * l * l, -6.0 * l, (2.0 - f) * l * l],
        [0.0, 0.0, 12.0, -6.0 * l],
        [0.0, 0.0, 0.0, (4.0 + f) * l * l],
    ]) * c
}

fn planar_translational_mass(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let m1 = 13.0 / 35.0 + 7.0 * f / 10.0 + f * f / 3.0;
    let m2 = 11.0 / 210.0 + 11.0 * f / 120.0 + f * f / 24.0;
    let m3 = 9.0 / 70.0 + 3.0 * f / 10.0 + f * f / 6.0;
    let m4 = 13.0 / 420.0 + 3.0 * f / 40.0 + f * f / 24.0;
    let m5 = 1.0 / 105.0 + f / 60.0 + f * f / 120.0;
    let m6 = 1.0 / 140.0 + f / 60.0 + f * f / 120.0;
    let c = s.mass_kg() / (1.0 + f).powi(2);
    symmetric4([
        [m1, m2 * l, m3, -m4 * l],
        [0.0, m5 * l * l, m4 * l, -m6 * l * l],
        [0.0, 0.0, m1, -m2 * l],
        [0.0, 0.0, 0.0, m5 * l * l],
    ]) * c
}

/// Rotary-inertia mass of one plane: rho I times the integral of the
/// rotation shape functions' products.
fn planar_rotary_mass(s: &BeamSection) -> Mat4 {
    let l = s.length_m;
    let f = s.phi();
    let m7 = 6.0 / 5.0;
    let m8 = 1.0 / 10.0 - f / 2.0;
    let m9 = 2.0 / 15.0 + f / 6.0 + f * f / 3.0;
    let m10 = 1.0 / 30.0 + f / 6.0 - f * f / 6.0;
    let c = s.density_kg_per_m3 * s.inertia_m4() / (l * (1.0 + f).powi(2));
    symmetric4([
        [m7, m8 * l, -m7, m8 * l],
        [0.0, m9 * l * l, -m8 * l, -m10 * l * l],
        [0.0, 0.0, m7, -m8 * l],
        [0.0, 0.0, 0.0, m9 * l * l],
    ]) * c
}

/// Stiffness matrix (N/m, N/rad, N m/rad).
pub fn stiffness(s: &BeamSection) -> Mat8 {
    both_planes(&planar_stiffness(s))
}

/// Consistent mass matrix with rotary inertia (kg, kg m, kg m^2).
pub fn mass(s: &BeamSection) -> Mat8 {
    both_planes(&(planar_translational_mass(s) + planar_rotary_mass(s)))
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
        }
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
