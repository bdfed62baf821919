//! Linear and nonlinear analyses of a rotor model.
//!
//! Every analysis works on a [`LinearSystem`]: the assembled matrices with
//! the dampers (if any) and their designs. Speeds are in rad/s inside.

pub mod band;
pub(crate) mod banded;
pub mod basis;
pub mod campbell;
pub mod excursion;
pub mod harmonic;
pub mod history;
pub mod krylov;
pub mod modal;
pub mod quadratic;
pub mod reduced;
pub mod reduction;
pub mod shape;
pub mod spectrum;
pub mod statics;
pub mod transient;
pub mod unbalance;
pub mod worst_phase;

use crate::damper::{FittedDamper, Impedance};
use crate::error::AnalysisError;
use crate::model::{BearingTreatment, Model, Point, SystemMatrices};

/// Assembled matrices plus the dampers: what the linear analyses need.
#[derive(Debug, Clone)]
pub struct LinearSystem {
    /// The FE model.
    pub model: Model,
    /// Its matrices with the bearings' linear coefficients (dense, shared:
    /// the same for every damper design, 19 MB at 776 DOFs, not copied).
    pub matrices: std::sync::Arc<SystemMatrices>,
    /// Dampers fitted to supports; empty for the baseline.
    pub dampers: Vec<FittedDamper>,
    /// The narrowest basis of the modal analyses' estimates.
    pub basis: modal::ModalBasis,
    /// Every basis level, and the sparse full model the eigenvalues are
    /// refined on (shared: the same for every damper design).
    pub bases: std::sync::Arc<basis::Bases>,
    /// How harmonic responses are solved.
    pub harmonic: unbalance::HarmonicSolver,
}

impl LinearSystem {
    /// Assemble `model`, fit `dampers`; the modal analyses find every
    /// eigenvalue (estimates in the complete modal basis, refined on the
    /// full model): for tests and small models.
    pub fn new(model: Model, dampers: Vec<FittedDamper>) -> Result<Self, AnalysisError> {
        Self::with_cutoff(model, dampers, None)
    }

    /// As [`LinearSystem::new`], with the modal analyses finding the full
    /// model's eigenvalues with `|lambda|` up to `cutoff_rad_s` (the
    /// commands' path): estimates from undamped modes up to the cutoff plus
    /// static corrections (wider levels for checks), refined on the full
    /// model. Harmonic analyses always use the full matrices.
    pub fn with_cutoff(
        model: Model,
        dampers: Vec<FittedDamper>,
        cutoff_rad_s: Option<f64>,
    ) -> Result<Self, AnalysisError> {
        Self::with_basis_method(model, dampers, cutoff_rad_s, None)
    }

    /// As [`LinearSystem::with_cutoff`], with the way the estimate bases'
    /// undamped modes are found given (`None`: dense for small models,
    /// Lanczos for large ones): tests run both paths on one model.
    pub fn with_basis_method(
        model: Model,
        dampers: Vec<FittedDamper>,
        cutoff_rad_s: Option<f64>,
        method: Option<basis::BasisMethod>,
    ) -> Result<Self, AnalysisError> {
        let matrices = model.assemble(BearingTreatment::Linear);
        // independent of each other, both on the commands' serial path
        let (bases, harmonic) = rayon::join(
            || basis::Bases::with_method(&model, &matrices, cutoff_rad_s, method),
            || unbalance::HarmonicSolver::for_system(&model, &matrices),
        );
        let bases = bases?;
        Ok(LinearSystem {
            model,
            matrices: std::sync::Arc::new(matrices),
            dampers,
            basis: bases.levels[0].clone(),
            bases: std::sync::Arc::new(bases),
            harmonic,
        })
    }

    /// This system with the modal bases of [`LinearSystem::with_cutoff`]
    /// (from a [`LinearSystem::harmonic_only`] one: the study sweeps while
    /// the bases are found). The same system as `with_cutoff` gives.
    pub fn with_modal_bases(mut self, cutoff_rad_s: Option<f64>) -> Result<Self, AnalysisError> {
        // the same sparse model (the same matrices and links): not made
        // again, unless the system was made without it
        let sparse = match self.bases.sparse.n == self.model.dofs() {
            true => self.bases.sparse.clone(),
            false => quadratic::SparseModel::of_model(&self.model, &self.matrices),
        };
        let bases =
            basis::Bases::with_sparse(&self.model, &self.matrices, cutoff_rad_s, None, sparse)?;
        self.basis = bases.levels[0].clone();
        self.bases = std::sync::Arc::new(bases);
        Ok(self)
    }

    /// A system for harmonic analyses only (the robust optimiser's rebuilt
    /// rotors: the evaluator solves unbalance responses and never a modal
    /// analysis; the study's sweeps while the bases are found): no modal
    /// basis is computed, which at 56 DOFs is a dense
    /// eigen-solution and an eighth of a Monte Carlo sample. Its modal
    /// analyses fail with [`AnalysisError::EigenNotConverged`] ("no basis"),
    /// never with wrong modes; its harmonic responses are those of
    /// [`LinearSystem::new`] to the bit (the same matrices and solver).
    pub fn harmonic_only(model: Model, dampers: Vec<FittedDamper>) -> Self {
        Self::harmonic_system(model, dampers, true)
    }

