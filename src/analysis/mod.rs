//! Linear and nonlinear analyses of a rotor model.
//!
//! Every analysis works on a [`LinearSystem`]: the assembled matrices with
//! the dampers (if any) and their designs. Speeds are in rad/s inside.

pub(crate) mod banded;
pub mod campbell;
pub mod excursion;
pub mod history;
pub mod modal;
pub mod reduction;
pub mod shape;
pub mod spectrum;
pub mod statics;
pub mod transient;
pub mod unbalance;

use crate::damper::{FittedDamper, Impedance};
use crate::error::AnalysisError;
use crate::model::{BearingTreatment, Model, Point, SystemMatrices};

/// Assembled matrices plus the dampers: what the linear analyses need.
#[derive(Debug, Clone)]
pub struct LinearSystem {
    /// The FE model.
    pub model: Model,
    /// Its matrices with the bearings' linear coefficients.
    pub matrices: SystemMatrices,
    /// Dampers fitted to supports; empty for the baseline.
    pub dampers: Vec<FittedDamper>,
    /// The modal basis of the modal analyses.
    pub basis: modal::ModalBasis,
    /// How harmonic responses are solved.
    pub harmonic: unbalance::HarmonicSolver,
}

impl LinearSystem {
    /// Assemble `model`, fit `dampers`, and keep every mode in the modal basis.
    pub fn new(model: Model, dampers: Vec<FittedDamper>) -> Result<Self, AnalysisError> {
        Self::with_cutoff(model, dampers, None)
    }

    /// As [`LinearSystem::new`], keeping only modes below `cutoff_rad_s`
    /// (non-rotating, undamped) in the modal analyses; harmonic analyses
    /// always use the full matrices.
    pub fn with_cutoff(
        model: Model,
        dampers: Vec<FittedDamper>,
        cutoff_rad_s: Option<f64>,
    ) -> Result<Self, AnalysisError> {
        let matrices = model.assemble(BearingTreatment::Linear);
        let basis = modal::ModalBasis::new(&matrices, cutoff_rad_s)?;
        let harmonic = unbalance::HarmonicSolver::for_system(&model, &matrices);
        Ok(LinearSystem {
            model,
            matrices,
            dampers,
            basis,
            harmonic,
        })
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
        self.dampers
            .iter()
            .map(|d| {
                (
                    self.model.x_dof(Point::Support(d.site.support)),
                    d.site.impedance_at_speed(&d.design, omega_rad_s),
                )
            })
            .collect()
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
