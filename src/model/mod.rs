//! The finite element model of rotor, bearings and supports, and its assembly.
//!
//! DOF order: rotor node `i` owns `4 i .. 4 i + 4` as `[x, y, theta_x, theta_y]`;
//! support mass `j` owns the two translations `4 n + 2 j .. 4 n + 2 j + 2` after
//! all `n` rotor nodes. The equation of motion is
//! `M q'' + (C + Omega G) q' + K q = f(t)`.

pub mod beam;
pub mod bearing;
pub mod coefficients;
pub mod dof;
pub mod tolerance;
pub mod unbalance;

use faer::Mat;

pub use beam::BeamSection;
pub use bearing::BallBearing;
pub use coefficients::{CoefficientTable, Matrix2};
pub use dof::{Axis, Dof, DofMap};
pub use unbalance::{CaseKind, UnbalanceCase};

/// A point that carries translations: a rotor node or a support mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Point {
    /// Rotor node index (0-based, in the refined mesh).
    Rotor(usize),
    /// Support mass index.
    Support(usize),
}

/// One shaft element between consecutive rotor nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftElement {
    /// Left node (0-based); the right node is `left + 1`.
    pub left: usize,
    /// Section and material.
    pub section: BeamSection,
    /// Whether the rotary inertia of the sections is kept in the mass matrix.
    pub rotary_inertia: bool,
    /// Whether the element contributes gyroscopic moments.
    pub gyroscopic: bool,
    /// Proportional (internal) damping C = alpha M + beta K: (alpha 1/s, beta s).
    pub proportional_damping: (f64, f64),
}

impl ShaftElement {
    /// An element with rotary inertia, gyroscopics and no internal damping.
    pub fn new(left: usize, section: BeamSection) -> Self {
        ShaftElement {
            left,
            section,
            rotary_inertia: true,
            gyroscopic: true,
            proportional_damping: (0.0, 0.0),
        }
    }
}

/// A rigid disk on a rotor node.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// Name from the problem file.
    pub name: String,
    /// Rotor node (0-based, refined mesh).
    pub node: usize,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Polar moment of inertia (kg m^2).
    pub polar_inertia_kg_m2: f64,
    /// Diametral moment of inertia (kg m^2).
    pub diametral_inertia_kg_m2: f64,
    /// Mass eccentricity (m).
    pub eccentricity_m: f64,
}

/// A linear spring-damper on translations between a point and another point
/// or the ground. Coefficients act on the relative displacement `a - b`.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// What the link is (for messages and reports).
    pub name: String,
    /// First point.
    pub a: Point,
    /// Second point; `None` is the ground.
    pub b: Option<Point>,
    /// Stiffness `[[kxx, kxy], [kyx, kyy]]` (N/m).
    pub stiffness_n_per_m: [[f64; 2]; 2],
    /// Damping `[[cxx, cxy], [cyx, cyy]]` (N s/m).
    pub damping_ns_per_m: [[f64; 2]; 2],
    /// Rotational stiffness to ground on both rotations, rotor points only (N m/rad).
    pub rotational_stiffness_n_m_per_rad: f64,
    /// Coefficients that vary with shaft speed; the two matrices above are
    /// then the table's values at its first speed (the assembled reference).
    pub table: Option<CoefficientTable>,
}

impl Link {
    /// An isotropic spring-damper.
    pub fn isotropic(
        name: &str,
        a: Point,
        b: Option<Point>,
        k_n_per_m: f64,
        c_ns_per_m: f64,
    ) -> Self {
        Link {
            name: name.to_string(),
            a,
            b,
            stiffness_n_per_m: [[k_n_per_m, 0.0], [0.0, k_n_per_m]],
            damping_ns_per_m: [[c_ns_per_m, 0.0], [0.0, c_ns_per_m]],
            rotational_stiffness_n_m_per_rad: 0.0,
            table: None,
        }
    }

    /// A link whose coefficients follow `table`.
    pub fn tabulated(name: &str, a: Point, b: Option<Point>, table: CoefficientTable) -> Self {
        let (k, c) = table.at(table.speeds_rad_s[0]);
        Link {
            name: name.to_string(),
            a,
            b,
            stiffness_n_per_m: k,
            damping_ns_per_m: c,
            rotational_stiffness_n_m_per_rad: 0.0,
            table: Some(table),
        }
    }
}

