//! Synchronous unbalance response:
//! `(K - Omega^2 M + i Omega (C + Omega G) + Z_dampers(i Omega)) X = F`.

use super::{orbit_major, LinearSystem};
use crate::error::AnalysisError;
use crate::model::{dof, Dof, Point, UnbalanceCase};
use crate::units::rad_s_to_rpm;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentOpt;
use faer::linalg::solvers::Solve;
use faer::{c64, Mat};
use rayon::prelude::*;
use serde::Serialize;

/// The dynamic stiffness at speed `omega` (the forcing frequency is the speed).
#[allow(non_snake_case)]
pub fn dynamic_stiffness(sys: &LinearSystem, omega: f64) -> Mat<c64> {
    let n = sys.dofs();
    let m = &sys.matrices;
    let mut H = Mat::<c64>::from_fn(n, n, |i, j| {
        c64::new(
            m.K[(i, j)] - omega * omega * m.M[(i, j)],
            omega * (m.C[(i, j)] + omega * m.G[(i, j)]),
        )
    });
    let s = c64::new(0.0, omega);
    for (x, z) in sys.damper_impedances(omega) {
        let zz = z.at(s);
        H[(x, x)] += zz;
        H[(x + 1, x + 1)] += zz;
    }
    for (i, j, dk, dc) in sys.model.speed_delta(omega) {
        H[(i, j)] += c64::new(dk, omega * dc);
    }
    H
}

/// Unbalance force amplitudes (N) for each case, one column per case.
pub fn unbalance_forces(sys: &LinearSystem, cases: &[UnbalanceCase], omega: f64) -> Mat<c64> {
    let n = sys.dofs();
    let mut f = Mat::<c64>::zeros(n, cases.len());
    for (c, case) in cases.iter().enumerate() {
        for (d, disk) in sys.model.disks.iter().enumerate() {
            let amp = disk.mass_kg * disk.eccentricity_m * omega * omega;
            let ph = c64::from_polar(amp, case.phases_rad.get(d).copied().unwrap_or(0.0));
            // Fx = Re(F e^{i w t}) = amp cos(wt + phi), Fy = amp sin(wt + phi) = Re(-i F e^{iwt})
            f[(dof::rotor(disk.node, Dof::X), c)] += ph;
            f[(dof::rotor(disk.node, Dof::Y), c)] += c64::new(0.0, -1.0) * ph;
        }
    }
    f
}

