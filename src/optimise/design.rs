//! The damper design problem: variables `ln [R, N, V, G, k_m]` per damper,
//! objective the largest disk orbit over the band and the unbalance cases,
//! constraints the pole/zero rules, the power budget, stability and the
//! physical limits (MODEL.md section 7).

use super::evaluator::{Evaluator, PointKind, SearchScratch, SpeedData};
use super::front::{self, AtBudget, Budgeted, Solve};
use super::lp::{self, Row};
use super::name::{Bound, Label, Name, What};
use super::slp::{Linearised, Minimax, SlpSettings, Termination};
use super::spec::DesignSpec;
use crate::damper::{DamperDesign, Monomial, PerVar, Var};
use crate::error::AnalysisError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Variables per damper.
pub const NVAR: usize = Var::COUNT;

/// The optimiser's point: the logarithms of every damper's variables,
/// damper after damper.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignVector(pub Vec<f64>);

impl DesignVector {
    /// The point of a set of designs.
    pub fn of(designs: &[DamperDesign]) -> Self {
        DesignVector(designs.iter().flat_map(|d| d.to_log().0).collect())
    }

    /// Position of damper `d`'s variable `v` in the vector.
    pub fn slot(d: usize, v: Var) -> usize {
        NVAR * d + v.index()
    }

    /// The logarithm of damper `d`'s variable `v`.
    pub fn at(&self, d: usize, v: Var) -> f64 {
        self.0[Self::slot(d, v)]
    }

    /// Damper `d`'s logarithms.
    pub fn damper(&self, d: usize) -> PerVar<f64> {
        damper_log(&self.0, d)
    }

    /// The designs.
    pub fn designs(&self) -> Vec<DamperDesign> {
        designs_of(&self.0)
    }
}

fn damper_log(x: &[f64], d: usize) -> PerVar<f64> {
    PerVar::from_fn(|v| x[DesignVector::slot(d, v)])
}

fn designs_of(x: &[f64]) -> Vec<DamperDesign> {
    (0..x.len() / NVAR)
        .map(|d| DamperDesign::from_log(&damper_log(x, d)))
        .collect()
}

/// Variables of a set of designs.
pub fn variables_of(designs: &[DamperDesign]) -> Vec<f64> {
    DesignVector::of(designs).0
}

/// A named constraint `m <= 1` of one damper.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limit {
    pub(crate) bound: Bound,
    pub(crate) m: Monomial,
}

/// A damper's physical limits as monomials `<= 1`: stability with its
/// margin, coil resistance, current density, flux density, voltage and
/// smallest gap; then the pole rule if given (`pole <= 1`) and the
/// per-support power budget if there is one.
pub(crate) fn limits(
    spec: &super::spec::DamperBounds,
    g: &crate::damper::DamperGeometry,
    pole: Option<Monomial>,
    support_power_budget_w: Option<f64>,
) -> Vec<Limit> {
    let lim = &spec.limits;
    let aw = g.wire_area_m2();
    let mut v = vec![
        Limit {
            bound: Bound::Stability,
            m: Monomial::neg_k_em(g)
                .per_var(Var::Km)
                .times(1.0 + lim.stability_margin),
        },
        Limit {
            bound: Bound::CoilResistance,
            m: Monomial::coil_resistance(g).per_var(Var::R),
        },
        Limit {
            bound: Bound::CurrentDensity,
            m: Monomial::current().per(aw * lim.current_density_max_a_per_m2),
        },
        Limit {
            bound: Bound::FluxDensity,
            m: Monomial::flux_density_per(lim.flux_density_max_t),
        },
        Limit {
            bound: Bound::Voltage,
            m: Monomial::variable(Var::V).per(lim.v_max_volt),
        },
        Limit {
            bound: Bound::GapMin,
            m: Monomial::variable(Var::G).inverse().times(lim.gap_min_m),
        },
    ];
    if let Some(m) = pole {
        v.push(Limit {
            bound: Bound::PoleAboveBand,
            m,
        });
    }
    if let Some(p) = support_power_budget_w {
        v.push(Limit {
            bound: Bound::SupportPower,
            m: Monomial::power().times(2.0 / p),
        });
    }
    v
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

/// A peak sample's figures: its speed (rad/s), its amplitude (m) and,
/// if asked for, its gradient (`Response::grad[point][case]`), each
/// [`Evaluator::response`]'s at the sample's speed data.
#[derive(Debug)]
struct Refined {
    omega: f64,
    amp: f64,
    grad: Vec<f64>,
}

impl Refined {
    /// The sample's figures at data `d`: a values-only one by
    /// [`Evaluator::amplitude_at`] (the response's amplitude to the bit).
    fn of(
        ev: &Evaluator,
        d: &SpeedData,
        designs: &[DamperDesign],
        s: PeakSample,
        with_grad: bool,
    ) -> Refined {
        if !with_grad {
            return Refined {
                omega: d.omega,
                amp: ev.amplitude_at(d, designs, s.point, s.case),
                grad: Vec::new(),
            };
        }
        let (amp, grad) = ev.amplitude_and_gradient_at(d, designs, s.point, s.case);
        Refined {
            omega: d.omega,
            amp,
            grad,
        }
    }
}

/// The dampers' impedances (switched on, off) of a design.
type Impedances = [(crate::damper::Impedance, crate::damper::Impedance)];

struct Curve<'a> {
    ev: &'a Evaluator,
    designs: &'a [DamperDesign],
    impedances: &'a Impedances,
    point: usize,
    case: usize,
    /// The grid speed the search is around.
    interval: usize,
}