/// A rolling-element bearing between a rotor node and a support mass (or the ground).
#[derive(Debug, Clone, PartialEq)]
pub struct BearingSite {
    /// Name from the problem file.
    pub name: String,
    /// Rotor node carrying the inner race.
    pub node: usize,
    /// Support mass carrying the outer race; `None` is the ground.
    pub support: Option<usize>,
    /// The nonlinear contact law, if the bearing is a ball bearing.
    pub ball: Option<BallBearing>,
    /// Isotropic linear stiffness used by the linear analyses (N/m).
    pub linear_stiffness_n_per_m: f64,
    /// Linear damping (N s/m).
    pub linear_damping_ns_per_m: f64,
}

/// A support mass (the bearing housing) with its name.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportMass {
    /// Name from the problem file.
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f64,
}

/// The whole linear-analysis model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Model {
    /// Axial position of every rotor node (m), ascending.
    pub node_z_m: Vec<f64>,
    /// Shaft elements.
    pub elements: Vec<ShaftElement>,
    /// Rigid disks.
    pub disks: Vec<Disk>,
    /// Point masses `(node, mass_kg)`.
    pub point_masses: Vec<(usize, f64)>,
    /// Support masses.
    pub supports: Vec<SupportMass>,
    /// Bearings.
    pub bearings: Vec<BearingSite>,
    /// Other linear links (support springs, ground springs).
    pub links: Vec<Link>,
}

/// How a bearing of the problem appears in the model.
#[derive(Debug, Clone, PartialEq)]
pub enum BearingEntry {
    /// `Model::bearings[index]`; `given`: its linear stiffness was given
    /// (otherwise it is a ball bearing, to linearise at the static equilibrium).
    Site {
        /// Index among the model's bearings.
        index: usize,
        /// Whether its linear stiffness was given.
        given: bool,
    },
    /// A linear link with a coefficient table.
    Table {
        /// Bearing name.
        name: String,
        /// Its stiffness at the table's first speed (N/m).
        stiffness: Matrix2,
        /// Whether the table has more than one speed.
        over_speed: bool,
    },
}

/// Assembled system matrices, dense.
#[derive(Debug, Clone)]
#[allow(non_snake_case)]
pub struct SystemMatrices {
    /// Mass (kg).
    pub M: Mat<f64>,
    /// Damping (N s/m).
    pub C: Mat<f64>,
    /// Gyroscopic per unit spin speed (kg m^2).
    pub G: Mat<f64>,
    /// Stiffness (N/m).
    pub K: Mat<f64>,
}

/// Which bearing contributions an assembly includes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BearingTreatment {
    /// Each bearing as its linear stiffness and damping.
    Linear,
    /// Bearings left out (the static and transient solvers add their own forces).
    Omitted,
}

impl Link {
    /// Whether the link can only store or dissipate energy: constant
    /// coefficients, symmetric and positive semi-definite stiffness and
    /// damping (a cross-coupled `kxy != kyx` or a speed table can feed a
    /// whirl).
    pub fn is_passive(&self) -> bool {
        let psd = |m: &[[f64; 2]; 2]| {
            m[0][1] == m[1][0]
                && m[0][0] >= 0.0
                && m[1][1] >= 0.0
                && m[0][0] * m[1][1] >= m[0][1] * m[0][1]
        };
        self.table.is_none()
            && psd(&self.stiffness_n_per_m)
            && psd(&self.damping_ns_per_m)
            && self.rotational_stiffness_n_m_per_rad >= 0.0
    }
}

impl Model {
    /// Whether every part but the dampers is passive: the shaft (no
    /// internal damping), disks and masses are; bearings are isotropic
    /// springs and dampers with non-negative coefficients; every link
    /// [`Link::is_passive`]. Then a damper with `k_m + k_EM > 0` (itself
    /// passive) leaves the rotor stable at every speed.
    pub fn is_passive(&self) -> bool {
        self.bearings
            .iter()
            .all(|b| b.linear_stiffness_n_per_m >= 0.0 && b.linear_damping_ns_per_m >= 0.0)
            && self.links.iter().all(Link::is_passive)
    }