/// Solve `H X = F` by LU, refusing a singular H.
pub fn solve_checked(
    h: &Mat<c64>,
    f: &Mat<c64>,
    context: &str,
    omega: f64,
) -> Result<Mat<c64>, AnalysisError> {
    let lu = h.partial_piv_lu();
    let u = lu.U();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..u.nrows() {
        let v = u[(i, i)].norm();
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let ratio = if hi > 0.0 { lo / hi } else { 0.0 };
    let x = lu.solve(f);
    let finite = (0..x.nrows())
        .all(|i| (0..x.ncols()).all(|j| x[(i, j)].re.is_finite() && x[(i, j)].im.is_finite()));
    if !(ratio > 1e-15) || !finite {
        return Err(AnalysisError::Singular {
            context: context.into(),
            speed_rpm: rad_s_to_rpm(omega),
            pivot_ratio: ratio,
        });
    }
    Ok(x)
}

/// How the harmonic response is solved.
///
/// For an isotropic system (same stiffness, damping and mass in both planes,
/// cross terms only skew, as the gyroscopic ones) the synchronous unbalance
/// response is a pure forward whirl: `Y = -i X` on translations and
/// `theta_x = i theta_y` on rotations. The x-z plane equations then carry
/// everything, in half the unknowns:
/// `H_r[a, b] = H[a, b] + t_b H[a, b']`, with `b'` the y-z partner of `b` and
/// `t_b` its factor. Anything else is solved in full.
#[derive(Debug, Clone, PartialEq)]
pub enum HarmonicSolver {
    /// The full complex system.
    General,
    /// The forward-whirl half system.
    Isotropic(Box<HalfSystem>),
}

/// The forward-whirl half system, ordered for a narrow band:
/// `H_r(w) = P0 + w P1 + w^2 P2` with `P0 = K_r`, `P1 = i C_r`,
/// `P2 = i G_r - M_r` (synchronous: the spin equals the frequency).
#[derive(Debug, Clone, PartialEq)]
pub struct HalfSystem {
    /// x-z plane DOFs (x and theta_y), in solve order.
    pub u_dofs: Vec<usize>,
    /// Their y-z partners (y and theta_x).
    pub partners: Vec<usize>,
    /// Partner amplitude over own amplitude: -i for translations, +i for rotations.
    pub factors: Vec<c64>,
    /// Row-major n_r x n_r coefficient matrices.
    pub p: [Vec<c64>; 3],
    /// Lower and upper bandwidth.
    pub bands: (usize, usize),
}

impl HarmonicSolver {
    /// Choose the solver for `sys`, checking isotropy numerically.
    pub fn for_system(model: &crate::model::Model, m: &crate::model::SystemMatrices) -> Self {
        let n = model.dofs();
        if model.speed_dependent() {
            // isotropy at one speed says nothing about the others
            return HarmonicSolver::General;
        }
        let mut u_dofs = Vec::new();
        let mut partners = Vec::new();
        let mut factors = Vec::new();
        // each support right after the rotor node of its bearing keeps the band narrow
        for i in 0..model.rotor_nodes() {
            u_dofs.extend([dof::rotor(i, Dof::X), dof::rotor(i, Dof::ThetaY)]);
            partners.extend([dof::rotor(i, Dof::Y), dof::rotor(i, Dof::ThetaX)]);
            factors.extend([c64::new(0.0, -1.0), c64::new(0.0, 1.0)]);
            for b in model.bearings.iter().filter(|b| b.node == i) {
                if let Some(j) = b.support {
                    let x = model.x_dof(Point::Support(j));
                    u_dofs.push(x);
                    partners.push(x + 1);
                    factors.push(c64::new(0.0, -1.0));
                }
            }
        }
        for j in 0..model.supports.len() {
            let x = model.x_dof(Point::Support(j));
            if !u_dofs.contains(&x) {
                u_dofs.push(x);
                partners.push(x + 1);
                factors.push(c64::new(0.0, -1.0));
            }
        }
        // the y-z equations must hold for the forward solution:
        // A[a', b] + A[a', b'] t_b = t_a (A[a, b] + A[a, b'] t_b) for A in M, C, G, K
        for a_mat in [&m.M, &m.C, &m.G, &m.K] {
            let scale = (0..n).map(|i| a_mat[(i, i)].abs()).fold(0.0, f64::max).max(
                (0..n)
                    .flat_map(|i| (0..n).map(move |j| (i, j)))
                    .map(|(i, j)| a_mat[(i, j)].abs())
                    .fold(0.0, f64::max),
            );
            for (ia, &a) in u_dofs.iter().enumerate() {
                for (ib, &b) in u_dofs.iter().enumerate() {
                    let (ap, bp, ta, tb) = (partners[ia], partners[ib], factors[ia], factors[ib]);
                    let lhs = c64::new(a_mat[(ap, b)], 0.0) + tb * a_mat[(ap, bp)];
                    let rhs = ta * (c64::new(a_mat[(a, b)], 0.0) + tb * a_mat[(a, bp)]);
                    if (lhs - rhs).norm() > 1e-12 * scale {
                        return HarmonicSolver::General;
                    }
                }
            }
        }
        let nr = u_dofs.len();
        let red = |a_mat: &Mat<f64>| -> Vec<c64> {
            let mut out = vec![c64::new(0.0, 0.0); nr * nr];
            for a in 0..nr {
                for b in 0..nr {
                    out[a * nr + b] = c64::new(a_mat[(u_dofs[a], u_dofs[b])], 0.0)
                        + factors[b] * a_mat[(u_dofs[a], partners[b])];
                }
            }
            out
        };
        let (k, c, g, mm) = (red(&m.K), red(&m.C), red(&m.G), red(&m.M));
        let i = c64::new(0.0, 1.0);
        let p = [
            k,
            c.iter().map(|v| i * v).collect(),
            g.iter().zip(&mm).map(|(g, m)| i * g - m).collect(),
        ];
        let zero = c64::new(0.0, 0.0);
        let bands = super::banded::bandwidths(nr, |a, b| p.iter().any(|pk| pk[a * nr + b] != zero));
        HarmonicSolver::Isotropic(Box::new(HalfSystem {
            u_dofs,
            partners,
            factors,
            p,
            bands,
        }))
    }
}

/// Complex amplitudes of every DOF (m, rad), one column per case.
pub fn response_at(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    omega: f64,
) -> Result<Mat<c64>, AnalysisError> {
    let f = unbalance_forces(sys, cases, omega);
    let HarmonicSolver::Isotropic(h) = &sys.harmonic else {
        return solve_checked(
            &dynamic_stiffness(sys, omega),
            &f,
            "solving the unbalance response",
            omega,
        );
    };
    let nr = h.u_dofs.len();
    let nc = cases.len();
    let w2 = omega * omega;
    let mut a: Vec<c64> = (0..nr * nr)
        .map(|k| h.p[0][k] + h.p[1][k] * omega + h.p[2][k] * w2)
        .collect();
    let s = c64::new(0.0, omega);
    for (x, z) in sys.damper_impedances(omega) {
        let d = h
            .u_dofs
            .iter()
            .position(|&u| u == x)
            .expect("support x DOFs are in the x-z plane");
        a[d * nr + d] += z.at(s);
    }
    let mut b: Vec<c64> = (0..nr * nc)
        .map(|k| f[(h.u_dofs[k / nc], k % nc)])
        .collect();
    let ratio = super::banded::solve_in_place(&mut a, nr, h.bands.0, h.bands.1, &mut b, nc);
    if !(ratio > 1e-15) || b.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
        return Err(AnalysisError::Singular {
            context: "solving the unbalance response".into(),
            speed_rpm: rad_s_to_rpm(omega),
            pivot_ratio: ratio,
        });
    }
    let mut x = Mat::<c64>::zeros(sys.dofs(), nc);
    for c in 0..nc {
        for k in 0..nr {
            x[(h.u_dofs[k], c)] = b[k * nc + c];
            x[(h.partners[k], c)] = h.factors[k] * b[k * nc + c];
        }
    }
    Ok(x)
}

