//! A trust-region sequential linear programming (SLP) solver for
//! constrained minimax problems: minimise `max_k a_k(x)` subject to
//! `g_j(x) <= 0` and bounds. Each iteration linearises every sample and
//! constraint and solves the elastic step (slacks on the constraints, so it
//! is always feasible) inside a box trust region; the step is accepted on
//! the l1 merit `max_k a_k + mu sum max(0, g_j)`. A rejected step that the
//! constraints' curvature made infeasible gets a second-order correction
//! (without it the steps along a curved active constraint, the power
//! budget, crawl). A damped-BFGS curvature model was tried and removed: on
//! lp_rotor it inflated on the non-smooth maximum and stalled the steps.
//! Tried again on the fronts (issue 17 session 6) as a QP step with a
//! damped BFGS model of the Lagrangian from the step's own multipliers
//! (stationarity checked by the plain step, violated constraints left out
//! of the model): more iterations than the plain step on both fronts and
//! the low branch's optima up to 0.5 % worse (benches/README.md).

use super::lp;
use super::name::Name;
use serde::{Deserialize, Serialize};

/// A value with its gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearised {
    /// What it is (for reports; text by [`std::fmt::Display`]).
    pub name: Name,
    /// Value.
    pub value: f64,
    /// Gradient.
    pub grad: Vec<f64>,
}

/// A point's samples and constraints.
pub type Values = (Vec<Linearised>, Vec<Linearised>);

/// A test of a trial's values so far ([`Minimax::trial_unless`]).
pub type Rejected<'a> = dyn Fn(&[Linearised], &[Linearised]) -> bool + 'a;