    /// Number of rotor nodes.
    pub fn rotor_nodes(&self) -> usize {
        self.node_z_m.len()
    }
    /// Total number of DOFs.
    pub fn dofs(&self) -> usize {
        self.dof_map().len()
    }
    /// The DOF layout.
    pub fn dof_map(&self) -> DofMap {
        DofMap {
            rotor_nodes: self.rotor_nodes(),
            supports: self.supports.len(),
        }
    }
    /// Index of the x DOF of a point (y is the next one).
    pub fn x_dof(&self, p: Point) -> usize {
        self.dof_map().point(p, Axis::X)
    }
    /// Rotor mass without support masses (kg).
    pub fn rotor_mass_kg(&self) -> f64 {
        self.elements
            .iter()
            .map(|e| e.section.mass_kg())
            .sum::<f64>()
            + self.disks.iter().map(|d| d.mass_kg).sum::<f64>()
            + self.point_masses.iter().map(|p| p.1).sum::<f64>()
    }

    /// Assemble M, C, G and K.
    #[allow(non_snake_case)]
    pub fn assemble(&self, bearings: BearingTreatment) -> SystemMatrices {
        let n = self.dofs();
        let mut M = Mat::<f64>::zeros(n, n);
        let mut C = Mat::<f64>::zeros(n, n);
        let mut G = Mat::<f64>::zeros(n, n);
        let mut K = Mat::<f64>::zeros(n, n);
        for e in &self.elements {
            let base = dof::rotor(e.left, Dof::X);
            let me = if e.rotary_inertia {
                beam::mass(&e.section)
            } else {
                beam::translational_mass(&e.section)
            };
            let ke = beam::stiffness(&e.section);
            let ge = if e.gyroscopic {
                beam::gyroscopic(&e.section)
            } else {
                beam::Mat8::zeros()
            };
            let (alpha, beta) = e.proportional_damping;
            for i in 0..8 {
                for j in 0..8 {
                    M[(base + i, base + j)] += me[(i, j)];
                    K[(base + i, base + j)] += ke[(i, j)];
                    G[(base + i, base + j)] += ge[(i, j)];
                    C[(base + i, base + j)] += alpha * me[(i, j)] + beta * ke[(i, j)];
                }
            }
        }
        for d in &self.disks {
            let b = dof::rotor(d.node, Dof::X);
            M[(b, b)] += d.mass_kg;
            M[(b + 1, b + 1)] += d.mass_kg;
            M[(b + 2, b + 2)] += d.diametral_inertia_kg_m2;
            M[(b + 3, b + 3)] += d.diametral_inertia_kg_m2;
            G[(b + 2, b + 3)] += d.polar_inertia_kg_m2;
            G[(b + 3, b + 2)] -= d.polar_inertia_kg_m2;
        }
        for &(node, m) in &self.point_masses {
            let b = dof::rotor(node, Dof::X);
            M[(b, b)] += m;
            M[(b + 1, b + 1)] += m;
        }
        for (j, s) in self.supports.iter().enumerate() {
            let b = self.x_dof(Point::Support(j));
            M[(b, b)] += s.mass_kg;
            M[(b + 1, b + 1)] += s.mass_kg;
        }
        let bearing_links: Vec<Link> = match bearings {
            BearingTreatment::Linear => {
                self.bearings.iter().map(|b| self.bearing_link(b)).collect()
            }
            BearingTreatment::Omitted => Vec::new(),
        };
        for l in self.links.iter().chain(bearing_links.iter()) {
            self.add_link(&mut K, &mut C, l);
        }
        SystemMatrices { M, C, G, K }
    }

    /// K alone, as [`Model::assemble`] makes it (the same sums in the same
    /// order): the static equilibrium needs no other matrix, and at 776
    /// DOFs each dense one is 4.8 MB to clear.
    #[allow(non_snake_case)]
    pub fn assemble_stiffness(&self, bearings: BearingTreatment) -> Mat<f64> {
        let n = self.dofs();
        let mut K = Mat::<f64>::zeros(n, n);
        for e in &self.elements {
            let base = dof::rotor(e.left, Dof::X);
            let ke = beam::stiffness(&e.section);
            for i in 0..8 {
                for j in 0..8 {
                    K[(base + i, base + j)] += ke[(i, j)];
                }
            }
        }
        let bearing_links: Vec<Link> = match bearings {
            BearingTreatment::Linear => {
                self.bearings.iter().map(|b| self.bearing_link(b)).collect()
            }
            BearingTreatment::Omitted => Vec::new(),
        };
        for l in self.links.iter().chain(bearing_links.iter()) {
            self.add_link_parts(&mut K, None, l);
        }
        K
    }

    /// The model for solvers that add the ball bearings' contact forces
    /// themselves: every bearing without a contact law becomes a linear
    /// link, and the bearings are left out of the assembly.
    pub fn without_contact_bearings(&self) -> Model {
        let mut lin = self.clone();
        lin.links.extend(
            self.bearings
                .iter()
                .filter(|b| b.ball.is_none())
                .map(|b| self.bearing_link(b)),
        );
        lin.bearings.clear();
        lin
    }

