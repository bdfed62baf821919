//! The damper design problem: variables `ln [R, N, V, G, k_m]` per damper,
//! objective the largest disk orbit over the band and the unbalance cases,
//! constraints the pole/zero rules, the power budget, stability and the
//! physical limits (MODEL.md section 7).

use super::evaluator::{Evaluator, PointKind, SpeedData};
use super::lp::{self, Row};
use super::slp::{self, Linearised, Minimax, SlpResult, SlpSettings, Termination};
use crate::analysis::harmonic::HarmonicWorkspace;
use crate::analysis::rad_s_to_rpm;
use crate::checkpoint::Checkpoints;
use crate::damper::{DamperDesign, MU0_H_PER_M};
use crate::error::AnalysisError;
use crate::input::{DamperLimits, DamperSpec};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentOpt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// Variables per damper.
pub const NVAR: usize = 5;

/// One damper's part of a spec: limits, bounds of `[R, N, V, G, k_m]` (SI),
/// and the band of the pole/zero rules (rad/s).
pub type DamperSpecPart = (DamperLimits, [(f64, f64); 5], (f64, f64));

/// The optimiser's constraints for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpec {
    /// Per damper: limits, bounds (SI), rule band (rad/s).
    pub dampers: Vec<DamperSpecPart>,
    /// Total power budget, all dampers, both axes (W).
    pub power_budget_w: f64,
    /// Per-support budget (W).
    pub support_power_budget_w: Option<f64>,
    /// Pole/zero rules on.
    pub pole_zero_rules: bool,
}

impl DesignSpec {
    /// From the problem's damper specs; `None` if a damper lacks limits or bounds.
    pub fn from_specs(
        specs: &[DamperSpec],
        power_budget_w: f64,
        support_power_budget_w: Option<f64>,
        rules: bool,
    ) -> Option<DesignSpec> {
        let dampers = specs
            .iter()
            .map(|d| Some((d.limits?, d.bounds?, d.rule_band_rad_s)))
            .collect::<Option<Vec<_>>>()?;
        Some(DesignSpec {
            dampers,
            power_budget_w,
            support_power_budget_w,
            pole_zero_rules: rules,
        })
    }
}

/// `exp(c + e . x_d) - 1`: most constraints are monomials in the variables.
#[derive(Debug, Clone, Copy)]
struct Monomial {
    name: &'static str,
    c: f64,
    e: [f64; 5],
}

fn designs_of(x: &[f64]) -> Vec<DamperDesign> {
    x.chunks(NVAR)
        .map(|v| DamperDesign {
            r_ohm: v[0].exp(),
            n_turns: v[1].exp(),
            v_volt: v[2].exp(),
            gap_m: v[3].exp(),
            k_m_n_per_m: v[4].exp(),
        })
        .collect()
}

/// Variables of a set of designs.
pub fn variables_of(designs: &[DamperDesign]) -> Vec<f64> {
    designs
        .iter()
        .flat_map(|d| {
            [
                d.r_ohm.ln(),
                d.n_turns.ln(),
                d.v_volt.ln(),
                d.gap_m.ln(),
                d.k_m_n_per_m.ln(),
            ]
        })
        .collect()
}

/// The problem handed to the SLP.
pub struct DesignProblem<'a> {
    /// The precomputed rotor.
    pub ev: &'a Evaluator,
    /// The constraints.
    pub spec: &'a DesignSpec,
}

/// A local maximum of one amplitude curve, refined off the grid.
#[derive(Debug, Clone, Copy)]
struct PeakSample {
    point: usize,
    case: usize,
    omega: f64,
}

struct Curve<'a> {
    ev: &'a Evaluator,
    designs: &'a [DamperDesign],
    impedances: Vec<(crate::damper::Impedance, crate::damper::Impedance)>,
    point: usize,
    case: usize,
    ws: &'a RefCell<HarmonicWorkspace>,
    /// The rotor at every speed tried: the search ends on one of them.
    tried: &'a RefCell<Vec<SpeedData>>,
    /// The search's first speed, the same at every search of the interval,
    /// and the rotor there once solved.
    start: (f64, &'a std::sync::OnceLock<SpeedData>),
}