impl Curve<'_> {
    /// The search's cost at `w`: the amplitude's negative; `scratch` keeps
    /// the data of every speed tried, for the best one's sample.
    fn cost(&self, w: f64, scratch: &mut SearchScratch) -> Result<f64, AnalysisError> {
        let amp = self.ev.amplitude_in_search(
            self.interval,
            w,
            self.designs,
            self.impedances,
            self.point,
            self.case,
            scratch,
        )?;
        Ok(-amp)
    }
}

/// A design's refined peaks: the local maxima of the disks' curves over
/// the grid (the objective's samples), then the supports' (their orbits'
/// constraints), each refined off the grid where it is above zero.
#[derive(Debug)]
struct Peaks {
    objective: Vec<(PeakSample, Refined)>,
    supports: Vec<(PeakSample, Refined)>,
}

/// The refined peaks of the designs evaluated on one rotor
/// ([`Evaluator::evaluated`]), by the bits of their variables, and whether
/// with gradients. A design's peaks depend on its point alone (the same
/// bits in any order and with any thread count, as the fronts' kept ends
/// rely on), so kept ones are the searches themselves, and gradients
/// taken leave the values as they are (`Evaluator::amplitude_at`). Both
/// fronts, the scouts of one front and the single-budget optimiser's
/// starts meet at the same points, which the fronts' kept ends do not
/// catch: 259 of `run`'s 5210 evaluations of lp_rotor's nominal rotor,
/// 76 of its tolerance scenarios'.
#[derive(Default)]
pub struct Evaluated(std::sync::Mutex<KeptPeaks>);

/// Peaks by their design's bits, and whether with gradients.
type KeptPeaks = HashMap<Vec<u64>, (bool, Arc<Peaks>)>;

impl Evaluated {
    /// The peaks kept at `key`, if they have the gradients asked for.
    fn get(&self, key: &[u64], with_grad: bool) -> Option<Arc<Peaks>> {
        let kept = self.0.lock().ok()?;
        let (grad, peaks) = kept.get(key)?;
        (*grad || !with_grad).then(|| peaks.clone())
    }

    /// Keep `peaks` at `key`, unless peaks with gradients are kept there.
    fn keep(&self, key: Vec<u64>, with_grad: bool, peaks: Arc<Peaks>) {
        if let Ok(mut kept) = self.0.lock() {
            let entry = kept.entry(key).or_insert((with_grad, peaks.clone()));
            if with_grad && !entry.0 {
                *entry = (true, peaks);
            }
        }
    }
}

/// A copy keeps nothing: its rotor's peaks are found again.
impl Clone for Evaluated {
    fn clone(&self) -> Self {
        Evaluated::default()
    }
}

impl std::fmt::Debug for Evaluated {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |k| k.len());
        write!(f, "Evaluated({n} designs)")
    }
}

/// An evaluation's working memory: the grid's amplitudes and the peak
/// searches'.
#[derive(Default)]
struct Scratch {
    amps: Vec<f64>,
    search: SearchScratch,
}

thread_local! {
    /// The evaluations' working memory on this thread, lent to one at a
    /// time ([`DesignProblem::unbudgeted_with`]): the sweep writes every
    /// amplitude and each search restarts its scratch, so only the memory
    /// is reused, never a value (a fresh one a search and a zeroed grid an
    /// evaluation were 0.9 G of the optimisers' 58 G instructions).
    static SCRATCH: std::cell::Cell<Scratch> = Default::default();
}