    /// The linear link that stands for a bearing.
    pub fn bearing_link(&self, b: &BearingSite) -> Link {
        Link::isotropic(
            &b.name,
            Point::Rotor(b.node),
            b.support.map(Point::Support),
            b.linear_stiffness_n_per_m,
            b.linear_damping_ns_per_m,
        )
    }

    /// The DOF entries `(row, column, stiffness, damping)` of link `l`
    /// with coefficients `k`, `c`.
    fn link_entries(&self, l: &Link, k: &Matrix2, c: &Matrix2) -> Vec<(usize, usize, f64, f64)> {
        let mut out = Vec::with_capacity(16);
        self.push_link_entries(l, k, c, &mut out);
        out
    }

    /// The entries of [`Model::link_entries`], appended to `out`.
    fn push_link_entries(
        &self,
        l: &Link,
        k: &Matrix2,
        c: &Matrix2,
        out: &mut Vec<(usize, usize, f64, f64)>,
    ) {
        let a = self.x_dof(l.a);
        let b = l.b.map(|p| self.x_dof(p));
        for i in 0..2 {
            for j in 0..2 {
                let (vk, vc) = (k[i][j], c[i][j]);
                out.push((a + i, a + j, vk, vc));
                if let Some(b) = b {
                    out.push((b + i, b + j, vk, vc));
                    out.push((a + i, b + j, -vk, -vc));
                    out.push((b + i, a + j, -vk, -vc));
                }
            }
        }
    }

    /// Whether any link's coefficients change with speed.
    pub fn speed_dependent(&self) -> bool {
        self.links.iter().any(|l| l.table.is_some())
    }

    /// What the speed-dependent links add at `speed_rad_s` to the
    /// assembled (reference) matrices: `(row, column, dK, dC)`. Empty when
    /// nothing depends on speed.
    pub fn speed_delta(&self, speed_rad_s: f64) -> Vec<(usize, usize, f64, f64)> {
        let mut out = Vec::new();
        self.speed_delta_into(speed_rad_s, &mut out);
        out
    }

    /// [`Model::speed_delta`] into `out` (cleared first), keeping its
    /// allocation: the harmonic sweeps call it at every speed.
    pub fn speed_delta_into(&self, speed_rad_s: f64, out: &mut Vec<(usize, usize, f64, f64)>) {
        out.clear();
        for l in &self.links {
            if let Some(t) = &l.table {
                let (k, c) = t.at(speed_rad_s);
                let mut dk = k;
                let mut dc = c;
                for i in 0..2 {
                    for j in 0..2 {
                        dk[i][j] -= l.stiffness_n_per_m[i][j];
                        dc[i][j] -= l.damping_ns_per_m[i][j];
                    }
                }
                self.push_link_entries(l, &dk, &dc, out);
            }
        }
    }

    /// The model with every speed-dependent link fixed at `speed_rad_s`.
    pub fn at_speed(&self, speed_rad_s: f64) -> Model {
        let mut m = self.clone();
        for l in &mut m.links {
            if let Some(t) = l.table.take() {
                (l.stiffness_n_per_m, l.damping_ns_per_m) = t.at(speed_rad_s);
            }
        }
        m
    }

    #[allow(non_snake_case)]
    fn add_link(&self, K: &mut Mat<f64>, C: &mut Mat<f64>, l: &Link) {
        self.add_link_parts(K, Some(C), l);
    }

    /// [`Model::add_link`], its damping only if `C` is given.
    #[allow(non_snake_case)]
    fn add_link_parts(&self, K: &mut Mat<f64>, mut C: Option<&mut Mat<f64>>, l: &Link) {
        for (i, j, k, c) in self.link_entries(l, &l.stiffness_n_per_m, &l.damping_ns_per_m) {
            K[(i, j)] += k;
            if let Some(C) = C.as_deref_mut() {
                C[(i, j)] += c;
            }
        }
        if let Point::Rotor(node) = l.a {
            let r = dof::rotor(node, Dof::X);
            K[(r + 2, r + 2)] += l.rotational_stiffness_n_m_per_rad;
            K[(r + 3, r + 3)] += l.rotational_stiffness_n_m_per_rad;
        }
    }