impl CostFunction for Curve<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, w: &f64) -> Result<f64, argmin::core::Error> {
        let s = match self.start.1.get() {
            Some(s) if *w == self.start.0 => s.clone(),
            _ => {
                let s = self.ev.speed_data_with(*w, &mut self.ws.borrow_mut())?;
                if *w == self.start.0 {
                    let _ = self.start.1.set(s.clone());
                }
                s
            }
        };
        let nc = self.ev.cases.len();
        let mut buf = vec![0.0; self.ev.points.len() * nc];
        self.ev
            .amplitudes_into(&s, self.designs, &self.impedances, &mut buf);
        self.tried.borrow_mut().push(s);
        Ok(-buf[self.point * nc + self.case])
    }
}

impl DesignProblem<'_> {
    fn monomials(&self, d: usize) -> Vec<Monomial> {
        let (lim, _, band) = &self.spec.dampers[d];
        let g = &self.ev.sites[d].geometry;
        let aw = g.wire_area_m2();
        let mut v = vec![
            Monomial {
                name: "stability",
                c: (1.0 + lim.stability_margin).ln() + (MU0_H_PER_M * g.pole_area_m2).ln(),
                e: [-2.0, 2.0, 2.0, -3.0, -1.0],
            },
            Monomial {
                name: "coil_resistance",
                c: (g.resistivity_ohm_m * g.turn_length_m / aw).ln(),
                e: [-1.0, 1.0, 0.0, 0.0, 0.0],
            },
            Monomial {
                name: "current_density",
                c: -(aw * lim.current_density_max_a_per_m2).ln(),
                e: [-1.0, 0.0, 1.0, 0.0, 0.0],
            },
            Monomial {
                name: "flux_density",
                c: (MU0_H_PER_M / (2.0 * lim.flux_density_max_t)).ln(),
                e: [-1.0, 1.0, 1.0, -1.0, 0.0],
            },
            Monomial {
                name: "voltage",
                c: -lim.v_max_volt.ln(),
                e: [0.0, 0.0, 1.0, 0.0, 0.0],
            },
            Monomial {
                name: "gap_min",
                c: lim.gap_min_m.ln(),
                e: [0.0, 0.0, 0.0, -1.0, 0.0],
            },
        ];
        if self.spec.pole_zero_rules {
            v.push(Monomial {
                name: "pole_above_band",
                c: band.1.ln() - (2.0 / (MU0_H_PER_M * g.pole_area_m2)).ln(),
                e: [-1.0, 2.0, 0.0, -1.0, 0.0],
            });
        }
        if let Some(p) = self.spec.support_power_budget_w {
            v.push(Monomial {
                name: "support_power",
                c: (2.0 / p).ln(),
                e: [-1.0, 0.0, 2.0, 0.0, 0.0],
            });
        }
        v
    }

    /// Local maxima of the amplitude curves of the points `kind` selects,
    /// at least `keep` times the largest of their kind, from grid amplitudes `amps`.
    fn grid_peaks(
        &self,
        amps: &[f64],
        kind: impl Fn(PointKind) -> bool,
        keep: f64,
    ) -> Vec<(PeakSample, f64, usize)> {
        let ev = self.ev;
        let nc = ev.cases.len();
        let stride = ev.points.len() * nc;
        let mut peaks = Vec::new();
        for (p, (_, k)) in ev.points.iter().enumerate() {
            if !kind(*k) {
                continue;
            }
            for c in 0..ev.cases.len() {
                let a = |i: usize| amps[i * stride + p * nc + c];
                let n = ev.grid.len();
                let max = (0..n).map(a).fold(0.0, f64::max);
                for i in 0..n {
                    let left = i == 0 || a(i) >= a(i - 1);
                    let right = i + 1 == n || a(i) >= a(i + 1);
                    if left && right && a(i) >= keep * max {
                        peaks.push((
                            PeakSample {
                                point: p,
                                case: c,
                                omega: ev.grid[i].omega,
                            },
                            a(i),
                            i,
                        ));
                    }
                }
            }
        }
        peaks
    }

    fn refine(
        &self,
        designs: &[DamperDesign],
        s: PeakSample,
        i: usize,
        ws: &RefCell<HarmonicWorkspace>,
    ) -> Result<SpeedData, AnalysisError> {
        let ev = self.ev;
        let n = ev.grid.len();
        let (lo, hi) = (
            ev.grid[i.saturating_sub(1)].omega,
            ev.grid[(i + 1).min(n - 1)].omega,
        );
        if hi - lo <= 0.0 {
            return Ok(ev.grid[i].clone());
        }
        let tried = RefCell::new(Vec::new());
        let curve = Curve {
            ev,
            designs,
            impedances: super::evaluator::impedances(&ev.sites, designs),
            point: s.point,
            case: s.case,
            ws,
            tried: &tried,
            // where Brent's method starts: lo + (3 - sqrt 5) / 2 (hi - lo)
            start: (
                lo + (3f64 - 5f64.sqrt()) / 2f64 * (hi - lo),
                &ev.search_starts[i],
            ),
        };
        let res = Executor::new(
            curve,
            BrentOpt::new(lo, hi).set_tolerance(1e-8, 1e-10 * (hi - lo)),
        )
        .configure(|st| st.max_iters(40))
        .run()
        .map_err(|e| AnalysisError::NonFinite {
            context: format!("refining a peak for the optimiser: {e}"),
            hint: "check the model".into(),
        })?;
        let w = *res.state().get_best_param().unwrap_or(&s.omega);
        let found = tried.take().into_iter().find(|t| t.omega == w);
        let data = match found {
            Some(t) => t,
            None => ev.speed_data_with(w, &mut ws.borrow_mut())?,
        };
        let grid_amp = ev.response(&ev.grid[i], designs, false).amp[s.point][s.case];
        if ev.response(&data, designs, false).amp[s.point][s.case] >= grid_amp {
            Ok(data)
        } else {
            Ok(ev.grid[i].clone())
        }
    }

    /// Objective samples (um) and constraints at `x`, with gradients in `x`.
    pub fn linearise(
        &self,
        x: &[f64],
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        let ev = self.ev;
        let designs = designs_of(x);
        let nd = designs.len();
        let nv = NVAR * nd;
        let scale_grad = |g: &[f64], factor: f64| -> Vec<f64> {
            (0..nv).map(|k| g[k] * x[k].exp() * factor).collect()
        };
        let stride = ev.points.len() * ev.cases.len();
        let mut amps = vec![0.0; ev.grid.len() * stride];
        let imp = super::evaluator::impedances(&ev.sites, &designs);
        for (k, s) in ev.grid.iter().enumerate() {
            ev.amplitudes_into(s, &designs, &imp, &mut amps[k * stride..(k + 1) * stride]);
        }
        let mut samples = Vec::new();
        let ws = RefCell::new(HarmonicWorkspace::default());
        // every peak in the LP is refined: a sample switching between grid and
        // refined values would make the merit jump and stall the trust region
        for (s, amp, i) in self.grid_peaks(&amps, |k| k == PointKind::Response, 0.5) {
            let data = if amp > 0.0 {
                self.refine(&designs, s, i, &ws)?
            } else {
                ev.grid[i].clone()
            };
            let r = ev.response(&data, &designs, true);
            samples.push(Linearised {
                name: format!(
                    "{}:{}@{:.1}rpm",
                    ev.cases[s.case].name,
                    s.point,
                    rad_s_to_rpm(data.omega)
                ),
                value: r.amp[s.point][s.case] * 1e6,
                grad: scale_grad(&r.grad[s.point][s.case], 1e6),
            });
        }
        let mut cons = Vec::new();
        for d in 0..nd {
            let xd = &x[NVAR * d..NVAR * (d + 1)];
            let name = &ev.sites[d].name;
            for m in self.monomials(d) {
                let v = (m.c + (0..NVAR).map(|i| m.e[i] * xd[i]).sum::<f64>()).exp();
                let mut grad = vec![0.0; nv];
                for i in 0..NVAR {
                    grad[NVAR * d + i] = v * m.e[i];
                }
                cons.push(Linearised {
                    name: format!("{name}.{}", m.name),
                    value: v - 1.0,
                    grad,
                });
            }
            if self.spec.pole_zero_rules {
                // w_z / w_lo - 1 = (w_RL - w_RL rho) / w_lo - 1, rho = -k_EM / k_m
                let g = &ev.sites[d].geometry;
                let band = self.spec.dampers[d].2;
                let ew = [1.0, -2.0, 0.0, 1.0, 0.0];
                let er = [-2.0, 2.0, 2.0, -3.0, -1.0];
                let wrl = ((2.0 / (MU0_H_PER_M * g.pole_area_m2)).ln()
                    + (0..NVAR).map(|i| ew[i] * xd[i]).sum::<f64>())
                .exp();
                let rho = ((MU0_H_PER_M * g.pole_area_m2).ln()
                    + (0..NVAR).map(|i| er[i] * xd[i]).sum::<f64>())
                .exp();
                let mut grad = vec![0.0; nv];
                for i in 0..NVAR {
                    grad[NVAR * d + i] = (wrl * ew[i] - wrl * rho * (ew[i] + er[i])) / band.0;
                }
                cons.push(Linearised {
                    name: format!("{name}.zero_below_band"),
                    value: wrl * (1.0 - rho) / band.0 - 1.0,
                    grad,
                });
            }
        }
        // total power: sum 2 V^2 / R over dampers
        let mut grad = vec![0.0; nv];
        let mut total = 0.0;
        for (d, x_d) in x.chunks(NVAR).enumerate() {
            let p = 2.0 * (2.0 * x_d[2] - x_d[0]).exp();
            total += p;
            grad[NVAR * d] = -p / self.spec.power_budget_w;
            grad[NVAR * d + 2] = 2.0 * p / self.spec.power_budget_w;
        }
        cons.push(Linearised {
            name: "total_power".into(),
            value: total / self.spec.power_budget_w - 1.0,
            grad,
        });
        // support orbit within eta G
        for (s, amp, i) in self.grid_peaks(&amps, |k| matches!(k, PointKind::Support(_)), 0.5) {
            let PointKind::Support(d) = ev.points[s.point].1 else {
                continue;
            };
            let data = if amp > 0.0 {
                self.refine(&designs, s, i, &ws)?
            } else {
                ev.grid[i].clone()
            };
            let r = ev.response(&data, &designs, true);
            let allow = self.spec.dampers[d].0.gap_ratio * designs[d].gap_m;
            let v = r.amp[s.point][s.case] / allow;
            let mut grad = scale_grad(&r.grad[s.point][s.case], 1.0 / allow);
            grad[NVAR * d + 3] -= v;
            cons.push(Linearised {
                name: format!("{}.support_orbit", ev.sites[d].name),
                value: v - 1.0,
                grad,
            });
        }
        Ok((samples, cons))
    }

    /// The largest support orbit of damper `d` over the band, peaks refined (m).
    pub fn support_orbit_m(&self, x: &[f64], d: usize) -> Result<f64, AnalysisError> {
        let (_, cons) = self.linearise(x)?;
        let name = format!("{}.support_orbit", self.ev.sites[d].name);
        let allow = self.spec.dampers[d].0.gap_ratio * x[NVAR * d + 3].exp();
        Ok(cons
            .iter()
            .filter(|c| c.name == name)
            .map(|c| (c.value + 1.0) * allow)
            .fold(0.0, f64::max))
    }
}

