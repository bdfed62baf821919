//! Unbalance distributions: what drives the synchronous response.

use serde::Serialize;

/// An unbalance distribution: one phase per disk (same order as the model's disks).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnbalanceCase {
    /// Name, e.g. "static" or "couple".
    pub name: String,
    /// Phase of each disk's mass centre (rad).
    pub phases_rad: Vec<f64>,
}