/// Brent's minimisation of `cost` on `[a, b]` with tolerances `eps`
/// (relative) and `t` (absolute), at most `max_iters` iterations: the
/// point argmin 0.11's `BrentOpt` under its `Executor` reports as its
/// best (`get_best_param`), to the bit: the same operations in the same
/// order, the best moved only where the cost falls strictly, none if the
/// first cost is not below infinity. Without the executor's state, timer
/// and counters, which cost a peak search more than its arithmetic.
fn brent_minimum<E>(
    (mut a, mut b): (f64, f64),
    (eps, t): (f64, f64),
    max_iters: u64,
    mut cost: impl FnMut(f64) -> Result<f64, E>,
) -> Result<Option<f64>, E> {
    let two = 2.0;
    let c = (3f64 - 5f64.sqrt()) / 2f64;
    let u = a + c * (b - a);
    let (mut v, mut w, mut x) = (u, u, u);
    let f = cost(u)?;
    let (mut fv, mut fw, mut fx) = (f, f, f);
    let (mut e, mut d) = (0.0f64, 0.0f64);
    let mut best: (Option<f64>, f64) = (None, f64::INFINITY);
    // the executor's update: strictly lower, or both infinite alike
    let update = |best: &mut (Option<f64>, f64), x: f64, fx: f64| {
        if fx < best.1
            || (fx.is_infinite()
                && best.1.is_infinite()
                && fx.is_sign_positive() == best.1.is_sign_positive())
        {
            *best = (Some(x), fx);
        }
    };
    update(&mut best, x, fx);
    let mut iter = 0u64;
    while iter < max_iters && best.1 > f64::NEG_INFINITY {
        let tol = eps * x.abs() + t;
        let m = (a + b) / two;
        if (x - m).abs() <= two * tol - (b - a) / two {
            break;
        }
        let p = (x - v) * (x - v) * (fx - fw) - (x - w) * (x - w) * (fx - fv);
        let q = two * ((x - w) * (fx - fv) - (x - v) * (fx - fw));
        let (p, q) = if q >= 0.0 { (p, q) } else { (-p, -q) };
        d = if e.abs() <= tol || p < q * (a - x) || p > q * (b - x) || two * p.abs() >= q * e.abs()
        {
            e = if x < m { b } else { a } - x;
            c * e
        } else {
            e = d;
            let d = p / q;
            if x + d - a < two * tol || b - x - d < two * tol {
                (m - x).signum() * tol
            } else {
                d
            }
        };
        let u = x + if d.abs() >= tol { d } else { d.signum() * tol };
        let fu = cost(u)?;
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, fv) = (w, fw);
            (w, fw) = (x, fx);
            (x, fx) = (u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv) = (w, fw);
                (w, fw) = (u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
        update(&mut best, x, fx);
        iter += 1;
    }
    Ok(best.0)
}

