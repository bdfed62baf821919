//! The one place clarabel is called: small LP/QP subproblems
//! `min 1/2 z'Pz + q'z  s.t.  A_eq z = b_eq,  A z <= b`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

/// A sparse row: `(column, value)` pairs and the right-hand side.
pub type Row = (Vec<(usize, f64)>, f64);

/// Why a subproblem has no solution.
#[derive(Debug, Clone, PartialEq)]
pub enum LpFailure {
    /// The constraints cannot all hold.
    Infeasible,
    /// The solver stopped without a solution (its status, as text).
    Failed(String),
}

/// A solution: primal `x` and the multipliers of the rows (equalities first).
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Primal solution.
    pub x: Vec<f64>,
    /// Row multipliers, `>= 0` for the inequalities.
    pub z: Vec<f64>,
}

/// The rows `eq` then `le` as one n-column matrix: the matrix
/// [`CscMatrix::new_from_triplets`] makes of their entries (columns in
/// order, each column's rows in order, every entry kept, zeros too), built
/// in one counting pass instead of a sort. Rows that name a column twice
/// are summed there, so they go through the triplets.
fn constraint_matrix(n: usize, eq: &[Row], le: &[Row]) -> CscMatrix<f64> {
    let rows = || eq.iter().chain(le);
    let mut colptr = vec![0usize; n + 1];
    for (cols, _) in rows() {
        for &(c, _) in cols {
            colptr[c + 1] += 1;
        }
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let nnz = colptr[n];
    let (mut rowval, mut nzval) = (vec![0usize; nnz], vec![0.0; nnz]);
    let mut next = colptr.clone();
    let mut repeated = false;
    for (r, (cols, _)) in rows().enumerate() {
        for &(c, v) in cols {
            let k = next[c];
            repeated |= k > colptr[c] && rowval[k - 1] == r;
            rowval[k] = r;
            nzval[k] = v;
            next[c] += 1;
        }
    }
    let m = eq.len() + le.len();
    if !repeated {
        return CscMatrix::new(m, n, colptr, rowval, nzval);
    }
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    for (r, (cols, _)) in rows().enumerate() {
        for &(c, v) in cols {
            ai.push(r);
            aj.push(c);
            av.push(v);
        }
    }
    CscMatrix::new_from_triplets(m, n, ai, aj, av)
}

/// An inequality matrix by columns (compressed sparse column: each
/// column's rows ascending), built where its structure is known, without
/// the rows of [`Row`].
pub struct Columns(CscMatrix<f64>);

impl Columns {
    /// The `rows` x `colptr.len() - 1` matrix of column `c`'s entries
    /// `rowval[colptr[c]..colptr[c + 1]]`, `nzval[..]` (rows ascending).
    pub fn new(rows: usize, colptr: Vec<usize>, rowval: Vec<usize>, nzval: Vec<f64>) -> Self {
        debug_assert!(colptr
            .windows(2)
            .all(|w| rowval[w[0]..w[1]].windows(2).all(|r| r[0] < r[1])));
        let n = colptr.len() - 1;
        Columns(CscMatrix::new(rows, n, colptr, rowval, nzval))
    }

    /// The matrix clarabel's sorting constructor
    /// ([`CscMatrix::new_from_triplets`]) makes of `rows` (n columns).
    #[cfg(test)]
    pub(crate) fn from_rows_sorted(n: usize, rows: &[Row]) -> Self {
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        for (r, (cols, _)) in rows.iter().enumerate() {
            for &(c, v) in cols {
                ai.push(r);
                aj.push(c);
                av.push(v);
            }
        }
        Columns(CscMatrix::new_from_triplets(rows.len(), n, ai, aj, av))
    }

    /// Whether both are the same matrix to the bit (sizes, structure,
    /// values).
    #[cfg(test)]
    pub(crate) fn same_bits(&self, other: &Columns) -> bool {
        let (a, b) = (&self.0, &other.0);
        a.m == b.m
            && a.n == b.n
            && a.colptr == b.colptr
            && a.rowval == b.rowval
            && a.nzval.len() == b.nzval.len()
            && a.nzval
                .iter()
                .zip(&b.nzval)
                .all(|(x, y)| x.to_bits() == y.to_bits())
    }
}

/// Solve an LP or a QP with diagonal `p_diag`.
pub fn solve(
    n: usize,
    p_diag: &[f64],
    q: &[f64],
    eq: &[Row],
    le: &[Row],
) -> Result<Vec<f64>, LpFailure> {
    let p: Vec<(usize, usize, f64)> = p_diag
        .iter()
        .enumerate()
        .filter(|(_, v)| **v != 0.0)
        .map(|(i, &v)| (i, i, v))
        .collect();
    solve_qp(n, &p, q, eq, le).map(|s| s.x)
}

/// Solve a QP; `p` lists the entries `(i, j, v)` of P with `i <= j` (upper triangle).
pub fn solve_qp(
    n: usize,
    p: &[(usize, usize, f64)],
    q: &[f64],
    eq: &[Row],
    le: &[Row],
) -> Result<Solution, LpFailure> {
    solve_qp_refined(n, p, q, eq, le, true)
}

/// [`solve_qp`], with each interior-point step's KKT solve refined
/// iteratively (`refine`, clarabel's default) or not. The method's
/// stopping tests are on the true residuals either way, so both meet the
/// same tolerances; without the refinement a step costs a factorisation
/// and two triangular solves less refined: a third of the LP time on
/// lp_rotor's fronts, the optima moved by 1e-7 at most (benches/README.md,
/// issue 17 session 7). An SLP step, whose worth the solver checks on the
/// true problem, does without; a reported design's LP keeps it.
pub fn solve_qp_refined(
    n: usize,
    p: &[(usize, usize, f64)],
    q: &[f64],
    eq: &[Row],
    le: &[Row],
    refine: bool,
) -> Result<Solution, LpFailure> {
    let a = constraint_matrix(n, eq, le);
    let b: Vec<f64> = eq.iter().chain(le).map(|(_, rhs)| *rhs).collect();
    solve_matrix(n, p, q, &a, &b, eq.len(), refine, None)
}

/// [`solve_qp_refined`] without equalities, the inequalities `A z <= b`
/// given as [`Columns`]: the same solve to the bit as of the rows that
/// make `a` ([`constraint_matrix`]); with `tolerance`, clarabel's gap and
/// feasibility tolerances at it (absolute and relative; clarabel's 1e-8
/// without).
#[allow(clippy::too_many_arguments)] // the LP's data and two settings
pub fn solve_columns_refined(
    n: usize,
    p: &[(usize, usize, f64)],
    q: &[f64],
    a: &Columns,
    b: &[f64],
    refine: bool,
    tolerance: Option<f64>,
) -> Result<Solution, LpFailure> {
    solve_matrix(n, p, q, &a.0, b, 0, refine, tolerance)
}

/// The solve of `min 1/2 z'Pz + q'z` with the first `n_eq` rows of
/// `A z (=, <=) b` equalities, the rest inequalities.
#[allow(clippy::too_many_arguments)] // the LP's data and two settings
fn solve_matrix(
    n: usize,
    p: &[(usize, usize, f64)],
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    n_eq: usize,
    refine: bool,
    tolerance: Option<f64>,
) -> Result<Solution, LpFailure> {
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for &(i, j, v) in p {
        debug_assert!(i <= j, "upper triangle only");
        pi.push(i);
        pj.push(j);
        pv.push(v);
    }
    let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
    let n_le = b.len() - n_eq;
    let mut cones = Vec::new();
    if n_eq > 0 {
        cones.push(ZeroConeT(n_eq));
    }
    if n_le > 0 {
        cones.push(NonnegativeConeT(n_le));
    }
    let mut builder = DefaultSettingsBuilder::default();
    builder
        .verbose(false)
        .max_iter(200)
        .iterative_refinement_enable(refine);
    if let Some(t) = tolerance {
        builder.tol_gap_abs(t).tol_gap_rel(t).tol_feas(t);
    }
    let settings = builder
        .build()
        .map_err(|e| LpFailure::Failed(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, q, a, b, &cones, settings)
        .map_err(|e| LpFailure::Failed(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Solution {
            x: solver.solution.x.clone(),
            z: solver.solution.z.clone(),
        }),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(LpFailure::Infeasible)
        }
        s => Err(LpFailure::Failed(format!("{s:?}"))),
    }
}