/// The problem as the solver sees it.
pub trait Minimax {
    /// The error of an evaluation.
    type Error;
    /// Number of variables.
    fn dim(&self) -> usize;
    /// Lower and upper bounds.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Objective samples (the objective is their maximum) and constraints.
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Self::Error>;
    /// The same at a trial point, which the solver may reject: the values
    /// exactly as [`Minimax::evaluate`] gives them, the gradients left out
    /// (any) when [`Minimax::trial_values_only`] says so. By default
    /// [`Minimax::evaluate`].
    fn trial(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Self::Error> {
        self.evaluate(x)
    }
    /// [`Minimax::trial`], or `None` once `rejected` holds of lower bounds
    /// of its values (each sample and constraint at most its value at
    /// `x`, in [`Minimax::evaluate`]'s order): the solver asks so where it
    /// rejects the trial whatever its values above those, and `rejected`
    /// stays true as any of them grows. By default the whole trial.
    fn trial_unless(
        &self,
        x: &[f64],
        rejected: &Rejected<'_>,
    ) -> Result<Option<Values>, Self::Error> {
        let _ = rejected;
        self.trial(x).map(Some)
    }
    /// Whether [`Minimax::trial`] leaves the gradients out (they cost more
    /// than the values): an accepted trial is evaluated again, with them.
    fn trial_values_only(&self) -> bool {
        false
    }
    /// Where the outcomes of its step LPs are kept for a solve that meets
    /// the same LP again ([`KeptSteps`]; none by default: nowhere).
    fn kept_steps(&self) -> Option<&KeptSteps> {
        None
    }
}

/// A step LP's outcome, as [`lp::solve_columns_refined`] gives it.
type StepOutcome = Result<lp::Solution, lp::LpFailure>;

/// The outcomes of step LPs, by every bit of their data and settings
/// ([`StepLp::key`]). clarabel is deterministic, so a kept outcome is the
/// solve's own to the bit, whichever solve or thread made it first: only
/// the work is saved. A front's solves from one start at budgets their
/// first steps do not reach solve the same LPs (the budget's row is out
/// of reach, [`StepRows::Attainable`]): 302 of `run`'s 6 320 LPs on
/// lp_rotor (benches/README.md, issue 17 session 19).
#[derive(Default)]
pub struct KeptSteps(std::sync::Mutex<StepsByBits>);

/// Outcomes by their LPs' bits ([`KeptSteps`]).
type StepsByBits =
    std::collections::HashMap<Vec<u64>, StepOutcome, std::hash::BuildHasherDefault<BitsHasher>>;

/// A multiply-rotate hash of 8-byte words, for keys that are bits of
/// floats made by the program (no adversary to guard against): the
/// default SipHash of a step LP's few hundred words cost a tenth of the
/// LP's work its kept outcome saved.
#[derive(Default)]
struct BitsHasher(u64);

impl std::hash::Hasher for BitsHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            let mut b = [0u8; 8];
            b.copy_from_slice(w);
            self.write_u64(u64::from_le_bytes(b));
        }
        for &b in words.remainder() {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

impl KeptSteps {
    fn get(&self, key: &[u64]) -> Option<StepOutcome> {
        self.0.lock().ok()?.get(key).cloned()
    }

    fn keep(&self, key: Vec<u64>, outcome: StepOutcome) {
        if let Ok(mut m) = self.0.lock() {
            m.insert(key, outcome);
        }
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The predicted improvement fell below the tolerance.
    Converged,
    /// The trust region shrank below its minimum.
    RadiusCollapsed,
    /// The iteration limit was reached.
    IterationLimit,
    /// Converged, but the constraints cannot be met.
    Infeasible,
    /// Given up infeasible before the limit, stalled far from feasible
    /// ([`SlpSettings::give_up`]).
    GivenUp,
}

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlpSettings {
    /// Initial trust radius (variable units; 0.5).
    pub radius: f64,
    /// Smallest radius before giving up (1e-6).
    pub min_radius: f64,
    /// Iteration limit (100).
    pub max_iterations: usize,
    /// Relative tolerance on the predicted merit decrease (1e-6).
    pub tolerance: f64,
    /// The same while the point is infeasible (none: `tolerance`): a solve
    /// stopped early on a loose `tolerance` must not stop short of
    /// feasibility, where a point is no design at all.
    pub infeasible_tolerance: Option<f64>,
    /// Constraint violation accepted as feasible (1e-6).
    pub feasibility: f64,
    /// Quadratic regularisation of the step (1e-6): picks the shortest step
    /// where the LP has many solutions.
    pub regularisation: f64,
    /// Iterations spent, at the limit, on restoring feasibility with a
    /// thousandfold penalty if the point is still infeasible (20; 0 for a
    /// scout whose infeasible end is given up anyway).
    pub restoration_iterations: usize,
    /// The l1 penalty on the constraints' violations in the merit and the
    /// step's LP, per unit of the starting objective's magnitude (100). An
    /// exact penalty needs only to exceed the constraints' multipliers; a
    /// far larger one narrows the merit's valley along a curved active
    /// constraint, and the steps crawl along it (lp_rotor's fronts: 10
    /// takes 0.68 of the iterations of 100, benches/README.md, issue 17
    /// session 9).
    pub penalty: f64,
    /// Whether each step's LP refines its KKT solves (true, clarabel's
    /// default; false for the damper design, where it was a third of the
    /// LP time: [`lp::solve_qp_refined`]).
    pub step_refinement: bool,
    /// When to give an infeasible solve up before its limit (none: never).
    pub give_up: Option<GiveUp>,
    /// The step LPs' gap and feasibility tolerances (none: clarabel's,
    /// 1e-8): [`lp::solve_columns_refined`].
    pub step_tolerance: Option<f64>,
    /// The rows each step LP is solved on (every row: [`StepRows::All`]).
    /// [`StepRows::Attainable`] is the same LP's optimum on fewer rows, but
    /// the solver's iterates, so the path's last bits, are not the same.
    pub step_rows: StepRows,
}

/// An infeasible solve given up before its limit: where the violation is
/// above `violation` and fell by less than `decrease` of itself over the
/// last `window` accepted steps (a rejected step moves nothing, so it
/// says nothing of a stall), the solve stops ([`Termination::GivenUp`]).
/// For a solve whose infeasible end is discarded anyway (a front's
/// scout): a point stalled that far from feasible is not on its way to a
/// design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiveUp {
    /// The sum of violations above which a stall gives up (normalised).
    pub violation: f64,
    /// Accepted steps the decrease is measured over.
    pub window: usize,
    /// The least relative decrease over the window that goes on.
    pub decrease: f64,
}

impl GiveUp {
    /// Whether `history` (the violation at the start and after each
    /// accepted step, the last now) says give up.
    fn stalled(&self, history: &[f64]) -> bool {
        let Some(&now) = history.last() else {
            return false;
        };
        let n = history.len();
        n > self.window && now > self.violation && {
            let then = history[n - 1 - self.window];
            then - now < self.decrease * then
        }
    }
}

impl SlpSettings {
    /// The relative predicted decrease below which a solve stops, at a
    /// point of constraint violation `violation`: an infeasible point's
    /// own tolerance where one is set (a loose solve stops short of its
    /// optimum, not of feasibility).
    fn stop_tolerance(&self, violation: f64) -> f64 {
        match self.infeasible_tolerance {
            Some(t) if violation > self.feasibility => t,
            _ => self.tolerance,
        }
    }
}

impl Default for SlpSettings {
    fn default() -> Self {
        SlpSettings {
            radius: 0.5,
            min_radius: 1e-6,
            max_iterations: 100,
            tolerance: 1e-6,
            infeasible_tolerance: None,
            feasibility: 1e-6,
            regularisation: 1e-6,
            restoration_iterations: 20,
            penalty: 100.0,
            step_refinement: true,
            give_up: None,
            step_tolerance: None,
            step_rows: StepRows::All,
        }
    }
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlpResult {
    /// Final point.
    pub x: Vec<f64>,
    /// Objective there.
    pub objective: f64,
    /// Sum of constraint violations there.
    pub violation: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Problem evaluations.
    pub evaluations: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// Constraints active (within 1e-4) at the end.
    pub active: Vec<String>,
}

/// The minimax objective: the largest sample.
pub fn objective(samples: &[Linearised]) -> f64 {
    samples
        .iter()
        .map(|s| s.value)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The sum of constraint violations.
pub fn violation(cons: &[Linearised]) -> f64 {
    cons.iter().map(|c| c.value.max(0.0)).sum()
}

/// The names of the constraints active (within 1e-4).
pub fn active(cons: &[Linearised]) -> Vec<String> {
    cons.iter()
        .filter(|c| c.value > -1e-4)
        .map(|c| c.name.to_string())
        .collect()
}

/// The elastic LP of one step: variables `d` (n), the epigraph `t`, one
/// slack per constraint; `min t + mu sum slacks` inside the box trust region.
struct StepLp<'a> {
    samples: &'a [Linearised],
    cons: &'a [Linearised],
    n: usize,
    q: Vec<f64>,
    p: Vec<(usize, usize, f64)>,
    /// The right-hand sides of every row ([`step_matrix`]'s order).
    b: Vec<f64>,
    /// [`SlpSettings::step_refinement`].
    refine: bool,
    /// [`SlpSettings::step_tolerance`].
    tolerance: Option<f64>,
    /// [`SlpSettings::step_rows`].
    rows: StepRows,
    /// [`Minimax::kept_steps`].
    kept: Option<&'a KeptSteps>,
}

impl<'a> StepLp<'a> {
    /// The same LP, its outcomes kept in `kept` ([`Minimax::kept_steps`]).
    fn kept_in(self, kept: Option<&'a KeptSteps>) -> Self {
        StepLp { kept, ..self }
    }

    /// The step LP with right-hand sides `b`, its outcome kept
    /// ([`KeptSteps`]) or solved ([`StepLp::solve_rows`]).
    fn solve(&self, b: &[f64]) -> StepOutcome {
        let Some(kept) = self.kept else {
            return self.solve_rows(b);
        };
        let key = self.key(b);
        if let Some(outcome) = kept.get(&key) {
            return outcome;
        }
        let outcome = self.solve_rows(b);
        kept.keep(key, outcome.clone());
        outcome
    }

    /// Every bit the outcome of [`StepLp::solve_rows`] with right-hand
    /// sides `b` depends on: the sizes and settings, then `q`, `P`, `b`
    /// and every gradient (the sizes fix where each part ends).
    fn key(&self, b: &[f64]) -> Vec<u64> {
        let (n, ns, m) = (self.n, self.samples.len(), self.cons.len());
        let bits = |v: &f64| v.to_bits();
        let mut key = Vec::with_capacity(8 + 3 * self.p.len() + 2 * b.len() + (ns + m) * n);
        key.extend([n, ns, m, self.p.len(), b.len()].map(|v| v as u64));
        key.push(self.refine as u64);
        key.push(self.tolerance.map_or(u64::MAX, |t| t.to_bits()));
        key.push(self.rows as u64);
        key.extend(self.q.iter().map(bits));
        for &(i, j, v) in &self.p {
            key.extend([i as u64, j as u64, v.to_bits()]);
        }
        key.extend(b.iter().map(bits));
        for a in self.samples.iter().chain(self.cons) {
            key.extend(a.grad[..n].iter().map(bits));
        }
        key
    }

    /// The step LP with right-hand sides `b` (its own, or a second-order
    /// correction's), solved on every row or on those that can be active
    /// ([`StepRows`]). The solution has every variable and every row's
    /// multiplier: a left-out constraint's slack and a left-out sample's
    /// multiplier are 0, their values at the full LP's optimum; a left-out
    /// constraint's two multipliers are given as 0 too (the slack sign's
    /// is `mu` in the full LP: nothing reads them).
    fn solve_rows(&self, b: &[f64]) -> StepOutcome {
        let (n, ns, m) = (self.n, self.samples.len(), self.cons.len());
        let (ks, kc) = match self.rows {
            StepRows::All => ((0..ns).collect(), (0..m).collect()),
            StepRows::Attainable => attainable(self.samples, self.cons, n, b),
        };
        if ks.len() == ns && kc.len() == m {
            let a = step_matrix(&grads(self.samples), &grads(self.cons), n);
            return lp::solve_columns_refined(
                n + 1 + m,
                &self.p,
                &self.q,
                &a,
                b,
                self.refine,
                self.tolerance,
            );
        }
        let sg: Vec<&[f64]> = ks
            .iter()
            .map(|&k| self.samples[k].grad.as_slice())
            .collect();
        let cg: Vec<&[f64]> = kc.iter().map(|&j| self.cons[j].grad.as_slice()).collect();
        let a = step_matrix(&sg, &cg, n);
        let mut q: Vec<f64> = self.q[..=n].to_vec();
        q.extend(kc.iter().map(|&j| self.q[n + 1 + j]));
        let mut br: Vec<f64> = ks.iter().map(|&k| b[k]).collect();
        for &j in &kc {
            br.extend([b[ns + 2 * j], b[ns + 2 * j + 1]]);
        }
        br.extend_from_slice(&b[ns + 2 * m..]);
        let sol = lp::solve_columns_refined(
            n + 1 + kc.len(),
            &self.p,
            &q,
            &a,
            &br,
            self.refine,
            self.tolerance,
        )?;
        let mut x = vec![0.0; n + 1 + m];
        x[..=n].copy_from_slice(&sol.x[..=n]);
        let mut z = vec![0.0; b.len()];
        for (r, &k) in ks.iter().enumerate() {
            z[k] = sol.z[r];
        }
        let nk = ks.len();
        for (r, &j) in kc.iter().enumerate() {
            x[n + 1 + j] = sol.x[n + 1 + r];
            z[ns + 2 * j] = sol.z[nk + 2 * r];
            z[ns + 2 * j + 1] = sol.z[nk + 2 * r + 1];
        }
        z[ns + 2 * m..].copy_from_slice(&sol.z[nk + 2 * kc.len()..]);
        Ok(lp::Solution { x, z })
    }
}

/// The gradients of `v`.
fn grads(v: &[Linearised]) -> Vec<&[f64]> {
    v.iter().map(|a| a.grad.as_slice()).collect()
}

/// Which rows a step LP is solved on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepRows {
    /// Every sample's and every constraint's.
    All,
    /// Those that can be active somewhere in the trust region: a sample
    /// whose linearisation is below another's everywhere in the box never
    /// sets the epigraph `t`, and a constraint whose linearisation holds
    /// everywhere in it keeps its slack at 0. Leaving them (and such a
    /// constraint's slack) out leaves the LP's optimum where it is, exactly.
    /// On lp_rotor's fronts about half the constraints and samples are out
    /// of reach (the robust optimiser's scenarios: three quarters), and the
    /// step LPs take 0.5 of the instructions (benches/README.md, issue 17
    /// session 18).
    Attainable,
}

/// The relative margin by which a row must be out of reach to be left
/// out: far above the rounding of its bounds (a few ulps), so no row the
/// optimum could touch is dropped.
const REACH_MARGIN: f64 = 1e-9;

/// The samples and constraints of the step LP with right-hand sides `b`
/// that can be active in its box ([`StepRows::Attainable`]), in order.
fn attainable(
    samples: &[Linearised],
    cons: &[Linearised],
    n: usize,
    b: &[f64],
) -> (Vec<usize>, Vec<usize>) {
    let (ns, m) = (samples.len(), cons.len());
    let box_ = &b[ns + 2 * m..];
    // the least and greatest of grad . d over the box, and the size of
    // its terms (for the margin)
    let range = |g: &[f64]| {
        let (mut lo, mut hi, mut size) = (0.0, 0.0, 0.0);
        for (i, &gi) in g.iter().enumerate().take(n) {
            let (u, l) = (gi * box_[2 * i], -gi * box_[2 * i + 1]);
            lo += u.min(l);
            hi += u.max(l);
            size += u.abs().max(l.abs());
        }
        (lo, hi, size)
    };
    let ranges: Vec<(f64, f64, f64)> = samples.iter().map(|a| range(&a.grad)).collect();
    // t is at least every sample's least value in the box
    let floor = (0..ns)
        .map(|k| ranges[k].0 - b[k])
        .fold(f64::NEG_INFINITY, f64::max);
    let ks = (0..ns)
        .filter(|&k| {
            let (_, hi, size) = ranges[k];
            // written so that a row that is not finite is kept (the LP
            // then fails as it would on every row)
            !(hi - b[k] + REACH_MARGIN * (size + b[k].abs() + floor.abs()) < floor)
        })
        .collect();
    let kc = (0..m)
        .filter(|&j| {
            let rhs = b[ns + 2 * j];
            let (_, hi, size) = range(&cons[j].grad);
            !(hi + REACH_MARGIN * (size + rhs.abs()) < rhs)
        })
        .collect();
    (ks, kc)
}

/// The step LP's inequalities `A z <= b` in rows: each sample `k` (`grad
/// d - t <= -value`), each constraint `j` (`grad d - s_j <= -value`) then
/// its slack's sign (`-s_j <= 0`), then each variable's trust region
/// (`d_i <= upper`, `-d_i <= lower`). Built by columns, each column's
/// rows ascending: the matrix [`lp::solve_qp_refined`] makes of those rows
/// (every entry kept, zeros too), without a vector a row. `samples` and
/// `cons` are the gradients.
fn step_matrix(samples: &[&[f64]], cons: &[&[f64]], n: usize) -> lp::Columns {
    let (ns, m) = (samples.len(), cons.len());
    let rows = ns + 2 * m + 2 * n;
    let nnz = (ns + m) * n + 2 * n + ns + 2 * m;
    let mut colptr = Vec::with_capacity(n + 2 + m);
    let (mut rowval, mut nzval) = (Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    colptr.push(0);
    for i in 0..n {
        for (k, a) in samples.iter().enumerate() {
            rowval.push(k);
            nzval.push(a[i]);
        }
        for (j, c) in cons.iter().enumerate() {
            rowval.push(ns + 2 * j);
            nzval.push(c[i]);
        }
        rowval.extend([ns + 2 * m + 2 * i, ns + 2 * m + 2 * i + 1]);
        nzval.extend([1.0, -1.0]);
        colptr.push(rowval.len());
    }
    rowval.extend(0..ns);
    nzval.extend(std::iter::repeat_n(-1.0, ns));
    colptr.push(rowval.len());
    for j in 0..m {
        rowval.extend([ns + 2 * j, ns + 2 * j + 1]);
        nzval.extend([-1.0, -1.0]);
        colptr.push(rowval.len());
    }
    lp::Columns::new(rows, colptr, rowval, nzval)
}

#[allow(clippy::too_many_arguments)] // the step's data, each its own quantity
fn step_lp<'a>(
    samples: &'a [Linearised],
    cons: &'a [Linearised],
    x: &[f64],
    (lb, ub): (&[f64], &[f64]),
    radius: f64,
    mu: f64,
    scale: f64,
    s: &SlpSettings,
) -> StepLp<'a> {
    let n = x.len();
    debug_assert!(samples.iter().chain(cons).all(|a| a.grad.len() == n));
    let m = cons.len();
    let nv = n + 1 + m;
    let mut q = vec![0.0; nv];
    q[n] = 1.0;
    for j in 0..m {
        q[n + 1 + j] = mu;
    }
    let mut pd = vec![0.0; nv];
    for v in pd.iter_mut().take(n) {
        *v = s.regularisation * scale;
    }
    let mut b = Vec::with_capacity(samples.len() + 2 * m + 2 * n);
    b.extend(samples.iter().map(|a| -a.value));
    for c in cons {
        b.extend([-c.value, 0.0]);
    }
    for i in 0..n {
        b.push(radius.min(ub[i] - x[i]).max(0.0));
        b.push(radius.min(x[i] - lb[i]).max(0.0));
    }
    let p: Vec<(usize, usize, f64)> = (0..n)
        .filter(|&i| pd[i] != 0.0)
        .map(|i| (i, i, pd[i]))
        .collect();
    StepLp {
        samples,
        cons,
        n,
        q,
        p,
        b,
        refine: s.step_refinement,
        tolerance: s.step_tolerance,
        rows: s.step_rows,
        kept: None,
    }
}