impl DesignProblem<'_> {
    /// Damper `d`'s constraints that are monomials, each `<= 1`.
    fn monomials(&self, d: usize) -> Vec<Limit> {
        let spec = &self.spec.dampers[d];
        let g = &self.ev.sites[d].geometry;
        let pole = self
            .spec
            .pole_zero_rules
            .then(|| Monomial::w_rl(g).inverse().times(spec.rule_band_rad_s.1));
        limits(spec, g, pole, self.spec.support_power_budget_w)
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
        let n = ev.grid.len();
        let mut peaks = Vec::new();
        // one curve at a time, read out of the grid's rows into a slice
        // (the same values, compared as they were, without an index's
        // arithmetic and checks per read)
        let mut a = Vec::with_capacity(n);
        for (p, (_, k)) in ev.points.iter().enumerate() {
            if !kind(*k) {
                continue;
            }
            for c in 0..ev.cases.len() {
                a.clear();
                a.extend(amps.chunks_exact(stride).take(n).map(|row| row[p * nc + c]));
                let max = a.iter().copied().fold(0.0, f64::max);
                // the threshold first: most speeds are below it, and the
                // three tests are the same whatever their order
                let floor = keep * max;
                for i in 0..a.len() {
                    if a[i] >= floor
                        && (i == 0 || a[i] >= a[i - 1])
                        && (i + 1 == n || a[i] >= a[i + 1])
                    {
                        peaks.push((
                            PeakSample {
                                point: p,
                                case: c,
                                omega: ev.grid[i].omega,
                            },
                            a[i],
                            i,
                        ));
                    }
                }
            }
        }
        peaks
    }

    /// A peak sample's value where it is not refined: at grid speed `i`.
    fn at_grid(
        &self,
        designs: &[DamperDesign],
        s: PeakSample,
        i: usize,
        with_grad: bool,
    ) -> Refined {
        let g = &self.ev.grid[i];
        Refined::of(self.ev, g, designs, s, with_grad)
    }

    fn refine(
        &self,
        (designs, impedances): (&[DamperDesign], &Impedances),
        s: PeakSample,
        i: usize,
        with_grad: bool,
        scratch: &mut SearchScratch,
    ) -> Result<Refined, AnalysisError> {
        let ev = self.ev;
        let n = ev.grid.len();
        let (lo, hi) = (
            ev.grid[i.saturating_sub(1)].omega,
            ev.grid[(i + 1).min(n - 1)].omega,
        );
        if hi - lo <= 0.0 {
            return Ok(self.at_grid(designs, s, i, with_grad));
        }
        scratch.restart();
        let curve = Curve {
            ev,
            designs,
            impedances,
            point: s.point,
            case: s.case,
            interval: i,
        };
        // 1e-7 of the speed: the amplitude is flat at its peak, so it is
        // found to about 1e-14 of itself times the peak's Q^2 (1e-11 at a
        // Q of 30), below the evaluation's own error (tests/optimiser.rs)
        let best = brent_minimum((lo, hi), (1e-7, 1e-10 * (hi - lo)), 40, |w| {
            curve.cost(w, scratch)
        })
        .map_err(|e| AnalysisError::NonFinite {
            context: format!("refining a peak for the optimiser: {e}"),
            hint: "check the model".into(),
        })?;
        let w = best.unwrap_or(s.omega);
        // the best speed was tried: its data is the search's own (only
        // this sample's point and case are read from it)
        let near;
        let data = match ev.tried_data(scratch, w) {
            Some(d) => d,
            None => {
                near = ev.speed_data_near(i, w)?;
                &near
            }
        };
        // the amplitudes do not depend on `with_grad` (nor on the other
        // points and cases, `Evaluator::amplitude_at`): the sample's own
        // response, gradients and all, decides
        let grid_amp = ev.amplitude_at(&ev.grid[i], designs, s.point, s.case);
        let refined = Refined::of(ev, data, designs, s, with_grad);
        if refined.amp >= grid_amp {
            Ok(refined)
        } else if with_grad {
            Ok(self.at_grid(designs, s, i, true))
        } else {
            Ok(Refined {
                omega: ev.grid[i].omega,
                amp: grid_amp,
                grad: Vec::new(),
            })
        }
    }

    /// Objective samples (um) and constraints at `x`, with gradients in
    /// `x`: the constraints of [`Budgeted::without_budget`], then the
    /// power budget of the spec.
    pub fn linearise(
        &self,
        x: &[f64],
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        AtBudget {
            problem: self,
            budget_w: self.spec.power_budget_w,
        }
        .evaluate(x)
    }

    /// Samples and every constraint but the power budget.
    fn unbudgeted(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        self.unbudgeted_with(x, true)
    }

    /// The values of [`Budgeted::without_budget`]'s samples and
    /// constraints at `x`, to the bit, their gradients left empty (a
    /// design's measure in a scenario, which reads values only): the
    /// amplitudes do not depend on whether gradients are taken.
    pub fn values_without_budget(
        &self,
        x: &[f64],
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        self.unbudgeted_with(x, false)
    }

    /// [`DesignProblem::unbudgeted`], gradients if `with_grad`.
    fn unbudgeted_with(
        &self,
        x: &[f64],
        with_grad: bool,
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        let designs = designs_of(x);
        let peaks = self.peaks(x, &designs, with_grad)?;
        // the variables' values, for every sample's gradient
        let ex: Vec<f64> = match with_grad {
            true => x.iter().map(|v| v.exp()).collect(),
            false => Vec::new(),
        };
        let samples = self.objective_samples(&ex, &peaks.objective, with_grad);
        // room for every damper's limits and rules, the orbits and the
        // budget the problems on this one add
        let mut cons = Vec::with_capacity(10 * designs.len() + peaks.supports.len() + 1);
        for d in 0..designs.len() {
            self.damper_constraints(x, d, &mut cons);
        }
        self.support_orbits(&ex, &designs, &peaks.supports, with_grad, &mut cons);
        Ok((samples, cons))
    }

    /// The refined peaks of the design at `x` (`designs`), gradients if
    /// `with_grad`: the rotor's evaluation kept ([`Evaluated`]), or made.
    fn peaks(
        &self,
        x: &[f64],
        designs: &[DamperDesign],
        with_grad: bool,
    ) -> Result<Arc<Peaks>, AnalysisError> {
        let ev = self.ev;
        let key: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        if let Some(p) = ev.evaluated.get(&key, with_grad) {
            return Ok(p);
        }
        let stride = ev.points.len() * ev.cases.len();
        // the thread's memory, or a fresh one where an evaluation on this
        // thread holds it already (one waiting on a lazily built model)
        let Scratch {
            mut amps,
            search: mut scratch,
        } = SCRATCH.take();
        amps.resize(ev.grid.len() * stride, 0.0);
        let imp = super::evaluator::impedances(&ev.sites, designs);
        for (k, s) in ev.grid.iter().enumerate() {
            ev.amplitudes_into(s, designs, &imp, &mut amps[k * stride..(k + 1) * stride]);
        }
        // every peak in the LP is refined: a sample switching between grid
        // and refined values would make the merit jump and stall the trust
        // region
        let mut refined = |kind: fn(PointKind) -> bool| -> Result<_, AnalysisError> {
            let mut out = Vec::new();
            for (s, amp, i) in self.grid_peaks(&amps, kind, 0.5) {
                let r = if amp > 0.0 {
                    self.refine((designs, &imp), s, i, with_grad, &mut scratch)?
                } else {
                    self.at_grid(designs, s, i, with_grad)
                };
                out.push((s, r));
            }
            Ok(out)
        };
        let found = refined(|k| k == PointKind::Response).and_then(|objective| {
            let supports = refined(|k| matches!(k, PointKind::Support(_)))?;
            Ok(Peaks {
                objective,
                supports,
            })
        });
        SCRATCH.set(Scratch {
            amps,
            search: scratch,
        });
        let peaks = Arc::new(found?);
        ev.evaluated.keep(key, with_grad, peaks.clone());
        Ok(peaks)
    }

    /// `g * e * factor` per slot, `e` the variables' values (the
    /// exponentials of their logarithms `x`, made once per evaluation): a
    /// gradient in the variables made one in their logarithms.
    fn log_gradient(e: &[f64], g: &[f64], factor: f64) -> Vec<f64> {
        (0..e.len()).map(|k| g[k] * e[k] * factor).collect()
    }

    /// The objective's samples (um): every local maximum of a disk orbit
    /// over the band, refined off the grid (`peaks`); `e` the variables'
    /// values (for the gradients).
    fn objective_samples(
        &self,
        e: &[f64],
        peaks: &[(PeakSample, Refined)],
        with_grad: bool,
    ) -> Vec<Linearised> {
        let ev = self.ev;
        peaks
            .iter()
            .map(|(s, r)| Linearised {
                name: Name::of(What::Peak {
                    label: Label::new(&ev.cases[s.case].name),
                    point: s.point,
                    omega: r.omega,
                }),
                value: r.amp * 1e6,
                grad: match with_grad {
                    true => Self::log_gradient(e, &r.grad, 1e6),
                    false => Vec::new(),
                },
            })
            .collect()
    }

    /// Damper `d`'s monomial constraints and, with the rules, its zero.
    fn damper_constraints(&self, x: &[f64], d: usize, cons: &mut Vec<Linearised>) {
        let nv = x.len();
        let xd = damper_log(x, d);
        let name = &self.ev.sites[d].name;
        for lim in self.monomials(d) {
            let v = lim.m.log_at(&xd).exp();
            let mut grad = vec![0.0; nv];
            for var in Var::ALL {
                grad[DesignVector::slot(d, var)] = v * lim.m.exps[var];
            }
            cons.push(Linearised {
                name: Name::damper(d, name, lim.bound),
                value: v - 1.0,
                grad,
            });
        }
        if self.spec.pole_zero_rules {
            // w_z / w_lo - 1 = (w_RL - w_RL rho) / w_lo - 1, rho = -k_EM / k_m
            let g = &self.ev.sites[d].geometry;
            let band = self.spec.dampers[d].rule_band_rad_s;
            let (pole, ratio) = (Monomial::w_rl(g), Monomial::neg_k_em(g).per_var(Var::Km));
            let wrl = pole.log_at(&xd).exp();
            let rho = ratio.log_at(&xd).exp();
            let mut grad = vec![0.0; nv];
            for var in Var::ALL {
                let (ew, er) = (pole.exps[var], ratio.exps[var]);
                grad[DesignVector::slot(d, var)] = (wrl * ew - wrl * rho * (ew + er)) / band.0;
            }
            cons.push(Linearised {
                name: Name::damper(d, name, Bound::ZeroBelowBand),
                value: wrl * (1.0 - rho) / band.0 - 1.0,
                grad,
            });
        }
    }

    /// The total power, `sum 2 V^2 / R` over dampers (both axes), in W,
    /// with its gradient in the logarithms.
    fn total_power(&self, x: &[f64]) -> Linearised {
        let power = Monomial::power();
        let mut grad = vec![0.0; x.len()];
        let mut total = 0.0;
        for d in 0..x.len() / NVAR {
            let p = 2.0 * power.log_at(&damper_log(x, d)).exp();
            total += p;
            for var in Var::ALL.into_iter().filter(|&v| power.exps[v] != 0.0) {
                grad[DesignVector::slot(d, var)] = power.exps[var] * p;
            }
        }
        Linearised {
            name: Name::text(front::BUDGET),
            value: total,
            grad,
        }
    }

    /// Each damper's support orbit over the band within `gap_ratio * G`,
    /// from its refined peaks `peaks`; `e` the variables' values (for the
    /// gradients).
    fn support_orbits(
        &self,
        e: &[f64],
        designs: &[DamperDesign],
        peaks: &[(PeakSample, Refined)],
        with_grad: bool,
        cons: &mut Vec<Linearised>,
    ) {
        let ev = self.ev;
        for (s, r) in peaks {
            let PointKind::Support(d) = ev.points[s.point].1 else {
                continue;
            };
            let allow = self.spec.dampers[d].limits.gap_ratio * designs[d].gap_m;
            let v = r.amp / allow;
            let mut grad = Vec::new();
            if with_grad {
                grad = Self::log_gradient(e, &r.grad, 1.0 / allow);
                grad[DesignVector::slot(d, Var::G)] -= v;
            }
            cons.push(Linearised {
                name: Name::damper(d, &ev.sites[d].name, Bound::SupportOrbit),
                value: v - 1.0,
                grad,
            });
        }
    }

    /// The largest support orbit of damper `d` over the band, peaks refined (m).
    pub fn support_orbit_m(&self, x: &[f64], d: usize) -> Result<f64, AnalysisError> {
        Ok(self.support_orbits_m(x)?[d])
    }

    /// [`DesignProblem::support_orbit_m`] of every damper, from one
    /// evaluation: its values only, which are the linearisation's to the
    /// bit ([`DesignProblem::values_without_budget`]).
    pub fn support_orbits_m(&self, x: &[f64]) -> Result<Vec<f64>, AnalysisError> {
        let (_, cons) = self.values_without_budget(x)?;
        Ok((0..self.spec.dampers.len())
            .map(|d| {
                let allow =
                    self.spec.dampers[d].limits.gap_ratio * x[DesignVector::slot(d, Var::G)].exp();
                cons.iter()
                    .filter(|c| {
                        c.name.site() == Some(d) && c.name.bound() == Some(Bound::SupportOrbit)
                    })
                    .map(|c| (c.value + 1.0) * allow)
                    .fold(0.0, f64::max)
            })
            .collect())
    }
}