/// Where the response is reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResponsePoint {
    /// Name, e.g. "node2" or "LPC support".
    pub name: String,
    /// The point.
    #[serde(skip)]
    pub point: Point,
}

/// A speed sweep of the unbalance response.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Speeds (rad/s).
    pub speeds_rad_s: Vec<f64>,
    /// Reported points.
    pub points: Vec<ResponsePoint>,
    /// `amplitudes[case][speed][point] = (X, Y)` (m).
    pub amplitudes: Vec<Vec<Vec<(c64, c64)>>>,
}

impl Sweep {
    /// Orbit major semi-axis (m) of `point` in `case` at speed index `s`.
    pub fn major_m(&self, case: usize, s: usize, point: usize) -> f64 {
        let (x, y) = self.amplitudes[case][s][point];
        orbit_major(x, y)
    }
}

/// Sweep the response over `speeds_rad_s` in parallel (order kept).
pub fn sweep(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    points: &[ResponsePoint],
    speeds_rad_s: &[f64],
) -> Result<Sweep, AnalysisError> {
    let per_speed: Vec<Vec<Vec<(c64, c64)>>> = speeds_rad_s
        .par_iter()
        .map(|&w| {
            let x = response_at(sys, cases, w)?;
            Ok((0..cases.len())
                .map(|c| {
                    points
                        .iter()
                        .map(|p| {
                            let i = sys.model.x_dof(p.point);
                            (x[(i, c)], x[(i + 1, c)])
                        })
                        .collect()
                })
                .collect())
        })
        .collect::<Result<_, AnalysisError>>()?;
    let amplitudes = (0..cases.len())
        .map(|c| per_speed.iter().map(|s| s[c].clone()).collect())
        .collect();
    Ok(Sweep {
        speeds_rad_s: speeds_rad_s.to_vec(),
        points: points.to_vec(),
        amplitudes,
    })
}