/// `x + d`, clipped to the bounds.
fn stepped(x: &[f64], d: &[f64], lb: &[f64], ub: &[f64]) -> Vec<f64> {
    x.iter()
        .zip(d)
        .zip(lb.iter().zip(ub))
        .map(|((v, dv), (l, u))| (v + dv).clamp(*l, *u))
        .collect()
}

/// A trial point with its samples, constraints and merit.
type Trial = (Vec<f64>, Vec<Linearised>, Vec<Linearised>, f64);

/// Whether a trial of merit `tphi` is taken, from merit `phi` and the
/// step's `predicted` improvement.
fn accepted(phi: f64, predicted: f64, tphi: f64) -> bool {
    (phi - tphi) / predicted > 0.1 && tphi.is_finite()
}

/// Second-order correction: the constraints' curvature, not the step, made
/// the trial infeasible (the Maratos effect); re-solve with their values at
/// the trial point. The corrected trial, if its merit is better. Where the
/// trial (merit `tphi`) is rejected, a correction whose merit is certainly
/// no better than the acceptance's bound is rejected too, whichever is
/// kept: the radius is the same, its values unread, so its runs may end
/// there ([`Minimax::trial_unless`]); one given up so has an infinite
/// merit and no values.
fn second_order<P: Minimax>(
    p: &P,
    lp_: &StepLp,
    tc: &[Linearised],
    x: &[f64],
    d: &[f64],
    (lb, ub): (&[f64], &[f64]),
    (phi, predicted, tphi, mu): (f64, f64, f64, f64),
) -> Result<Option<Trial>, P::Error> {
    let (n, n_samples) = (x.len(), lp_.samples.len());
    let mut b2 = lp_.b.clone();
    for (j, c) in lp_.cons.iter().enumerate() {
        let gd: f64 = c.grad.iter().zip(d).map(|(g, v)| g * v).sum();
        b2[n_samples + 2 * j] = -(tc[j].value - gd);
    }
    let Ok(sol2) = lp_.solve(&b2) else {
        return Ok(None);
    };
    let t2 = stepped(x, &sol2.x[..n], lb, ub);
    let merit = |s: &[Linearised], c: &[Linearised]| objective(s) + mu * violation(c);
    let trial_taken = accepted(phi, predicted, tphi);
    let no_better = |s2: &[Linearised], c2: &[Linearised]| {
        !trial_taken && predicted > 0.0 && mu >= 0.0 && (phi - merit(s2, c2)) / predicted <= 0.1
    };
    let Some((s2, c2)) = p.trial_unless(&t2, &no_better)? else {
        return Ok(Some((t2, Vec::new(), Vec::new(), f64::INFINITY)));
    };
    let phi2 = merit(&s2, &c2);
    Ok(Some((t2, s2, c2, phi2)))
}

