//! The five design variables of a damper, by name: `[R, N, V, G, k_m]`.
//! Everything that is per variable (bounds, gradients, exponents of a
//! monomial, the optimiser's logarithms) is a [`PerVar`], indexed by [`Var`],
//! so no code depends on the position of a variable.

use serde::{Deserialize, Serialize};
use std::ops::{Index, IndexMut};

/// One design variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Var {
    /// Total circuit resistance (ohm).
    R,
    /// Turns per electromagnet.
    N,
    /// Supply voltage (V).
    V,
    /// Nominal air gap (m).
    G,
    /// Mechanical spring (N/m).
    Km,
}

impl Var {
    /// Every variable, in the order of [`PerVar`]'s storage.
    pub const ALL: [Var; 5] = [Var::R, Var::N, Var::V, Var::G, Var::Km];
    /// Number of variables.
    pub const COUNT: usize = 5;

    /// Position in [`PerVar`]'s storage (and in the optimiser's vector, per damper).
    pub fn index(self) -> usize {
        match self {
            Var::R => 0,
            Var::N => 1,
            Var::V => 2,
            Var::G => 3,
            Var::Km => 4,
        }
    }

    /// The name of the variable in the problem file and the tables.
    pub fn key(self) -> &'static str {
        match self {
            Var::R => "r_ohm",
            Var::N => "n_turns",
            Var::V => "v_volt",
            Var::G => "gap_m",
            Var::Km => "k_m_n_per_m",
        }
    }
}

/// One value per design variable.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PerVar<T>(pub [T; 5]);

impl<T> PerVar<T> {
    /// Each variable's value from `f`.
    pub fn from_fn(mut f: impl FnMut(Var) -> T) -> Self {
        PerVar(Var::ALL.map(&mut f))
    }

    /// The same per variable through `f`.
    pub fn map<U>(&self, mut f: impl FnMut(&T) -> U) -> PerVar<U> {
        PerVar::from_fn(|v| f(&self[v]))
    }

    /// `(variable, value)` in storage order.
    pub fn iter(&self) -> impl Iterator<Item = (Var, &T)> {
        Var::ALL.into_iter().zip(self.0.iter())
    }
}

impl PerVar<f64> {
    /// The unit vector of one variable.
    pub fn unit(var: Var) -> Self {
        PerVar::from_fn(|v| if v == var { 1.0 } else { 0.0 })
    }

    /// `sum_v self[v] * x[v]`, summed in storage order.
    pub fn dot(&self, x: &PerVar<f64>) -> f64 {
        Var::ALL.iter().map(|&v| self[v] * x[v]).sum::<f64>()
    }
}

impl<T> Index<Var> for PerVar<T> {
    type Output = T;
    fn index(&self, v: Var) -> &T {
        &self.0[v.index()]
    }
}

impl<T> IndexMut<Var> for PerVar<T> {
    fn index_mut(&mut self, v: Var) -> &mut T {
        &mut self.0[v.index()]
    }
}