impl Budgeted for DesignProblem<'_> {
    type Error = AnalysisError;
    fn dim(&self) -> usize {
        NVAR * self.spec.dampers.len()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let side = |f: fn(&(f64, f64)) -> f64| {
            self.spec
                .dampers
                .iter()
                .flat_map(|d| d.bounds.map(|b| f(b).ln()).0)
                .collect()
        };
        (side(|b| b.0), side(|b| b.1))
    }
    fn without_budget(
        &self,
        x: &[f64],
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        self.unbudgeted(x)
    }
    fn power(&self, x: &[f64]) -> Linearised {
        self.total_power(x)
    }
    /// Its rotor keeps every design's refined peaks ([`Evaluated`]): an
    /// evaluation seen before is only its constraints made again, about
    /// 1/20 of an evaluation's work, less than the copies of every
    /// evaluation a front's kept ends would make (benches/README.md, issue
    /// 17 session 20).
    fn keeps_evaluations(&self) -> bool {
        true
    }
    /// Every voltage scaled by the same factor (P ~ V^2), to 0.999 of the budget.
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64> {
        let p = self.total_power(x).value;
        let mut out = x.to_vec();
        if p > budget_w {
            let shift = 0.5 * (budget_w / p).ln() + 0.999f64.ln();
            for d in 0..x.len() / NVAR {
                out[DesignVector::slot(d, Var::V)] += shift;
            }
        }
        out
    }
}

