//! samd-opt: finite element rotordynamics and the design of semi-active
//! magnetic dampers (SAMD) for flexible rotors.
//!
//! Equation of motion, one sign convention everywhere:
//! `M q'' + (C + Omega G) q' + K q = f(t)`, with per rotor node the DOFs
//! `[x, y, theta_x, theta_y]` (`theta_y = du/dz`, `theta_x = -dv/dz`) and per
//! support mass `[x, y]`, after all rotor nodes. Gravity acts in -y.
//! Units are SI inside; rpm, mm and um appear only at the edges, in names
//! that say so.
#![warn(missing_docs)]
// `!(x > 0.0)` is written on purpose: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod checkpoint;
pub mod damper;
pub mod error;
pub mod input;
pub mod model;
pub mod optimise;
pub mod report;
pub mod study;
pub mod transient_study;

pub use error::{AnalysisError, InputError};
