//! The time histories of a transient run: typed channels (what, along
//! which axis, of which element, in which unit), so a reader asks for
//! "disk 0, x" rather than for a column position or a name.

use crate::model::Axis;
use serde::Serialize;

/// What a history channel records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Displacement of disk `i` (model order) (m).
    Disk(usize),
    /// Displacement of the shaft at bearing `i` (m).
    Bearing(usize),
    /// Displacement of support mass `j` (m).
    Support(usize),
    /// Contact force of ball bearing `i` (in the order of the ball bearings) on the shaft (N).
    Contact(usize),
    /// Total force of damper `d` on its support, `-(k_m u + f)` (N).
    Damper(usize),
}

impl Quantity {
    /// The channel name's prefix.
    pub fn prefix(self) -> &'static str {
        match self {
            Quantity::Disk(_) => "disk",
            Quantity::Bearing(_) => "bearing",
            Quantity::Support(_) => "support",
            Quantity::Contact(_) => "contact",
            Quantity::Damper(_) => "damper",
        }
    }

    /// Whether it is a force (N) rather than a displacement (m).
    pub fn is_force(self) -> bool {
        matches!(self, Quantity::Contact(_) | Quantity::Damper(_))
    }
}

/// One recorded channel: a quantity along one axis, and the name of the
/// element it belongs to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Channel {
    /// What it records.
    pub quantity: Quantity,
    /// Along which axis.
    pub axis: Axis,
    /// The element's name (disk, bearing, support or damper).
    pub element: String,
}

impl Channel {
    /// SI unit of the values: "m" or "n".
    pub fn unit(&self) -> &'static str {
        if self.quantity.is_force() {
            "n"
        } else {
            "m"
        }
    }

    /// The component: "x"/"y" for a displacement, "fx"/"fy" for a force.
    pub fn component(&self) -> String {
        if self.quantity.is_force() {
            format!("f{}", self.axis.letter())
        } else {
            self.axis.letter().to_string()
        }
    }
}

/// Channels recorded at every step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct History {
    /// Time (s).
    pub t: Vec<f64>,
    /// Shaft speed (rad/s).
    pub speed_rad_s: Vec<f64>,
    /// What each channel records.
    pub channels: Vec<Channel>,
    /// `values[channel][step]`, SI.
    pub values: Vec<Vec<f64>>,
}

impl History {
    /// The series of a quantity along an axis, if recorded.
    pub fn series(&self, quantity: Quantity, axis: Axis) -> Option<&[f64]> {
        self.channels
            .iter()
            .position(|c| c.quantity == quantity && c.axis == axis)
            .map(|c| self.values[c].as_slice())
    }

    /// Recorded instants.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether nothing is recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// An empty history with the same channels.
    pub fn cleared(&self) -> History {
        History {
            t: Vec::new(),
            speed_rad_s: Vec::new(),
            channels: self.channels.clone(),
            values: vec![Vec::new(); self.channels.len()],
        }
    }

    /// The instants `from..` as rows `[t, speed, values...]`, one after the
    /// other: how an executor keeps a stretch of the history.
    pub fn rows_from(&self, from: usize) -> Vec<f64> {
        let mut rows = Vec::with_capacity((self.t.len() - from) * (2 + self.values.len()));
        for k in from..self.t.len() {
            rows.push(self.t[k]);
            rows.push(self.speed_rad_s[k]);
            rows.extend(self.values.iter().map(|c| c[k]));
        }
        rows
    }

    /// Append rows written by [`History::rows_from`]; `false` (and nothing
    /// appended) if they do not fit these channels.
    pub fn push_rows(&mut self, rows: &[f64]) -> bool {
        let width = 2 + self.values.len();
        if !rows.len().is_multiple_of(width) {
            return false;
        }
        for r in rows.chunks_exact(width) {
            self.t.push(r[0]);
            self.speed_rad_s.push(r[1]);
            for (c, v) in self.values.iter_mut().zip(&r[2..]) {
                c.push(*v);
            }
        }
        true
    }
}