impl Minimax for DesignProblem<'_> {
    type Error = AnalysisError;
    fn dim(&self) -> usize {
        Budgeted::dim(self)
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        Budgeted::bounds(self)
    }
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        self.linearise(x)
    }
}

/// A distinct local optimum among the starts of an optimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalOptimum {
    /// Objective (m).
    pub objective_m: f64,
    /// Total power (W).
    pub power_w: f64,
    /// Starts that reached it (within [`SAME_OPTIMUM`]).
    pub starts: usize,
    /// The designs of the first start that reached it (not tie-broken).
    pub designs: Vec<DamperDesign>,
}

/// Two objectives closer than this (relative) are the same optimum.
pub const SAME_OPTIMUM: f64 = 1e-3;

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
    /// Starts that reached the best objective (within [`SAME_OPTIMUM`]).
    pub starts_at_best: usize,
    /// The distinct feasible local optima the starts reached, best first.
    pub local_optima: Vec<LocalOptimum>,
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

/// `(columns, coefficient)` of the exponents that are not zero: one LP row.
fn row(e: &PerVar<f64>) -> Vec<(usize, f64)> {
    Var::ALL
        .into_iter()
        .filter(|&v| e[v] != 0.0)
        .map(|v| (v.index(), e[v]))
        .collect()
}

/// Least power, then least current, for the same dynamics: each damper's
/// k_m, k_EM and w_RL held, an LP in the logarithms.
fn tie_break(problem: &DesignProblem, x: &[f64]) -> Vec<f64> {
    let mut out = x.to_vec();
    let (lo, hi) = Budgeted::bounds(problem);
    let orbits = problem.support_orbits_m(x);
    for d in 0..problem.spec.dampers.len() {
        let xd = damper_log(x, d);
        let g = &problem.ev.sites[d].geometry;
        let (ew, ek) = (Monomial::w_rl(g).exps, Monomial::neg_k_em(g).exps);
        let km = Var::Km.index();
        let eq: Vec<Row> = vec![
            (row(&ew), ew.dot(&xd)),
            (row(&ek), ek.dot(&xd)),
            (vec![(km, 1.0)], xd[Var::Km]),
        ];
        let mut le: Vec<Row> = problem
            .monomials(d)
            .iter()
            .map(|l| (row(&l.m.exps), -l.m.log_coeff))
            .collect();
        let lim = problem.spec.dampers[d].limits;
        let Ok(orbit) = orbits.as_ref().map(|o| o[d]) else {
            continue;
        };
        le.push((vec![(Var::G.index(), -1.0)], -(orbit / lim.gap_ratio).ln()));
        for v in Var::ALL {
            let k = DesignVector::slot(d, v);
            le.push((vec![(v.index(), 1.0)], hi[k]));
            le.push((vec![(v.index(), -1.0)], -lo[k]));
        }
        let (power, current) = (Monomial::power().exps, Monomial::current().exps);
        let Ok(step1) = lp::solve(NVAR, &[0.0; NVAR], &power.0, &eq, &le) else {
            continue;
        };
        let p_min = power.dot(&PerVar(step1[..NVAR].try_into().expect("NVAR values")));
        le.push((row(&power), p_min + 1e-9));
        let chosen = lp::solve(NVAR, &[0.0; NVAR], &current.0, &eq, &le).unwrap_or(step1.clone());
        // keep the tie-break only if it does not raise the power
        let chosen_log = PerVar(chosen[..NVAR].try_into().expect("NVAR values"));
        if power.dot(&chosen_log) <= power.dot(&xd) + 1e-9 {
            // the LP holds its bounds to its tolerance (1e-8): a design
            // reported beyond a bound by that much is put back on it
            for v in Var::ALL {
                let k = DesignVector::slot(d, v);
                out[k] = chosen[v.index()].clamp(lo[k], hi[k]);
            }
        }
    }
    out
}