impl Minimax for DesignProblem<'_> {
    type Error = AnalysisError;
    fn dim(&self) -> usize {
        NVAR * self.spec.dampers.len()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = self
            .spec
            .dampers
            .iter()
            .flat_map(|d| d.1.map(|b| b.0.ln()))
            .collect();
        let hi = self
            .spec
            .dampers
            .iter()
            .flat_map(|d| d.1.map(|b| b.1.ln()))
            .collect();
        (lo, hi)
    }
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        self.linearise(x)
    }
}

/// The outcome of an optimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    /// The chosen designs, after the tie-break.
    pub designs: Vec<DamperDesign>,
    /// Objective (m).
    pub objective_m: f64,
    /// Total power, all dampers, both axes (W).
    pub power_w: f64,
    /// Why the best start stopped.
    pub termination: Termination,
    /// SLP iterations of the best start.
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// Starts that reached the best objective (within 0.1 %).
    pub starts_at_best: usize,
    /// Problem evaluations over all starts.
    pub evaluations: usize,
    /// Constraints active at the optimum.
    pub active_constraints: Vec<String>,
    /// Whether every constraint holds.
    pub feasible: bool,
}

/// Deterministic, well-spread start points: the Halton sequence in the bounds.
fn halton(index: usize, dims: usize) -> Vec<f64> {
    const PRIMES: [usize; 20] = [
        2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71,
    ];
    (0..dims)
        .map(|d| {
            let b = PRIMES[d % PRIMES.len()];
            let (mut f, mut r, mut i) = (1.0, 0.0, index + 1);
            while i > 0 {
                f /= b as f64;
                r += f * (i % b) as f64;
                i /= b;
            }
            r
        })
        .collect()
}

