//! What the optimiser is asked to do, by name: per damper its limits, the
//! bounds of each variable and the band of the pole/zero rules; the power
//! budgets; whether the rules apply. The study builds it from the problem.

use crate::damper::{DamperLimits, PerVar};
use serde::Serialize;

/// One damper's part of a [`DesignSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DamperBounds {
    /// Physical limits.
    pub limits: DamperLimits,
    /// Bounds of each variable (SI).
    pub bounds: PerVar<(f64, f64)>,
    /// Band of the pole/zero rules (rad/s): w_z below its start, w_RL above its end.
    pub rule_band_rad_s: (f64, f64),
}

/// The optimiser's constraints for one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignSpec {
    /// Per damper, in design order.
    pub dampers: Vec<DamperBounds>,
    /// Total power budget, all dampers, both axes (W).
    pub power_budget_w: f64,
    /// Per-support budget (W).
    pub support_power_budget_w: Option<f64>,
    /// Pole/zero rules on.
    pub pole_zero_rules: bool,
}

impl DesignSpec {
    /// The same spec at another total budget.
    pub fn with_budget(&self, power_budget_w: f64) -> DesignSpec {
        DesignSpec {
            power_budget_w,
            ..self.clone()
        }
    }

    /// The same spec without the pole/zero rules (their relaxation).
    pub fn without_rules(&self) -> DesignSpec {
        DesignSpec {
            pole_zero_rules: false,
            ..self.clone()
        }
    }
}
