//! The damper optimiser: the design problem (objective, constraints and
//! gradients over the band), its fast exact evaluation, and a trust-region
//! SLP solver with its LP adapter. It solves one start at a time and
//! selects among finished starts; which starts run, in what order, and
//! what is kept of them is its caller's (the study's) business. The
//! Pareto fronts ([`front`], generic; [`pareto`], in designs) plan their
//! own solves and run each through the caller's [`front::Runner`].

pub mod design;
pub mod evaluator;
pub mod front;
pub(crate) mod lp;
pub mod name;
pub mod pareto;
pub mod robust;
pub mod rotor_update;
pub mod run_up;
pub mod slp;
pub mod spec;

pub use design::{DesignProblem, DesignVector, LocalOptimum, Optimum};
pub use pareto::{LeastPowerPoint, ParetoFold, ParetoFront, ParetoPoint};
pub use spec::{DamperBounds, DesignSpec};