/// An accepted trial's samples and constraints with their gradients: the
/// same values, evaluated again where the trial left the gradients out.
fn with_gradients<P: Minimax>(
    p: &P,
    x: &[f64],
    trial: (Vec<Linearised>, Vec<Linearised>),
) -> Result<(Vec<Linearised>, Vec<Linearised>), P::Error> {
    if p.trial_values_only() {
        p.evaluate(x)
    } else {
        Ok(trial)
    }
}

/// `x` clipped to the bounds `[lb, ub]`, entry by entry.
pub fn clipped(x: &[f64], lb: &[f64], ub: &[f64]) -> Vec<f64> {
    x.iter()
        .zip(lb.iter().zip(ub))
        .map(|(v, (l, u))| v.clamp(*l, *u))
        .collect()
}

/// Run the SLP from `x0` (clipped to the bounds).
pub fn solve<P: Minimax>(p: &P, x0: &[f64], s: &SlpSettings) -> Result<SlpResult, P::Error> {
    let n = p.dim();
    let (lb, ub) = p.bounds();
    let mut x = clipped(x0, &lb, &ub);
    let (mut samples, mut cons) = p.evaluate(&x)?;
    let mut evaluations = 1;
    let scale = objective(&samples).abs().max(1e-12);
    let mut mu = s.penalty * scale;
    let merit = |sm: &[Linearised], c: &[Linearised], mu: f64| objective(sm) + mu * violation(c);
    let mut phi = merit(&samples, &cons, mu);
    let mut restoring = 0;
    let mut radius = s.radius;
    let mut termination = Termination::IterationLimit;
    let mut iterations = 0;
    let mut checks = 0;
    // the violation at the start and after each accepted step
    let mut history: Vec<f64> = vec![violation(&cons)];
    loop {
        if let Some(g) = &s.give_up {
            // a feasible point is never given up, whatever `g.violation`
            if g.stalled(&history) && violation(&cons) > s.feasibility {
                termination = Termination::GivenUp;
                break;
            }
        }
        if iterations >= s.max_iterations + restoring {
            // out of iterations: spend a few on feasibility before giving up
            if violation(&cons) > s.feasibility && restoring == 0 && s.restoration_iterations > 0 {
                restoring = s.restoration_iterations;
                mu *= 1e3;
                phi = merit(&samples, &cons, mu);
                radius = radius.max(1e-3);
                continue;
            }
            break;
        }
        iterations += 1;
        let lp_ = step_lp(&samples, &cons, &x, (&lb, &ub), radius, mu, scale, s);
        let lp_ = lp_.kept_in(p.kept_steps());
        let sol = match lp_.solve(&lp_.b) {
            Ok(sol) => sol,
            Err(_) => {
                radius *= 0.25;
                if radius < s.min_radius {
                    termination = Termination::RadiusCollapsed;
                    break;
                }
                continue;
            }
        };
        let z = &sol.x;
        let d = &z[..n];
        let predicted = phi - (z[n] + mu * z[n + 1..].iter().map(|v| v.max(0.0)).sum::<f64>());
        if predicted <= s.stop_tolerance(violation(&cons)) * phi.abs().max(scale) {
            // a small prediction inside a shrunken region says nothing
            // about stationarity: check it on a region of fixed size first
            if checks < 2 && radius < s.radius * 0.2 {
                radius = s.radius * 0.2;
                checks += 1;
                continue;
            }
            termination = Termination::Converged;
            break;
        }
        let mut trial = stepped(&x, d, &lb, &ub);
        let (mut ts, mut tc) = p.trial(&trial)?;
        evaluations += 1;
        let mut tphi = merit(&ts, &tc, mu);
        if (phi - tphi) < 0.1 * predicted
            && violation(&tc) > violation(&cons)
            && tc.len() == cons.len()
        {
            let corrected =
                second_order(p, &lp_, &tc, &x, d, (&lb, &ub), (phi, predicted, tphi, mu))?;
            if let Some((t2, s2, c2, phi2)) = corrected {
                evaluations += 1;
                if phi2 < tphi {
                    (trial, ts, tc, tphi) = (t2, s2, c2, phi2);
                }
            }
        }
        let rho = (phi - tphi) / predicted;
        let step = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if accepted(phi, predicted, tphi) {
            (samples, cons) = with_gradients(p, &trial, (ts, tc))?;
            x = trial;
            phi = tphi;
            checks = 0;
            history.push(violation(&cons));
            // expand on a fair model too: the steps of a linear model sit on
            // the trust region, so a radius that only grows at 0.75 crawls
            if rho > 0.5 && step > 0.9 * radius {
                radius *= 2.0;
            }
        } else {
            radius = 0.25 * step.min(radius);
        }
        if rho < 0.25 {
            radius *= 0.5;
        }
        if radius < s.min_radius {
            termination = Termination::RadiusCollapsed;
            break;
        }
    }
    let viol = violation(&cons);
    if viol > s.feasibility && termination != Termination::GivenUp {
        termination = Termination::Infeasible;
    }
    let active = active(&cons);
    Ok(SlpResult {
        objective: objective(&samples),
        violation: viol,
        x,
        iterations,
        evaluations,
        termination,
        active,
    })
}

