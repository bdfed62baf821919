//! samd-opt: finite element rotordynamics and the design of semi-active
//! magnetic dampers (SAMD) for flexible rotors.
//!
//! Equation of motion, one sign convention everywhere:
//! `M q'' + (C + Omega G) q' + K q = f(t)`, with per rotor node the DOFs
//! `[x, y, theta_x, theta_y]` (`theta_y = du/dz`, `theta_x = -dv/dz`) and per
//! support mass `[x, y]`, after all rotor nodes ([`model::dof`]). Gravity
//! acts in -y. Units are SI inside; rpm, mm and um appear only at the edges
//! ([`units`]), in names that say so.
//!
//! # Layers
//!
//! Data flows one way: problem file -> [`input::Problem`] -> [`model::Model`]
//! -> analyses -> optimiser -> [`study::Study`] (results) -> [`report`]. Each
//! module imports only modules of a lower layer (a test reads the `use
//! crate::` lines of every file and holds the crate to it):
//!
//! | layer | modules | what they hold |
//! |---|---|---|
//! | 0 | `error`, `units`, `files` | error types, unit conversions, whole-or-nothing file writes |
//! | 1 | `model`, `damper`, `checkpoint` | the FE model and its DOF map; the damper's physics and design variables; the store of kept work and the cancel token |
//! | 2 | `input`, `analysis` | problem files to a validated problem and its mesh; the numerical analyses (statics, modes, Campbell, harmonic, transient stepper, spectra) |
//! | 3 | `optimise` | the design problem, its fast evaluation, the SLP solver: one start at a time |
//! | 4 | `study` | the executor: runs the analyses and the optimiser per design, keeps work, polls Ctrl-C; its results are plain data |
//! | 5 | `report` | formats the results: summary.json, CSV, charts, report.html, texts |
//!
//! The binary (`main.rs`, `cli.rs`) sits above them all. Besides the layer
//! order: the report reaches results only through `study` (not `analysis`,
//! `optimise` or `checkpoint`), and the numerical kernels know neither the
//! store nor the cancel token.
#![warn(missing_docs)]
// `!(x > 0.0)` is written on purpose: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod checkpoint;
pub mod damper;
pub mod error;
pub mod files;
pub mod input;
pub mod model;
pub mod optimise;
pub mod report;
pub mod study;
pub mod units;

pub use analysis::transient::{simulate, Integrator, SpeedProfile, TransientSettings};
pub use analysis::LinearSystem;
pub use checkpoint::{Cancel, Store};
pub use damper::{DamperDesign, FittedDamper, Var};
pub use error::{AnalysisError, InputError, StoreError, StudyError, TransientError};
pub use input::Problem;
pub use study::{
    build, Built, DesignKind, DesignResult, Observer, Plan, Silent, Study, TransientReport,
    Verdict, Work,
};
