//! The DOF layout, in one place: rotor node `i` owns `4 i .. 4 i + 4` as
//! `[x, y, theta_x, theta_y]`; support mass `j` owns `[x, y]` at
//! `4 n + 2 j` after all `n` rotor nodes. Nothing outside this file
//! computes a DOF index from a node number.

use super::Point;
use serde::{Deserialize, Serialize};

/// DOFs per rotor node.
pub const PER_NODE: usize = 4;
/// DOFs per support mass.
pub const PER_SUPPORT: usize = 2;

/// One DOF of a rotor node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dof {
    /// Horizontal translation.
    X,
    /// Vertical translation.
    Y,
    /// Rotation about x (`-dv/dz`).
    ThetaX,
    /// Rotation about y (`du/dz`).
    ThetaY,
}

/// A direction of translation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Horizontal.
    X,
    /// Vertical (gravity acts in -y).
    Y,
}

impl Axis {
    /// Both, in DOF order.
    pub const BOTH: [Axis; 2] = [Axis::X, Axis::Y];

    /// Offset from a point's x DOF.
    pub fn offset(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
        }
    }

    /// Lower-case letter, for channel and column names.
    pub fn letter(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
        }
    }
}

/// Index of a rotor DOF; it does not depend on the model's size.
pub fn rotor(node: usize, dof: Dof) -> usize {
    PER_NODE * node
        + match dof {
            Dof::X => 0,
            Dof::Y => 1,
            Dof::ThetaX => 2,
            Dof::ThetaY => 3,
        }
}

/// The DOF layout of a model with `rotor_nodes` nodes and `supports` support masses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DofMap {
    /// Rotor nodes.
    pub rotor_nodes: usize,
    /// Support masses.
    pub supports: usize,
}

impl DofMap {
    /// Total number of DOFs.
    pub fn len(&self) -> usize {
        PER_NODE * self.rotor_nodes + PER_SUPPORT * self.supports
    }

    /// Whether there are no DOFs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of rotor DOFs (they come first).
    pub fn rotor_dofs(&self) -> usize {
        PER_NODE * self.rotor_nodes
    }

    /// Index of a rotor DOF.
    pub fn rotor(&self, node: usize, dof: Dof) -> usize {
        rotor(node, dof)
    }

    /// Index of a support mass's translation.
    pub fn support(&self, j: usize, axis: Axis) -> usize {
        self.rotor_dofs() + PER_SUPPORT * j + axis.offset()
    }

    /// Index of a point's translation.
    pub fn point(&self, p: Point, axis: Axis) -> usize {
        match p {
            Point::Rotor(i) => rotor(i, Dof::X) + axis.offset(),
            Point::Support(j) => self.support(j, axis),
        }
    }

    /// What DOF `i` is: the point it belongs to and, for a rotor node,
    /// which of its four DOFs.
    pub fn describe(&self, i: usize) -> (Point, Dof) {
        if i < self.rotor_dofs() {
            let dof = [Dof::X, Dof::Y, Dof::ThetaX, Dof::ThetaY][i % PER_NODE];
            (Point::Rotor(i / PER_NODE), dof)
        } else {
            let k = i - self.rotor_dofs();
            let dof = if k.is_multiple_of(PER_SUPPORT) {
                Dof::X
            } else {
                Dof::Y
            };
            (Point::Support(k / PER_SUPPORT), dof)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the layout of the crate docs, written out by hand for two
    // nodes and one support: x0 y0 tx0 ty0 x1 y1 tx1 ty1 sx sy.
    #[test]
    fn layout_of_two_nodes_and_a_support() {
        let m = DofMap {
            rotor_nodes: 2,
            supports: 1,
        };
        assert_eq!(m.len(), 10);
        assert_eq!(m.rotor(1, Dof::Y), 5);
        assert_eq!(m.rotor(0, Dof::ThetaY), 3);
        assert_eq!(m.support(0, Axis::X), 8);
        assert_eq!(m.point(Point::Support(0), Axis::Y), 9);
        assert_eq!(m.point(Point::Rotor(1), Axis::X), 4);
        for i in 0..m.len() {
            let (p, d) = m.describe(i);
            let back = match p {
                Point::Rotor(n) => m.rotor(n, d),
                Point::Support(j) => m.support(j, if d == Dof::X { Axis::X } else { Axis::Y }),
            };
            assert_eq!(back, i);
        }
    }
}