/// Corner designs of the bounds, voltage at its largest: per damper R and
/// N at their upper bounds, and G and k_m at each pair of their bounds,
/// in the order (G low, k_m high), (G high, k_m low), (G low, k_m low),
/// (G high, k_m high). Strong damping at the smallest gap and a soft,
/// wide damper are the two kinds of optimum lp_rotor has (README); the
/// four corners reach both from any budget.
pub fn corner_designs(spec: &DesignSpec) -> Vec<Vec<DamperDesign>> {
    [(false, true), (true, false), (false, false), (true, true)]
        .into_iter()
        .map(|(g_high, k_high)| {
            spec.dampers
                .iter()
                .map(|d| {
                    let pick = |v: Var, high: bool| {
                        let (lo, hi) = d.bounds[v];
                        if high {
                            hi
                        } else {
                            lo
                        }
                    };
                    DamperDesign {
                        r_ohm: pick(Var::R, true),
                        n_turns: pick(Var::N, true),
                        v_volt: pick(Var::V, true).min(d.limits.v_max_volt),
                        gap_m: pick(Var::G, g_high),
                        k_m_n_per_m: pick(Var::Km, k_high),
                    }
                })
                .collect()
        })
        .collect()
}

/// The starts of an optimisation: `warm` designs first, each moved into
/// the budget, then `halton` Halton points of the bounds; at least one
/// (the first Halton point when none is asked for).
pub fn starts(
    problem: &DesignProblem,
    warm: &[Vec<DamperDesign>],
    halton_starts: usize,
) -> Vec<Vec<f64>> {
    let (lo, hi) = Budgeted::bounds(problem);
    let budget = problem.spec.power_budget_w;
    let mut starts: Vec<Vec<f64>> = warm
        .iter()
        .map(|d| problem.within_budget(&variables_of(d), budget))
        .collect();
    let halton_starts = if starts.is_empty() {
        halton_starts.max(1)
    } else {
        halton_starts
    };
    for k in 0..halton_starts {
        let u = halton(k, lo.len());
        starts.push(
            (0..lo.len())
                .map(|i| lo[i] + u[i] * (hi[i] - lo[i]))
                .collect(),
        );
    }
    starts
}

/// The solver's settings for an optimisation with this iteration limit.
pub fn slp_settings(max_iterations: usize) -> SlpSettings {
    SlpSettings {
        max_iterations,
        step_refinement: false,
        ..Default::default()
    }
}

/// The solver's settings of the Pareto fronts: [`slp_settings`] with the
/// penalty at 10 ([`SlpSettings::penalty`]): the fronts' solves crawled
/// along the curved power budget at 100 (lp_rotor's fronts: 0.70 of the
/// iterations at 10, the optima as good, benches/README.md, issue 17
/// session 9). The single-budget optimiser keeps 100.
pub fn front_slp_settings(max_iterations: usize) -> SlpSettings {
    SlpSettings {
        penalty: 10.0,
        ..slp_settings(max_iterations)
    }
}

/// Solve from one start at the spec's budget.
pub fn solve_start(
    problem: &DesignProblem,
    x0: &[f64],
    settings: &SlpSettings,
) -> Result<Solve, AnalysisError> {
    front::solve_at_budget(problem, problem.spec.power_budget_w, x0, settings)
}

/// The distinct feasible optima among `solves` at `budget_w`, best first,
/// each with the number of solves that reached it.
pub fn local_optima(solves: &[&Solve], budget_w: f64, tolerance: f64) -> Vec<LocalOptimum> {
    let mut order: Vec<usize> = (0..solves.len())
        .filter(|&i| solves[i].feasible_at(budget_w, tolerance))
        .collect();
    order.sort_by(|&i, &j| {
        solves[i]
            .objective
            .total_cmp(&solves[j].objective)
            .then(i.cmp(&j))
    });
    let mut out: Vec<LocalOptimum> = Vec::new();
    for i in order {
        let s = solves[i];
        let j = s.objective * 1e-6;
        match out
            .iter_mut()
            .find(|b| (j - b.objective_m).abs() <= SAME_OPTIMUM * b.objective_m.abs())
        {
            Some(b) => b.starts += 1,
            None => out.push(LocalOptimum {
                objective_m: j,
                power_w: s.power_w,
                starts: 1,
                designs: designs_of(&s.result.x),
            }),
        }
    }
    out
}

