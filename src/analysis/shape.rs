//! Mode shapes as a reader sees them: the real deflection of the shaft
//! and the supports at one instant.

use crate::model::{Axis, Dof, DofMap};
use faer::c64;
use serde::Serialize;

/// A mode's deflected shape, phased so that its largest rotor x
/// component is real and positive, then scaled so that it is 1: the real
/// part is the deflected shaft at that instant, signs kept.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeShape {
    /// Damped natural frequency of the mode (rad/s).
    pub frequency_rad_s: f64,
    /// x deflection at each rotor node (normalised).
    pub x_deflection: Vec<f64>,
    /// x deflection of each support mass (same scale).
    pub support: Vec<f64>,
}

impl ModeShape {
    /// The shape of the complex mode `shape` (every DOF, in `map`'s layout).
    pub fn new(frequency_rad_s: f64, shape: &[c64], map: &DofMap) -> Self {
        let lead = (0..map.rotor_nodes)
            .map(|i| shape[map.rotor(i, Dof::X)])
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap_or(c64::new(1.0, 0.0));
        let rot = if lead.norm() > 0.0 {
            lead.conj() / lead.norm()
        } else {
            c64::new(1.0, 0.0)
        };
        let defl: Vec<f64> = (0..map.rotor_nodes)
            .map(|i| (shape[map.rotor(i, Dof::X)] * rot).re)
            .collect();
        let scale = defl.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-30);
        ModeShape {
            frequency_rad_s,
            x_deflection: defl.iter().map(|v| v / scale).collect(),
            support: (0..map.supports)
                .map(|j| (shape[map.support(j, Axis::X)] * rot).re / scale)
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: a shape given as a real deflection times an arbitrary complex
    // phase comes back as that deflection, scaled to a largest value of 1.
    #[test]
    fn phase_and_scale_are_removed() {
        let map = DofMap {
            rotor_nodes: 3,
            supports: 1,
        };
        let defl = [0.5, -2.0, 1.0];
        let phase = c64::from_polar(3.0, 0.7);
        let mut shape = vec![c64::new(0.0, 0.0); map.len()];
        for (i, d) in defl.iter().enumerate() {
            shape[map.rotor(i, Dof::X)] = phase * *d;
        }
        shape[map.support(0, Axis::X)] = phase * 0.4;
        let s = ModeShape::new(10.0, &shape, &map);
        let expect = [-0.25, 1.0, -0.5];
        for (a, b) in s.x_deflection.iter().zip(expect) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
        assert!((s.support[0] + 0.2).abs() < 1e-14);
    }
}