    /// [`LinearSystem::harmonic_only`] without the sparse model the modal
    /// bases are found on (a tolerance scenario's rotor, which is solved
    /// and reduced, never analysed for its modes: the sparse model was a
    /// third of its system's cost, 3 % of a Monte Carlo sample). The same
    /// harmonic responses to the bit; its modal analyses fail as
    /// `harmonic_only`'s do, and [`LinearSystem::with_modal_bases`] makes
    /// the sparse model first.
    pub fn harmonic_solves_only(model: Model, dampers: Vec<FittedDamper>) -> Self {
        Self::harmonic_system(model, dampers, false)
    }

    /// The harmonic-only system, with its sparse model if `sparse`.
    fn harmonic_system(model: Model, dampers: Vec<FittedDamper>, sparse: bool) -> Self {
        let matrices = model.assemble(BearingTreatment::Linear);
        let harmonic = unbalance::HarmonicSolver::for_system(&model, &matrices);
        let sparse = match sparse {
            true => quadratic::SparseModel::of_model(&model, &matrices),
            false => quadratic::SparseModel::empty(),
        };
        let basis = modal::ModalBasis {
            phi: faer::Mat::zeros(model.dofs(), 0),
            omega2: Vec::new(),
            C: faer::Mat::zeros(0, 0),
            G: faer::Mat::zeros(0, 0),
            K_skew: None,
            modes: 0,
        };
        LinearSystem {
            model,
            matrices: std::sync::Arc::new(matrices),
            dampers,
            basis,
            bases: std::sync::Arc::new(basis::Bases {
                range_rad_s: None,
                levels: Vec::new(),
                complete: false,
                method: basis::BasisMethod::Dense,
                sparse,
            }),
            harmonic,
        }
    }

    /// How the eigenvalues are found with basis level `level`, in words.
    pub fn eigen_method(&self, level: usize) -> String {
        let b = &self.bases.levels[level];
        let modes = match self.bases.method {
            basis::BasisMethod::Dense => "dense symmetric eigen-solution",
            basis::BasisMethod::Lanczos => "block Lanczos, Sturm-checked",
        };
        let statics = b.len() - b.modes;
        format!(
            "estimates from {} undamped modes ({modes}){}, each eigenvalue refined on the full {}-DOF model (quadratic eigenproblem with the electromagnet states; two-sided inverse iteration with a band LU)",
            b.modes,
            if statics > 0 {
                format!(" and {statics} static correction vectors")
            } else {
                String::new()
            },
            self.dofs()
        )
    }

    /// The same matrices and basis with other dampers (no reassembly).
    pub fn with_dampers(&self, dampers: Vec<FittedDamper>) -> Self {
        LinearSystem {
            dampers,
            ..self.clone()
        }
    }

    /// Number of DOFs.
    pub fn dofs(&self) -> usize {
        self.model.dofs()
    }

    /// Each damper's impedance at shaft speed `omega`, with its x DOF.
    pub fn damper_impedances(&self, omega_rad_s: f64) -> Vec<(usize, Impedance)> {
        self.each_damper_impedance(omega_rad_s).collect()
    }

    /// [`LinearSystem::damper_impedances`] one by one, allocating nothing
    /// (the harmonic sweeps' per-speed assembly).
    pub fn each_damper_impedance(
        &self,
        omega_rad_s: f64,
    ) -> impl Iterator<Item = (usize, Impedance)> + '_ {
        self.dampers.iter().map(move |d| {
            (
                self.model.x_dof(Point::Support(d.site.support)),
                d.site.impedance_at_speed(&d.design, omega_rad_s),
            )
        })
    }
}

/// Forward and backward circle radii of an orbit `x = Re(X e^{iwt})`,
/// `y = Re(Y e^{iwt})`: the major semi-axis is their sum.
pub fn orbit_radii(x: faer::c64, y: faer::c64) -> (f64, f64) {
    let i = faer::c64::new(0.0, 1.0);
    ((x + i * y).norm() / 2.0, (x - i * y).norm() / 2.0)
}

/// Major semi-axis (0-peak) of the orbit.
pub fn orbit_major(x: faer::c64, y: faer::c64) -> f64 {
    let (f, b) = orbit_radii(x, y);
    f + b
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

    // Truth: an ellipse with semi-axes 3 (along x) and 1 traced forward has
    // forward radius 2 and backward radius 1.
    #[test]
    fn orbit_of_an_ellipse() {
        let (f, b) = orbit_radii(c64::new(3.0, 0.0), c64::new(0.0, -1.0));
        assert!((f - 2.0).abs() < 1e-12 && (b - 1.0).abs() < 1e-12);
        assert!((orbit_major(c64::new(3.0, 0.0), c64::new(0.0, -1.0)) - 3.0).abs() < 1e-12);
    }
}