/// The optimum among finished solves (in start order): the best design
/// feasible at the spec's budget, ties to the earlier start, else the one
/// with the least violation; then the tie-break and a last linearisation
/// for the reported figures.
pub fn select(problem: &DesignProblem, solves: &[&Solve]) -> Result<Optimum, AnalysisError> {
    let budget = problem.spec.power_budget_w;
    let tol = SlpSettings::default().feasibility;
    let over = |s: &Solve| s.violation + (s.power_w / budget - 1.0).max(0.0);
    let Some(best) = (0..solves.len())
        .filter(|&i| solves[i].feasible_at(budget, tol))
        .min_by(|&a, &b| {
            solves[a]
                .objective
                .total_cmp(&solves[b].objective)
                .then(a.cmp(&b))
        })
        .or_else(|| {
            (0..solves.len())
                .min_by(|&a, &b| over(solves[a]).total_cmp(&over(solves[b])).then(a.cmp(&b)))
        })
    else {
        return Err(AnalysisError::NonFinite {
            context: "selecting an optimum".into(),
            hint: "no start was run: give optimizer.starts >= 1".into(),
        });
    };
    let r = solves[best];
    let found = r.feasible_at(budget, tol);
    let branches = local_optima(solves, budget, tol);
    let x = if found {
        tie_break(problem, &r.result.x)
    } else {
        r.result.x.clone()
    };
    let (samples, cons) = problem.linearise(&x)?;
    let evaluations = solves.iter().map(|o| o.result.evaluations).sum();
    Ok(optimum_at(
        &x,
        (&samples, &cons),
        r,
        solves.len(),
        branches,
        evaluations,
        found,
    ))
}

/// The reported optimum at `x` from its last linearisation: objective,
/// power, active constraints, feasible only if the solve `r` that found it
/// was (`found`) and the linearisation agrees.
pub(crate) fn optimum_at(
    x: &[f64],
    (samples, cons): (&[Linearised], &[Linearised]),
    r: &Solve,
    starts: usize,
    local_optima: Vec<LocalOptimum>,
    evaluations: usize,
    found: bool,
) -> Optimum {
    let objective_um = samples.iter().map(|s| s.value).fold(0.0, f64::max);
    let violation: f64 = cons.iter().map(|c| c.value.max(0.0)).sum();
    let designs = designs_of(x);
    Optimum {
        power_w: total_power_w(&designs),
        designs,
        objective_m: objective_um * 1e-6,
        termination: r.result.termination,
        iterations: r.result.iterations,
        starts,
        starts_at_best: local_optima.first().map_or(0, |b| b.starts),
        local_optima,
        evaluations,
        active_constraints: cons
            .iter()
            .filter(|c| c.value > -1e-4)
            .map(|c| c.name.to_string())
            .collect(),
        feasible: found && violation <= 1e-5,
    }
}

/// Total electrical power of a set of designs, both axes (W).
pub fn total_power_w(designs: &[DamperDesign]) -> f64 {
    designs
        .iter()
        .map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm)
        .sum()
}

/// Optimise from the given starts, in parallel, keeping nothing: the
/// composition of [`starts`], [`solve_start`] and [`select`] (the study
/// runs the same with its starts kept).
pub fn optimise(
    ev: &Evaluator,
    spec: &DesignSpec,
    warm: &[Vec<DamperDesign>],
    halton_starts: usize,
    max_iterations: usize,
) -> Result<Optimum, AnalysisError> {
    let problem = DesignProblem { ev, spec };
    let settings = slp_settings(max_iterations);
    let runs = starts(&problem, warm, halton_starts)
        .par_iter()
        .map(|x0| solve_start(&problem, x0, &settings))
        .collect::<Result<Vec<_>, _>>()?;
    select(&problem, &runs.iter().collect::<Vec<_>>())
}

#[cfg(test)]
mod tests {
    use super::brent_minimum;
    use argmin::core::{CostFunction, Executor, State};
    use argmin::solver::brent::BrentOpt;

    struct F(fn(f64) -> f64);
    impl CostFunction for F {
        type Param = f64;
        type Output = f64;
        fn cost(&self, w: &f64) -> Result<f64, argmin::core::Error> {
            Ok((self.0)(*w))
        }
    }

    // Truth: argmin 0.11's BrentOpt under its Executor (the search the
    // peak refinement ran before), on curves of the kinds a peak search
    // meets (a resonance's peak inside the interval and at either end, a
    // flat curve, a step), with its limit of 40 iterations and with 3: the
    // same best point to the bit.
    #[test]
    fn brent_minimum_is_argmins_brent_to_the_bit() {
        let curves: [fn(f64) -> f64; 6] = [
            |w| -1.0 / ((w - 101.3).powi(2) + 0.37),
            |w| -1.0 / ((w - 95.0).powi(2) + 1e-3),
            |w| -1.0 / ((w - 110.0).powi(2) + 2.0),
            |_| -4.2,
            |w| if w < 103.1 { -1.0 } else { -2.0 },
            |w| (w - 100.0).sin() * (w * 0.1).exp(),
        ];
        let (lo, hi) = (95.0, 110.0);
        for (k, f) in curves.into_iter().enumerate() {
            for iters in [40, 3] {
                let res = Executor::new(
                    F(f),
                    BrentOpt::new(lo, hi).set_tolerance(1e-7, 1e-10 * (hi - lo)),
                )
                .configure(|st| st.max_iters(iters))
                .run()
                .unwrap();
                let theirs = res.state().get_best_param().copied();
                let ours =
                    brent_minimum::<()>((lo, hi), (1e-7, 1e-10 * (hi - lo)), iters, |w| Ok(f(w)))
                        .unwrap();
                assert_eq!(
                    theirs.map(f64::to_bits),
                    ours.map(f64::to_bits),
                    "curve {k}, {iters} iterations: {theirs:?} {ours:?}"
                );
            }
        }
    }
}