/// A peak of the largest orbit over a set of points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Orbit major semi-axis (m).
    pub amplitude_m: f64,
    /// Speed (rad/s).
    pub speed_rad_s: f64,
}

struct NegAmplitude<'a> {
    sys: &'a LinearSystem,
    case: &'a UnbalanceCase,
    points: Vec<Point>,
}

impl NegAmplitude<'_> {
    fn amplitude(&self, w: f64) -> Result<f64, AnalysisError> {
        let x = response_at(self.sys, std::slice::from_ref(self.case), w)?;
        Ok(self
            .points
            .iter()
            .map(|&p| {
                let i = self.sys.model.x_dof(p);
                orbit_major(x[(i, 0)], x[(i + 1, 0)])
            })
            .fold(0.0, f64::max))
    }
}

impl CostFunction for NegAmplitude<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, w: &f64) -> Result<f64, argmin::core::Error> {
        Ok(-self.amplitude(*w)?)
    }
}

/// Largest orbit over `point_idx` of the sweep within `[lo, hi]` (rad/s),
/// refined between grid points by Brent's method on the true response.
pub fn peak(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    sweep: &Sweep,
    case: usize,
    point_idx: &[usize],
    lo: f64,
    hi: f64,
) -> Result<Peak, AnalysisError> {
    let amp = |s: usize| {
        point_idx
            .iter()
            .map(|&p| sweep.major_m(case, s, p))
            .fold(0.0, f64::max)
    };
    let inside: Vec<usize> = (0..sweep.speeds_rad_s.len())
        .filter(|&s| sweep.speeds_rad_s[s] >= lo && sweep.speeds_rad_s[s] <= hi)
        .collect();
    let Some(&best) = inside
        .iter()
        .max_by(|&&a, &&b| amp(a).total_cmp(&amp(b)).then(b.cmp(&a)))
    else {
        return Ok(Peak {
            amplitude_m: 0.0,
            speed_rad_s: lo,
        });
    };
    let grid = Peak {
        amplitude_m: amp(best),
        speed_rad_s: sweep.speeds_rad_s[best],
    };
    let a = if best > 0 {
        sweep.speeds_rad_s[best - 1].max(lo)
    } else {
        sweep.speeds_rad_s[best]
    };
    let b = if best + 1 < sweep.speeds_rad_s.len() {
        sweep.speeds_rad_s[best + 1].min(hi)
    } else {
        sweep.speeds_rad_s[best]
    };
    if b - a <= 0.0 {
        return Ok(grid);
    }
    let problem = NegAmplitude {
        sys,
        case: &cases[case],
        points: point_idx.iter().map(|&p| sweep.points[p].point).collect(),
    };
    let tol = 1e-7;
    let res = Executor::new(
        problem,
        BrentOpt::new(a, b).set_tolerance(tol, 1e-9 * (b - a).max(1e-9)),
    )
    .configure(|s| s.max_iters(60))
    .run()
    .map_err(|e| AnalysisError::NonFinite {
        context: format!("refining a response peak: {e}"),
        hint: "check the model".into(),
    })?;
    let w = *res.state().get_best_param().unwrap_or(&grid.speed_rad_s);
    let v = -res.state().get_best_cost();
    if v.is_finite() && v >= grid.amplitude_m {
        Ok(Peak {
            amplitude_m: v,
            speed_rad_s: w,
        })
    } else {
        Ok(grid)
    }
}