    /// Gravity load vector for acceleration `g` in -y (N, N m).
    pub fn gravity_load(&self, g_m_per_s2: f64) -> Vec<f64> {
        let mut f = vec![0.0; self.dofs()];
        for e in &self.elements {
            let w = beam::weight_load(&e.section, 0.0, -g_m_per_s2);
            for i in 0..8 {
                f[dof::rotor(e.left, Dof::X) + i] += w[i];
            }
        }
        for d in &self.disks {
            f[dof::rotor(d.node, Dof::Y)] -= d.mass_kg * g_m_per_s2;
        }
        for &(node, m) in &self.point_masses {
            f[dof::rotor(node, Dof::Y)] -= m * g_m_per_s2;
        }
        for (j, s) in self.supports.iter().enumerate() {
            f[self.x_dof(Point::Support(j)) + 1] -= s.mass_kg * g_m_per_s2;
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: a link stores or dissipates energy iff its coefficient
    // matrices are symmetric and positive semi-definite: a spring-damper is
    // passive; a seal's cross-coupled stiffness (kxy = -kyx, the follower
    // force that drives oil whirl) and a negative spring are not.
    #[test]
    fn passive_links_are_symmetric_and_semidefinite() {
        let spring = Link::isotropic("s", Point::Support(0), None, 1e6, 10.0);
        assert!(spring.is_passive());
        let mut seal = spring.clone();
        seal.stiffness_n_per_m = [[1e6, 2e5], [-2e5, 1e6]];
        assert!(!seal.is_passive());
        let mut negative = spring.clone();
        negative.stiffness_n_per_m = [[-1.0, 0.0], [0.0, 1e6]];
        assert!(!negative.is_passive());
        let mut indefinite = spring.clone();
        indefinite.damping_ns_per_m = [[1.0, 2.0], [2.0, 1.0]];
        assert!(!indefinite.is_passive());
    }

    fn two_element_model() -> Model {
        let s = BeamSection {
            length_m: 0.2,
            outer_diameter_m: 0.025,
            inner_diameter_m: 0.015,
            youngs_modulus_pa: 207e9,
            shear_modulus_pa: 207e9 / 2.6,
            density_kg_per_m3: 7840.0,
            shear_factor: 0.65,
            taper: None,
        };
        Model {
            node_z_m: vec![0.0, 0.2, 0.4],
            elements: vec![ShaftElement::new(0, s), ShaftElement::new(1, s)],
            disks: vec![Disk {
                name: "d".into(),
                node: 1,
                mass_kg: 1.0,
                polar_inertia_kg_m2: 0.004,
                diametral_inertia_kg_m2: 0.002,
                eccentricity_m: 1e-5,
            }],
            point_masses: vec![],
            supports: vec![SupportMass {
                name: "s".into(),
                mass_kg: 0.2,
            }],
            bearings: vec![BearingSite {
                name: "b".into(),
                node: 0,
                support: Some(0),
                ball: None,
                linear_stiffness_n_per_m: 1e7,
                linear_damping_ns_per_m: 0.0,
            }],
            links: vec![
                Link::isotropic("s", Point::Support(0), None, 3e5, 10.0),
                Link::isotropic("g", Point::Rotor(2), None, 3e5, 0.0),
            ],
        }
    }

    // Truth: assembled M and K symmetric, M positive definite, G skew; total
    // translational mass equals the sum of the parts.
    #[test]
    fn assembled_matrices_have_their_structure() {
        let m = two_element_model();
        let s = m.assemble(BearingTreatment::Linear);
        let n = m.dofs();
        let mut mt = faer::Mat::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                assert!((s.M[(i, j)] - s.M[(j, i)]).abs() < 1e-14);
                assert!((s.K[(i, j)] - s.K[(j, i)]).abs() < 1e-6);
                assert!((s.G[(i, j)] + s.G[(j, i)]).abs() < 1e-14);
                mt[(i, j)] = s.M[(i, j)];
            }
        }
        let ev = mt.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        assert!(ev.iter().all(|&v| v > 0.0));
        let ones: Vec<f64> = (0..n)
            .map(|i| {
                if i % 4 == 0 && i < 12 || (i >= 12 && (i - 12) % 2 == 0) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let mut total = 0.0;
        for i in 0..n {
            for j in 0..n {
                total += ones[i] * s.M[(i, j)] * ones[j];
            }
        }
        let expect = m.rotor_mass_kg() + 0.2;
        assert!((total - expect).abs() < 1e-12, "{total} vs {expect}");
    }
}