/// Least power, then least current, for the same dynamics: each damper's
/// k_m, k_EM and w_RL held, an LP in the logarithms.
fn tie_break(problem: &DesignProblem, x: &[f64]) -> Vec<f64> {
    let mut out = x.to_vec();
    let (lo, hi) = problem.bounds();
    for d in 0..problem.spec.dampers.len() {
        let r = NVAR * d..NVAR * (d + 1);
        let xd = &x[r.clone()];
        let ew = [1.0, -2.0, 0.0, 1.0, 0.0];
        let ek = [-2.0, 2.0, 2.0, -3.0, 0.0];
        let dot = |e: &[f64; 5]| (0..NVAR).map(|i| e[i] * xd[i]).sum::<f64>();
        let row = |e: &[f64; 5]| -> Vec<(usize, f64)> {
            (0..NVAR)
                .filter(|&i| e[i] != 0.0)
                .map(|i| (i, e[i]))
                .collect()
        };
        let eq: Vec<Row> = vec![
            (row(&ew), dot(&ew)),
            (row(&ek), dot(&ek)),
            (vec![(4, 1.0)], xd[4]),
        ];
        let mut le: Vec<Row> = problem
            .monomials(d)
            .iter()
            .map(|m| (row(&m.e), -m.c))
            .collect();
        let lim = problem.spec.dampers[d].0;
        let Ok(orbit) = problem.support_orbit_m(x, d) else {
            continue;
        };
        le.push((vec![(3, -1.0)], -(orbit / lim.gap_ratio).ln()));
        for i in 0..NVAR {
            le.push((vec![(i, 1.0)], hi[NVAR * d + i]));
            le.push((vec![(i, -1.0)], -lo[NVAR * d + i]));
        }
        let power = [-1.0, 0.0, 2.0, 0.0, 0.0];
        let current = [-1.0, 0.0, 1.0, 0.0, 0.0];
        let Ok(step1) = lp::solve(NVAR, &[0.0; NVAR], &power, &eq, &le) else {
            continue;
        };
        let p_min = (0..NVAR).map(|i| power[i] * step1[i]).sum::<f64>();
        le.push((row(&power), p_min + 1e-9));
        let chosen = lp::solve(NVAR, &[0.0; NVAR], &current, &eq, &le).unwrap_or(step1.clone());
        // keep the tie-break only if it does not raise the power
        if (0..NVAR).map(|i| power[i] * chosen[i]).sum::<f64>() <= dot(&power) + 1e-9 {
            out[r].copy_from_slice(&chosen);
        }
    }
    out
}