#[cfg(test)]
mod tests {
    use super::lp::Row;
    use super::*;

    struct Fn<F>(usize, Vec<f64>, Vec<f64>, F);
    /// Samples and constraints.
    type Pair = (Vec<Linearised>, Vec<Linearised>);
    impl<F: std::ops::Fn(&[f64]) -> (Vec<Linearised>, Vec<Linearised>)> Minimax for Fn<F> {
        type Error = ();
        fn dim(&self) -> usize {
            self.0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (self.1.clone(), self.2.clone())
        }
        fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), ()> {
            Ok((self.3)(x))
        }
    }

    fn lin(name: &str, value: f64, grad: Vec<f64>) -> Linearised {
        Linearised {
            name: name.into(),
            value,
            grad,
        }
    }

    // Truth: the step LP's matrix built by columns is the one clarabel's
    // own sorting constructor makes of the step's rows as written out here
    // (samples, each constraint then its slack's sign, then each
    // variable's two trust-region rows), to the bit, zeros kept.
    #[test]
    fn step_matrix_is_the_rows_sorted_by_clarabel() {
        let n = 3;
        let g = |k: usize| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    if (i + k).is_multiple_of(4) {
                        0.0
                    } else {
                        (k * n + i) as f64 * 0.37 - 1.1
                    }
                })
                .collect()
        };
        let samples: Vec<Linearised> = (0..4).map(|k| lin("s", k as f64, g(k))).collect();
        let cons: Vec<Linearised> = (4..6).map(|k| lin("c", -(k as f64), g(k))).collect();
        let (ns, m) = (samples.len(), cons.len());
        let mut rows: Vec<Row> = Vec::new();
        for a in &samples {
            let mut row: Vec<(usize, f64)> = a.grad.iter().copied().enumerate().collect();
            row.push((n, -1.0));
            rows.push((row, 0.0));
        }
        for (j, c) in cons.iter().enumerate() {
            let mut row: Vec<(usize, f64)> = c.grad.iter().copied().enumerate().collect();
            row.push((n + 1 + j, -1.0));
            rows.push((row, 0.0));
            rows.push((vec![(n + 1 + j, -1.0)], 0.0));
        }
        for i in 0..n {
            rows.push((vec![(i, 1.0)], 0.0));
            rows.push((vec![(i, -1.0)], 0.0));
        }
        assert_eq!(rows.len(), ns + 2 * m + 2 * n);
        let sorted = lp::Columns::from_rows_sorted(n + 1 + m, &rows);
        assert!(step_matrix(&grads(&samples), &grads(&cons), n).same_bits(&sorted));
    }

    // Truth: min t s.t. t >= d (f1), t >= -5 + d / 2 (f2), -3 + d <= 0
    // (g1), -1/2 - d <= 0 (g2), |d| <= 1 has its optimum at d = t = -1/2
    // (g2 active, the slacks 0) in closed form. In the box f2 is at most
    // -4.5, below f1's least value -1, and g1 at most -2: both out of
    // reach, so the attainable LP keeps f1 and g2 alone and has the same
    // optimum, the left-out slack and multipliers 0.
    #[test]
    fn the_attainable_step_lp_drops_the_rows_out_of_reach_and_keeps_the_optimum() {
        let samples = vec![lin("f1", 0.0, vec![1.0]), lin("f2", -5.0, vec![0.5])];
        let cons = vec![lin("g1", -3.0, vec![1.0]), lin("g2", -0.5, vec![-1.0])];
        let solve = |step_rows| {
            let s = SlpSettings {
                step_rows,
                ..Default::default()
            };
            let lp_ = step_lp(
                &samples,
                &cons,
                &[0.0],
                (&[-10.0], &[10.0]),
                1.0,
                100.0,
                1.0,
                &s,
            );
            assert_eq!(attainable(&samples, &cons, 1, &lp_.b), (vec![0], vec![1]));
            lp_.solve(&lp_.b).unwrap()
        };
        for rows in [StepRows::All, StepRows::Attainable] {
            let sol = solve(rows);
            assert_eq!(sol.x.len(), 4);
            assert_eq!(sol.z.len(), 2 + 4 + 2);
            assert!((sol.x[0] + 0.5).abs() < 1e-7, "{rows:?} {:?}", sol.x);
            assert!((sol.x[1] + 0.5).abs() < 1e-7, "{rows:?} {:?}", sol.x);
            assert!(
                sol.x[2].abs() < 1e-7 && sol.x[3].abs() < 1e-7,
                "{:?}",
                sol.x
            );
        }
        let sol = solve(StepRows::Attainable);
        // f2's row, g1's two rows and g1's slack left out: exactly 0
        assert_eq!(
            (sol.z[1], sol.z[2], sol.z[3], sol.x[2]),
            (0.0, 0.0, 0.0, 0.0)
        );
    }

    // Truth: Charalambous-Conn problem 1 (CB2): min max(x1^2 + x2^4,
    // (2 - x1)^2 + (2 - x2)^2, 2 exp(x2 - x1)); optimum 1.9522245 at
    // (1.1390, 0.8996).
    #[test]
    fn charalambous_conn_cb2() {
        let p = Fn(2, vec![-10.0; 2], vec![10.0; 2], |x: &[f64]| {
            let (a, b) = (x[0], x[1]);
            (
                vec![
                    lin("f1", a * a + b.powi(4), vec![2.0 * a, 4.0 * b.powi(3)]),
                    lin(
                        "f2",
                        (2.0 - a).powi(2) + (2.0 - b).powi(2),
                        vec![-2.0 * (2.0 - a), -2.0 * (2.0 - b)],
                    ),
                    lin(
                        "f3",
                        2.0 * (b - a).exp(),
                        vec![-2.0 * (b - a).exp(), 2.0 * (b - a).exp()],
                    ),
                ],
                vec![],
            )
        });
        let r = solve(
            &p,
            &[1.0, -0.1],
            &SlpSettings {
                tolerance: 1e-10,
                min_radius: 1e-9,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.termination, Termination::Converged);
        assert!((r.objective - 1.952_224_5).abs() < 1e-6, "{}", r.objective);
        assert!(
            (r.x[0] - 1.139_0).abs() < 1e-3 && (r.x[1] - 0.899_6).abs() < 1e-3,
            "{:?}",
            r.x
        );
    }

    // Truth: Hock-Schittkowski 22: min (x1 - 2)^2 + (x2 - 1)^2 s.t.
    // x1 + x2 <= 2, x1^2 <= x2; optimum 1 at (1, 1), both constraints active.
    /// Hock-Schittkowski problem 22: min (a - 2)^2 + (b - 1)^2 with
    /// a + b <= 2 and a^2 <= b; its optimum 1 at (1, 1).
    fn hock_schittkowski_22_problem() -> Fn<impl std::ops::Fn(&[f64]) -> Pair> {
        Fn(2, vec![-10.0; 2], vec![10.0; 2], |x: &[f64]| {
            let (a, b) = (x[0], x[1]);
            (
                vec![lin(
                    "f",
                    (a - 2.0).powi(2) + (b - 1.0).powi(2),
                    vec![2.0 * (a - 2.0), 2.0 * (b - 1.0)],
                )],
                vec![
                    lin("sum", a + b - 2.0, vec![1.0, 1.0]),
                    lin("parabola", a * a - b, vec![2.0 * a, -1.0]),
                ],
            )
        })
    }

    /// A problem whose step LPs' outcomes are kept ([`KeptSteps`]).
    struct Keeping<'a, P>(&'a P, KeptSteps);
    impl<P: Minimax> Minimax for Keeping<'_, P> {
        type Error = P::Error;
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            self.0.bounds()
        }
        fn evaluate(&self, x: &[f64]) -> Result<Pair, P::Error> {
            self.0.evaluate(x)
        }
        fn kept_steps(&self) -> Option<&KeptSteps> {
            Some(&self.1)
        }
    }

    // Truth: the same solve with no outcome kept (clarabel run on every
    // step LP). Hock-Schittkowski 22 solved from one start twice with the
    // outcomes kept, then from another start (LPs of its own): each result
    // is the plain solve's to the bit, the second solve of the first start
    // takes every LP from the first's, and a setting the LP reads (its
    // tolerance) keys its LPs apart.
    #[test]
    fn kept_step_outcomes_give_the_solves_without_them_to_the_bit() {
        let p = hock_schittkowski_22_problem();
        let s = SlpSettings::default();
        let loose = SlpSettings {
            step_tolerance: Some(1e-6),
            ..s
        };
        let kept = Keeping(&p, KeptSteps::default());
        let count = |k: &Keeping<'_, _>| k.1 .0.lock().unwrap().len();
        // the results' every float by its bits
        let bits = |r: &SlpResult| {
            let mut v: Vec<u64> = r.x.iter().map(|x| x.to_bits()).collect();
            v.extend([r.objective.to_bits(), r.violation.to_bits()]);
            (
                v,
                r.iterations,
                r.evaluations,
                r.termination,
                r.active.clone(),
            )
        };
        let first = solve(&kept, &[2.0, 2.0], &s).unwrap();
        assert_eq!(bits(&first), bits(&solve(&p, &[2.0, 2.0], &s).unwrap()));
        let lps = count(&kept);
        assert!(lps >= first.iterations.min(3), "{lps} LPs kept");
        assert_eq!(bits(&solve(&kept, &[2.0, 2.0], &s).unwrap()), bits(&first));
        assert_eq!(count(&kept), lps, "the same solve is every LP kept");
        let other = solve(&kept, &[-3.0, 4.0], &s).unwrap();
        assert_eq!(bits(&other), bits(&solve(&p, &[-3.0, 4.0], &s).unwrap()));
        assert!(count(&kept) > lps);
        let before = count(&kept);
        let l = solve(&kept, &[2.0, 2.0], &loose).unwrap();
        assert_eq!(bits(&l), bits(&solve(&p, &[2.0, 2.0], &loose).unwrap()));
        assert!(count(&kept) > before, "another tolerance, other LPs");
    }

    #[test]
    fn hock_schittkowski_22() {
        let p = hock_schittkowski_22_problem();
        let r = solve(&p, &[2.0, 2.0], &SlpSettings::default()).unwrap();
        assert!(
            matches!(
                r.termination,
                Termination::Converged | Termination::RadiusCollapsed
            ),
            "{:?}",
            r.termination
        );
        assert!(
            (r.objective - 1.0).abs() < 1e-5 && r.violation < 1e-6,
            "{r:?}"
        );
        assert_eq!(r.active.len(), 2);
    }

    /// min x s.t. (x - 5)^2 <= 1: feasible on [4, 6], the optimum x = 4.
    fn ring() -> Fn<impl std::ops::Fn(&[f64]) -> Pair> {
        Fn(1, vec![-20.0], vec![20.0], |x: &[f64]| {
            (
                vec![lin("f", x[0], vec![1.0])],
                vec![lin(
                    "ring",
                    (x[0] - 5.0).powi(2) - 1.0,
                    vec![2.0 * (x[0] - 5.0)],
                )],
            )
        })
    }

    // Truth: min x s.t. (x - 5)^2 <= 1 has its feasible set [4, 6] and its
    // optimum x = 4 in closed form. From x = -10 two iterations of 0.5-wide
    // steps cannot reach it: without restoration the solver stops at its
    // limit and says infeasible; with the restoration's 20 iterations it
    // reaches the feasible set (the steps' radius doubles).
    #[test]
    fn restoration_iterations_are_honoured() {
        let p = ring();
        let limited = |restoration_iterations| SlpSettings {
            max_iterations: 2,
            restoration_iterations,
            ..Default::default()
        };
        let none = solve(&p, &[-10.0], &limited(0)).unwrap();
        assert_eq!(none.iterations, 2);
        assert_eq!(none.termination, Termination::Infeasible);
        let restored = solve(&p, &[-10.0], &limited(20)).unwrap();
        assert!(restored.iterations > 2 && restored.iterations <= 22);
        assert!(restored.violation <= 1e-6, "{restored:?}");
        assert!((4.0 - 1e-6..=6.0).contains(&restored.x[0]), "{restored:?}");
    }

    // Truth: y <= 1 and y >= 2 cannot both hold; the sum of their
    // violations is 1 for every y in [1, 2], whatever x. Minimising x
    // from (1000, 1.5) the solve walks down x on that plateau, its
    // violation 1 throughout: near x = -1000 when run out (steps
    // of 0.5, 1, 2, ... take at least 11 iterations), given up by the
    // stall rule when the violation has not fallen by 1 % over 5
    // iterations, so after 5 iterations at most, infeasible, its point
    // the one it stopped at (at most 0.5 + 1 + 2 + 4 + 8 below x = 1000).
    // The ring of `restoration_iterations_are_honoured` ((x - 5)^2 <= 1,
    // feasible on [4, 6]) is reached from x = 4.5 - 9 = -4.5 with the
    // stall rule on: a violation falling by more than 1 % an iteration is
    // never given up, so the solve is the same to the bit.
    #[test]
    fn a_stalled_infeasible_solve_is_given_up_and_a_converging_one_is_not() {
        let give_up = Some(GiveUp {
            violation: 0.1,
            window: 5,
            decrease: 0.01,
        });
        let p = Fn(
            2,
            vec![-1000.0, -10.0],
            vec![1000.0, 10.0],
            |x: &[f64]| {
                (
                    vec![lin("f", x[0], vec![1.0, 0.0])],
                    vec![
                        lin("a", x[1] - 1.0, vec![0.0, 1.0]),
                        lin("b", 2.0 - x[1], vec![0.0, -1.0]),
                    ],
                )
            },
        );
        let limited = |give_up| SlpSettings {
            max_iterations: 40,
            restoration_iterations: 0,
            give_up,
            ..Default::default()
        };
        let full = solve(&p, &[1000.0, 1.5], &limited(None)).unwrap();
        let given_up = solve(&p, &[1000.0, 1.5], &limited(give_up)).unwrap();
        assert!(full.iterations >= 11, "{full:?}");
        assert!(full.x[0] < -990.0, "{full:?}");
        assert_eq!(given_up.termination, Termination::GivenUp);
        assert!(given_up.iterations <= 5, "{given_up:?}");
        assert!(given_up.x[0] >= 1000.0 - 15.5 - 1e-9, "{given_up:?}");
        assert!((given_up.violation - 1.0).abs() <= 1e-12, "{given_up:?}");
        assert!((given_up.objective - given_up.x[0]).abs() <= 1e-12);
        let ring = ring();
        let a = solve(&ring, &[-4.5], &limited(None)).unwrap();
        let b = solve(&ring, &[-4.5], &limited(give_up)).unwrap();
        assert!(
            b.violation <= 1e-6 && (4.0 - 1e-6..=6.0).contains(&b.x[0]),
            "{b:?}"
        );
        assert_eq!(a, b);
    }

    // Truth: min 1000 + x s.t. 1 - x <= 0 has its optimum x = 1. From
    // x = 1 - 1e-5 the step to 1 predicts a merit decrease of about
    // mu 1e-5 = 100 * 1000 * 1e-5 = 1 (mu the penalty times the objective's
    // magnitude), below a tolerance of 1e-2 of the merit (about 10): the
    // solve stops where it started, infeasible. With the infeasible
    // tolerance at 1e-6 (1e-3 of the merit) it takes the step and ends
    // feasible at x = 1.
    #[test]
    fn a_loose_tolerance_does_not_stop_an_infeasible_solve() {
        let p = Fn(1, vec![-10.0], vec![10.0], |x: &[f64]| {
            (
                vec![lin("f", 1000.0 + x[0], vec![1.0])],
                vec![lin("g", 1.0 - x[0], vec![-1.0])],
            )
        });
        let loose = SlpSettings {
            tolerance: 1e-2,
            ..Default::default()
        };
        let x0 = [1.0 - 1e-5];
        let stopped = solve(&p, &x0, &loose).unwrap();
        assert_eq!(stopped.termination, Termination::Infeasible, "{stopped:?}");
        assert_eq!(stopped.x, x0);
        let on = solve(
            &p,
            &x0,
            &SlpSettings {
                infeasible_tolerance: Some(1e-6),
                ..loose
            },
        )
        .unwrap();
        assert!(on.violation <= 1e-6, "{on:?}");
        assert!((on.x[0] - 1.0).abs() <= 1e-6, "{on:?}");
    }

    // Truth: an infeasible problem is reported as such, not as an optimum.
    #[test]
    fn infeasible_is_reported() {
        let p = Fn(1, vec![-10.0], vec![10.0], |x: &[f64]| {
            (
                vec![lin("f", x[0], vec![1.0])],
                vec![
                    lin("a", x[0] - 1.0, vec![1.0]),
                    lin("b", 2.0 - x[0], vec![-1.0]),
                ],
            )
        });
        let r = solve(&p, &[0.0], &SlpSettings::default()).unwrap();
        assert_eq!(r.termination, Termination::Infeasible);
    }
}
