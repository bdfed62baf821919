//! The damper optimiser (MODEL.md section 7).

pub mod design;
pub mod evaluator;
pub mod lp;
pub mod slp;