/// Optimise from the given starts (in parallel, deterministic). Each
/// finished start is kept in `keep` under `key`, so an interrupted
/// optimisation resumes with the starts it had finished.
pub fn optimise(
    ev: &Evaluator,
    spec: &DesignSpec,
    extra_starts: &[Vec<DamperDesign>],
    halton_starts: usize,
    max_iterations: usize,
    keep: &Checkpoints,
    key: &str,
) -> Result<Optimum, AnalysisError> {
    let problem = DesignProblem { ev, spec };
    let (lo, hi) = problem.bounds();
    let mut starts: Vec<Vec<f64>> = extra_starts.iter().map(|d| variables_of(d)).collect();
    for k in 0..halton_starts {
        let u = halton(k, lo.len());
        starts.push(
            (0..lo.len())
                .map(|i| lo[i] + u[i] * (hi[i] - lo[i]))
                .collect(),
        );
    }
    let settings = SlpSettings {
        max_iterations,
        ..Default::default()
    };
    let runs: Vec<SlpResult> = starts
        .par_iter()
        .enumerate()
        .map(|(i, x0)| {
            keep.cached(&format!("{key}-start{i}"), || {
                slp::solve(&problem, x0, &settings)
            })
        })
        .collect::<Result<_, _>>()?;
    let feasible =
        |r: &SlpResult| r.termination != Termination::Infeasible && r.objective.is_finite();
    let best = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| feasible(r))
        .min_by(|a, b| a.1.objective.total_cmp(&b.1.objective).then(a.0.cmp(&b.0)))
        .or_else(|| {
            runs.iter()
                .enumerate()
                .min_by(|a, b| a.1.violation.total_cmp(&b.1.violation).then(a.0.cmp(&b.0)))
        })
        .map(|(i, _)| i)
        .expect("at least one start");
    let r = &runs[best];
    let at_best = runs
        .iter()
        .filter(|o| feasible(o) && (o.objective - r.objective).abs() <= 1e-3 * r.objective.abs())
        .count();
    let x = if feasible(r) {
        tie_break(&problem, &r.x)
    } else {
        r.x.clone()
    };
    let (samples, cons) = problem.linearise(&x)?;
    let objective_um = samples.iter().map(|s| s.value).fold(0.0, f64::max);
    let violation: f64 = cons.iter().map(|c| c.value.max(0.0)).sum();
    let designs = designs_of(&x);
    Ok(Optimum {
        power_w: designs
            .iter()
            .map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm)
            .sum(),
        designs,
        objective_m: objective_um * 1e-6,
        termination: r.termination,
        iterations: r.iterations,
        starts: runs.len(),
        starts_at_best: at_best,
        evaluations: runs.iter().map(|o| o.evaluations).sum(),
        active_constraints: cons
            .iter()
            .filter(|c| c.value > -1e-4)
            .map(|c| c.name.clone())
            .collect(),
        feasible: violation <= 1e-5 && r.termination != Termination::Infeasible,
    })
}

