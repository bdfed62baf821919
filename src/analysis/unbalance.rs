//! Synchronous unbalance response:
//! `(K - Omega^2 M + i Omega (C + Omega G) + Z_dampers(i Omega)) X = F`.

use super::harmonic::{self, HarmonicWorkspace};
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
            let Some(phase) = case.disk_phase_rad(d) else {
                continue;
            };
            let amp = disk.mass_kg * disk.eccentricity_m * omega * omega;
            let ph = c64::from_polar(amp, phase);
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
/// `t_b` its factor. Anything else is solved in full, in band storage
/// (module [`super::harmonic`]).
#[derive(Debug, Clone, PartialEq)]
pub enum HarmonicSolver {
    /// The full complex system, dense LU: the reference the band solves are
    /// tested and benchmarked against.
    General,
    /// The full complex system (both axes), banded: anisotropic,
    /// cross-coupled and speed-dependent rotors.
    Banded(Box<super::harmonic::BandedSystem>),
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
    /// The coefficient matrices in band storage: row `a`, column `b` at
    /// `a (kl + ku + 1) + b + kl - a`.
    pub p: [Vec<c64>; 3],
    /// Lower and upper bandwidth.
    pub bands: (usize, usize),
    /// The unknown of each DOF: its own (x-z plane) or its partner's.
    pub pos: Vec<usize>,
    /// First column of each row's nonzeros.
    pub starts: Vec<usize>,
    /// Last column of each row's nonzeros (its profile).
    pub ends: Vec<usize>,
}

impl HarmonicSolver {
    /// Choose the solver for `sys`, checking isotropy numerically.
    pub fn for_system(model: &crate::model::Model, m: &crate::model::SystemMatrices) -> Self {
        // isotropy at one speed says nothing about the others
        let half = (!model.speed_dependent())
            .then(|| HalfSystem::new(model, m))
            .flatten();
        match half {
            Some(h) => HarmonicSolver::Isotropic(Box::new(h)),
            None => HarmonicSolver::Banded(Box::new(super::harmonic::BandedSystem::new(model, m))),
        }
    }
}

/// Complex amplitudes of every DOF (m, rad), one column per case (concrete
/// cases: a worst-phase case has no one solution; expand it with
/// [`UnbalanceCase::columns`]).
pub fn response_at(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    omega: f64,
) -> Result<Mat<c64>, AnalysisError> {
    if matches!(sys.harmonic, HarmonicSolver::General) {
        return solve_checked(
            &dynamic_stiffness(sys, omega),
            &unbalance_forces(sys, cases, omega),
            "solving the unbalance response",
            omega,
        );
    }
    let mut ws = HarmonicWorkspace::default();
    harmonic::solve(
        sys,
        cases,
        &[],
        omega,
        &mut ws,
        "solving the unbalance response",
    )?;
    Ok(Mat::<c64>::from_fn(sys.dofs(), cases.len(), |i, c| {
        ws.value(&sys.harmonic, i, c)
    }))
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

/// The orbit `(X, Y)` of `case` at a point, from the amplitudes there of
/// its columns ([`UnbalanceCase::columns`]): the column itself for a
/// concrete case, the worst phases' orbit for a worst-phase one.
pub fn case_orbit(case: &UnbalanceCase, cols: &[(c64, c64)]) -> (c64, c64) {
    if case.is_concrete() {
        cols[0]
    } else {
        super::worst_phase::worst_phase(cols).orbit(cols)
    }
}

/// Orbit semi-axes `[case][speed][point]`.
type CaseOrbits = Vec<Vec<Vec<(c64, c64)>>>;

/// Sweep the response over `speeds_rad_s` in parallel (order kept; each
/// speed solved alone, so the same bits with any number of threads), in
/// the contiguous pieces of [`harmonic::piece_len`], each in one workspace
/// and each a task of its own.
/// A failed solve reports the first failing speed in order, whatever the
/// threads.
pub fn sweep(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    points: &[ResponsePoint],
    speeds_rad_s: &[f64],
) -> Result<Sweep, AnalysisError> {
    let (cols, ranges) = UnbalanceCase::columns(cases, sys.model.disks.len());
    let dofs: Vec<usize> = points.iter().map(|p| sys.model.x_dof(p.point)).collect();
    // `[case][speed of the piece][point]`
    let piece = |speeds: &[f64]| -> Result<CaseOrbits, AnalysisError> {
        let mut ws = HarmonicWorkspace::default();
        let mut xy = Vec::new();
        let mut out: Vec<Vec<_>> = (0..cases.len())
            .map(|_| Vec::with_capacity(speeds.len()))
            .collect();
        for &w in speeds {
            harmonic::solve(
                sys,
                &cols,
                &[],
                w,
                &mut ws,
                "solving the unbalance response",
            )?;
            for ((case, r), o) in cases.iter().zip(&ranges).zip(&mut out) {
                o.push(
                    dofs.iter()
                        .map(|&i| {
                            xy.clear();
                            xy.extend(r.clone().map(|c| {
                                (
                                    ws.value(&sys.harmonic, i, c),
                                    ws.value(&sys.harmonic, i + 1, c),
                                )
                            }));
                            case_orbit(case, &xy)
                        })
                        .collect(),
                );
            }
        }
        Ok(out)
    };
    let pieces: Vec<_> = speeds_rad_s
        .par_chunks(harmonic::piece_len(speeds_rad_s.len()))
        // each piece a task of its own: rayon's adaptive splits would run
        // a quarter of the pieces as one sequence no idle thread can take
        // a piece from (with two threads), the tail of the loop
        .with_max_len(1)
        .map(piece)
        .collect();
    let mut amplitudes: Vec<Vec<Vec<(c64, c64)>>> = (0..cases.len())
        .map(|_| Vec::with_capacity(speeds_rad_s.len()))
        .collect();
    for p in pieces {
        for (a, part) in amplitudes.iter_mut().zip(p?) {
            a.extend(part);
        }
    }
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
    ws: std::cell::RefCell<HarmonicWorkspace>,
}

impl NegAmplitude<'_> {
    fn amplitude(&self, w: f64) -> Result<f64, AnalysisError> {
        let ws = &mut *self.ws.borrow_mut();
        let case = std::slice::from_ref(self.case);
        let (cols, _) = UnbalanceCase::columns(case, self.sys.model.disks.len());
        harmonic::solve(
            self.sys,
            &cols,
            &[],
            w,
            ws,
            "solving the unbalance response",
        )?;
        Ok(self
            .points
            .iter()
            .map(|&p| {
                let i = self.sys.model.x_dof(p);
                let xy: Vec<(c64, c64)> = (0..cols.len())
                    .map(|c| {
                        (
                            ws.value(&self.sys.harmonic, i, c),
                            ws.value(&self.sys.harmonic, i + 1, c),
                        )
                    })
                    .collect();
                let (x, y) = case_orbit(self.case, &xy);
                orbit_major(x, y)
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
        ws: Default::default(),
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