/// One point of the Pareto front.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoPoint {
    /// Budget (W).
    pub power_budget_w: f64,
    /// The optimum there.
    pub optimum: Optimum,
}

/// Log-spaced budgets between `lo` and `hi` (W).
pub fn budgets(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| (lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1).max(1) as f64).exp())
        .collect()
}

/// The front of objective against power budget (epsilon-constraint).
/// Budgets are taken in ascending order and each is started from the
/// previous budget's optimum (feasible there, so the front cannot rise),
/// from `seeds[k]` (designs known at budget k, e.g. another front's), from
/// `warm` scaled into the budget, and from `halton_starts` spread points;
/// the starts of one budget run in parallel.
#[allow(clippy::too_many_arguments)] // the front's inputs, none derivable from another
pub fn pareto(
    ev: &Evaluator,
    spec: &DesignSpec,
    budgets: &[f64],
    warm: &[Vec<DamperDesign>],
    seeds: &[Option<Vec<DamperDesign>>],
    halton_starts: usize,
    max_iterations: usize,
    done: &(dyn Fn(usize) + Sync),
    keep: &Checkpoints,
    key: &str,
) -> Result<Vec<ParetoPoint>, AnalysisError> {
    let mut out: Vec<ParetoPoint> = Vec::new();
    for (k, &b) in budgets.iter().enumerate() {
        done(k);
        let s = DesignSpec {
            power_budget_w: b,
            ..spec.clone()
        };
        let mut starts: Vec<Vec<DamperDesign>> = Vec::new();
        if let Some(prev) = out.last().filter(|p| p.optimum.feasible) {
            starts.push(prev.optimum.designs.clone());
        }
        if let Some(Some(seed)) = seeds.get(k) {
            starts.push(seed.clone());
        }
        for w in warm {
            // scale the voltage into the budget: P ~ V^2
            let p: f64 = w.iter().map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm).sum();
            let f = if p > b { (b / p).sqrt() * 0.999 } else { 1.0 };
            starts.push(
                w.iter()
                    .map(|d| DamperDesign {
                        v_volt: d.v_volt * f,
                        ..*d
                    })
                    .collect(),
            );
        }
        let key = format!("{key}-budget{k}");
        out.push(keep.cached(&key, || {
            Ok(ParetoPoint {
                power_budget_w: b,
                optimum: optimise(ev, &s, &starts, halton_starts, max_iterations, keep, &key)?,
            })
        })?);
    }
    Ok(out)
}
