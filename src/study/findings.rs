//! What decides the design, as facts for the report's verdict: each
//! design's objective against the baseline's, the hand design's violated
//! constraints (each named once, at its worst), the optimum's binding
//! constraints and the variables it left on a bound, the damping the
//! dampers add against the supports' own, the support orbits against the
//! air-gap limit, and what each transient check can and cannot show
//! (steady or not, against the linear response). The report words them;
//! everything here is computed from the study's results.

use super::optimisation::{Optimisation, VIOLATED};
use super::transient_run::TransientReport;
use super::{DesignKind, DesignResult, Whirl};
use crate::analysis::transient::Outcome;
use crate::analysis::unbalance::ResponsePoint;
use crate::damper::{DamperDesign, PerVar, Var};
use crate::input::Problem;
use crate::model::Point;
use crate::units::rpm_to_rad_s;
use serde::Serialize;

/// The scenario of every linear figure: what the objective is.
pub const LINEAR_SCENARIO: &str =
    "linear steady state, nominal unbalance, worst case over the unbalance cases and the band";

/// A transient check is taken as steady once its 1x window starts this
/// many envelope time constants `1/(zeta w)` after the start (e^-3: 5 %).
pub const STEADY_TIME_CONSTANTS: f64 = 3.0;

/// The window of the transient's 1x fit (s), from its end.
pub const ONE_X_WINDOW_S: f64 = 0.2;

/// One design's objective against the baseline's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectiveFinding {
    /// Which design.
    pub design: DesignKind,
    /// The largest disk orbit over the band and the cases (m).
    pub objective_m: f64,
    /// Change against the baseline (%); none for the baseline.
    pub change_percent: Option<f64>,
    /// The case that sets it.
    pub case: String,
    /// The disk that sets it.
    pub disk: String,
    /// The speed of that peak (rad/s).
    pub speed_rad_s: f64,
    /// Whether its stability verdict lets it be used.
    pub acceptable: bool,
}

/// A constraint of the optimiser, at its worst sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintFinding {
    /// `damper.kind` or `total_power`.
    pub name: String,
    /// The normalised value `m - 1` (> 0 violated).
    pub value: f64,
    /// The quantity over its limit, `m` (1 at the limit).
    pub ratio: f64,
    /// How many samples (peaks) the constraint had; the worst is kept.
    pub samples: usize,
}

/// The hand design by the optimiser's constraints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandFinding {
    /// Every constraint holds.
    pub feasible: bool,
    /// The violated ones, at their worst, in the optimiser's order.
    pub violated: Vec<ConstraintFinding>,
}

/// A design variable on one of its bounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundFinding {
    /// The damper.
    pub damper: String,
    /// The variable's key (`r_ohm`, `gap_m`, ...).
    pub variable: &'static str,
    /// `lower` or `upper`.
    pub bound: &'static str,
    /// The value (SI).
    pub value: f64,
}

/// The optimum at the problem's budget.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimumFinding {
    /// Every constraint holds.
    pub feasible: bool,
    /// Total power used (W).
    pub power_w: f64,
    /// The budget (W).
    pub power_budget_w: f64,
    /// The constraints at their limit (binding).
    pub binding: Vec<String>,
    /// Variables left on a bound.
    pub on_bounds: Vec<BoundFinding>,
}

/// The equivalent damping one damper adds, against its support's own.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampingFinding {
    /// Which design.
    pub design: DesignKind,
    /// The damper.
    pub damper: String,
    /// Its support.
    pub support: String,
    /// The support's own viscous damping per direction (N s/m).
    pub support_damping_ns_per_m: f64,
    /// Exact `c_eq` at the baseline's critical speeds in the band:
    /// `(speed rpm, c_eq N s/m)`.
    pub c_eq_at_critical: Vec<(f64, f64)>,
}

/// A support's worst orbit over the band, against its damper's air-gap limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportOrbitFinding {
    /// Which design.
    pub design: DesignKind,
    /// The support.
    pub support: String,
    /// The largest orbit major semi-axis in the band, grid speeds, worst case (m).
    pub orbit_m: f64,
    /// Its speed (rad/s).
    pub speed_rad_s: f64,
    /// Its case.
    pub case: String,
    /// `eta G` of the damper on it (m), if the design has one with limits.
    pub limit_m: Option<f64>,
}

/// A support's orbit over the whole sweep, worst case at each speed: the
/// data of the support-orbit chart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportOrbitCurve {
    /// Which design.
    pub design: DesignKind,
    /// The support.
    pub support: String,
    /// `eta G` of its damper (m), if any.
    pub limit_m: Option<f64>,
    /// Major semi-axis at each sweep speed, the largest over the cases (m).
    #[serde(skip)]
    pub major_m: Vec<f64>,
}

/// The speed profile of a transient check, in words' terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "profile", rename_all = "snake_case")]
pub enum TransientProfile {
    /// Constant speed.
    Constant {
        /// The speed (rpm).
        speed_rpm: f64,
    },
    /// A run-up.
    RunUp {
        /// From (rpm).
        from_rpm: f64,
        /// To (rpm).
        to_rpm: f64,
        /// The acceleration (rpm/s).
        rate_rpm_per_s: f64,
    },
}

/// The mode a transient check meets, and how long it takes to build.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeTiming {
    /// The design's forward critical speed (rpm).
    pub critical_rpm: f64,
    /// Its damping ratio.
    pub damping_ratio: f64,
    /// The envelope time constant `1 / (zeta w)` (s).
    pub time_constant_s: f64,
    /// Constant speed: the run's time before its 1x window, in time
    /// constants. Run-up: the time spent in the half-power band `2 zeta w`,
    /// in time constants.
    pub time_constants: f64,
}

/// What one transient check shows, and what it cannot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransientFinding {
    /// Which design.
    pub design: DesignKind,
    /// The case.
    pub case: String,
    /// Speed profile.
    pub profile: TransientProfile,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Went to its end (no air gap, Hertz range or divergence).
    pub completed: bool,
    /// The largest 1x orbit major semi-axis over the disks, last 0.2 s
    /// (constant speed) (m).
    pub one_x_major_m: Option<f64>,
    /// The largest distance of a disk from its static position (m).
    pub max_amplitude_m: f64,
    /// The speed there (rpm).
    pub max_at_rpm: f64,
    /// The linear steady-state response of the same design and case:
    /// at the run's speed (constant speed, largest disk, nearest grid
    /// speed), or the largest in the run's speed range (run-up) (m).
    pub linear_m: f64,
    /// The mode the check meets: the forward critical speed nearest its
    /// speed (constant), or the first one it passes (run-up).
    pub mode: Option<ModeTiming>,
    /// Whether the response had time to reach its steady amplitude
    /// ([`STEADY_TIME_CONSTANTS`]) and, where measured, its 1x envelope
    /// stopped moving.
    pub steady: bool,
    /// Constant speed: the 1x envelope's relative change between the last
    /// two windows.
    pub envelope_change: Option<f64>,
    /// Constant speed: the difference from the linear value, bearing model
    /// by bearing model.
    pub mechanisms: Option<super::mechanisms::Mechanisms>,
    /// Constant speed, `run`'s checks: the largest 1x orbit of the same run
    /// from a cage angle 1 mrad further (m), the settled orbit's chaotic
    /// scatter.
    pub perturbed_one_x_m: Option<f64>,
}

/// Everything the verdict says.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Findings {
    /// The scenario of the objectives.
    pub scenario: &'static str,
    /// Per design, baseline first.
    pub objectives: Vec<ObjectiveFinding>,
    /// The hand design by the optimiser's constraints, if both exist.
    pub hand: Option<HandFinding>,
    /// The optimum, if the optimiser ran.
    pub optimum: Option<OptimumFinding>,
    /// Per damper of each design with dampers.
    pub damping: Vec<DampingFinding>,
    /// Per design and support.
    pub support_orbits: Vec<SupportOrbitFinding>,
    /// Per transient check.
    pub transients: Vec<TransientFinding>,
    /// Per point of the front with the rules, the variables on a bound.
    pub pareto_on_bounds: Vec<Vec<BoundFinding>>,
    /// The same for the front without the rules.
    pub pareto_free_on_bounds: Vec<Vec<BoundFinding>>,
}

/// The constraints, each name once at its worst value, in first-seen order.
pub fn worst_constraints(values: &[(String, f64)]) -> Vec<ConstraintFinding> {
    let mut out: Vec<ConstraintFinding> = Vec::new();
    for (name, v) in values {
        match out.iter_mut().find(|c| &c.name == name) {
            Some(c) => {
                c.samples += 1;
                if *v > c.value {
                    c.value = *v;
                    c.ratio = v + 1.0;
                }
            }
            None => out.push(ConstraintFinding {
                name: name.clone(),
                value: *v,
                ratio: v + 1.0,
                samples: 1,
            }),
        }
    }
    out
}

fn value_of(d: &DamperDesign, v: Var) -> f64 {
    match v {
        Var::R => d.r_ohm,
        Var::N => d.n_turns,
        Var::V => d.v_volt,
        Var::G => d.gap_m,
        Var::Km => d.k_m_n_per_m,
    }
}

/// The variables of `designs` on a bound (within 1e-6 relative).
pub fn on_bounds(
    names: &[String],
    bounds: &[PerVar<(f64, f64)>],
    designs: &[DamperDesign],
) -> Vec<BoundFinding> {
    let mut out = Vec::new();
    for ((name, b), d) in names.iter().zip(bounds).zip(designs) {
        for v in Var::ALL {
            let (x, (lo, hi)) = (value_of(d, v), b[v]);
            let bound = if (x - lo).abs() <= 1e-6 * lo.abs() {
                "lower"
            } else if (x - hi).abs() <= 1e-6 * hi.abs() {
                "upper"
            } else {
                continue;
            };
            out.push(BoundFinding {
                damper: name.clone(),
                variable: v.key(),
                bound,
                value: x,
            });
        }
    }
    out
}

/// The inputs of the findings: the study's results before they are put together.
pub struct Inputs<'a> {
    /// The problem.
    pub problem: &'a Problem,
    /// The designs, baseline first.
    pub designs: &'a [DesignResult],
    /// The response points.
    pub points: &'a [ResponsePoint],
    /// Indices into `points` of the disks, in problem order.
    pub disk_points: &'a [usize],
    /// The optimisation, if run.
    pub optimisation: Option<&'a Optimisation>,
    /// The transient checks.
    pub transients: &'a [TransientReport],
}

impl Inputs<'_> {
    /// The response point of support `j`.
    fn support_point(&self, j: usize) -> Option<usize> {
        self.points
            .iter()
            .position(|p| p.point == Point::Support(j))
    }

    /// Each support that carries a damper and is swept: its index, its
    /// spec and its response point.
    fn damped_supports(
        &self,
    ) -> impl Iterator<Item = (usize, &crate::input::SupportSpec, usize)> + '_ {
        self.problem
            .supports
            .iter()
            .enumerate()
            .filter(|(j, _)| self.problem.dampers.iter().any(|x| x.site.support == *j))
            .filter_map(|(j, s)| Some((j, s, self.support_point(j)?)))
    }

    /// The largest disk orbit of `d` in `case` at sweep index `k` (m), and its disk.
    fn disk_max(&self, d: &DesignResult, case: usize, k: usize) -> (f64, usize) {
        self.disk_points
            .iter()
            .enumerate()
            .map(|(i, &p)| (d.sweep.major_m(case, k, p), i))
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// The sweep index nearest `w` (rad/s).
    fn nearest(d: &DesignResult, w: f64) -> usize {
        let s = &d.sweep.speeds_rad_s;
        (0..s.len())
            .min_by(|&a, &b| (s[a] - w).abs().total_cmp(&(s[b] - w).abs()))
            .unwrap_or(0)
    }

    fn objectives(&self) -> Vec<ObjectiveFinding> {
        let base = self.designs.first().map(DesignResult::objective_m);
        self.designs
            .iter()
            .filter(|d| !d.peaks.is_empty())
            .map(|d| {
                let j = d.objective_m();
                let case = (0..d.peaks.len())
                    .max_by(|&a, &b| {
                        d.peaks[a]
                            .band_peak
                            .amplitude_m
                            .total_cmp(&d.peaks[b].band_peak.amplitude_m)
                    })
                    .unwrap_or(0);
                let w = d.peaks[case].band_peak.speed_rad_s;
                let (_, disk) = self.disk_max(d, case, Self::nearest(d, w));
                ObjectiveFinding {
                    design: d.kind,
                    objective_m: j,
                    change_percent: base
                        .filter(|_| d.kind != DesignKind::Baseline)
                        .map(|b| 100.0 * (j - b) / b),
                    case: self.problem.cases[case].name.clone(),
                    disk: self
                        .problem
                        .disks
                        .get(disk)
                        .map_or_else(String::new, |x| x.name.clone()),
                    speed_rad_s: w,
                    acceptable: d.acceptable(),
                }
            })
            .collect()
    }

    fn damping(&self) -> Vec<DampingFinding> {
        let (lo, hi) = self.problem.band_rad_s;
        let crit: Vec<f64> = self
            .designs
            .first()
            .map(|b| {
                b.critical_speeds
                    .iter()
                    .filter(|c| c.speed_rad_s >= lo && c.speed_rad_s <= hi)
                    .map(|c| c.speed_rpm())
                    .collect()
            })
            .unwrap_or_default();
        let mut out = Vec::new();
        for d in self.designs.iter().filter(|d| !d.dampers.is_empty()) {
            for (f, r) in d.dampers.iter().zip(&d.damper_reports) {
                let support = &self.problem.supports[f.site.support];
                out.push(DampingFinding {
                    design: d.kind,
                    damper: r.name.clone(),
                    support: support.name.clone(),
                    support_damping_ns_per_m: support.damping_ns_per_m,
                    c_eq_at_critical: r
                        .c_eq
                        .iter()
                        .filter(|c| crit.iter().any(|s| (s - c.speed_rpm).abs() < 1e-9))
                        .map(|c| (c.speed_rpm, c.c_eq_ns_per_m))
                        .collect(),
                });
            }
        }
        out
    }

    /// `eta G` of the damper of `design` on support `j`, if any.
    fn limit_m(&self, d: &DesignResult, j: usize) -> Option<f64> {
        let f = d.dampers.iter().find(|f| f.site.support == j)?;
        let spec = self
            .problem
            .dampers
            .iter()
            .find(|s| s.site.name == f.site.name)?;
        Some(spec.limits?.gap_ratio * f.design.gap_m)
    }

    fn support_curves(&self) -> Vec<SupportOrbitCurve> {
        let mut out = Vec::new();
        for d in self.designs.iter().filter(|d| !d.peaks.is_empty()) {
            for (j, s, p) in self.damped_supports() {
                let major_m = (0..d.sweep.speeds_rad_s.len())
                    .map(|k| {
                        (0..d.sweep.amplitudes.len())
                            .map(|c| d.sweep.major_m(c, k, p))
                            .fold(0.0, f64::max)
                    })
                    .collect();
                out.push(SupportOrbitCurve {
                    design: d.kind,
                    support: s.name.clone(),
                    limit_m: self.limit_m(d, j),
                    major_m,
                });
            }
        }
        out
    }

    fn support_orbits(&self) -> Vec<SupportOrbitFinding> {
        let (lo, hi) = self.problem.band_rad_s;
        let mut out = Vec::new();
        for d in self.designs.iter().filter(|d| !d.peaks.is_empty()) {
            for (j, s, p) in self.damped_supports() {
                let mut worst = (0.0, 0.0, 0usize);
                for (k, &w) in d.sweep.speeds_rad_s.iter().enumerate() {
                    if w < lo || w > hi {
                        continue;
                    }
                    for c in 0..d.sweep.amplitudes.len() {
                        let a = d.sweep.major_m(c, k, p);
                        if a > worst.0 {
                            worst = (a, w, c);
                        }
                    }
                }
                out.push(SupportOrbitFinding {
                    design: d.kind,
                    support: s.name.clone(),
                    orbit_m: worst.0,
                    speed_rad_s: worst.1,
                    case: self.problem.cases[worst.2].name.clone(),
                    limit_m: self.limit_m(d, j),
                });
            }
        }
        out
    }

    fn transient(&self, r: &TransientReport) -> Option<TransientFinding> {
        let d = self.designs.iter().find(|d| d.kind == r.design)?;
        let case = self.problem.cases.iter().position(|c| c.name == r.case)?;
        let forward: Vec<_> = d
            .critical_speeds
            .iter()
            .filter(|c| c.whirl == Whirl::Forward && c.damping_ratio > 0.0)
            .collect();
        let timing = |c: &crate::analysis::campbell::CriticalSpeed, t: f64| {
            let tau = 1.0 / (c.damping_ratio * c.speed_rad_s);
            ModeTiming {
                critical_rpm: c.speed_rpm(),
                damping_ratio: c.damping_ratio,
                time_constant_s: tau,
                time_constants: t / tau,
            }
        };
        let one_x = r
            .disks
            .values()
            .filter_map(|x| x.one_x_major_um)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
            .map(|um| um * 1e-6);
        let (max_amp, at) = r
            .disks
            .values()
            .map(|x| (x.max_amplitude_um * 1e-6, x.at_rpm))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let (profile, linear_m, mode) = match (r.rpm, r.run_up_rpm) {
            (Some(rpm), _) => {
                let w = rpm_to_rad_s(rpm);
                let k = Self::nearest(d, w);
                let mode = forward
                    .iter()
                    .min_by(|a, b| {
                        (a.speed_rad_s - w)
                            .abs()
                            .total_cmp(&(b.speed_rad_s - w).abs())
                    })
                    .map(|c| timing(c, (r.duration_s - ONE_X_WINDOW_S).max(0.0)));
                (
                    TransientProfile::Constant { speed_rpm: rpm },
                    // the harmonic solve at the run's own speed, where the check made one
                    r.steady
                        .as_ref()
                        .map_or_else(|| self.disk_max(d, case, k).0, |c| c.linear_m),
                    mode,
                )
            }
            (None, Some([a, b])) => {
                let rate = (b - a) / r.duration_s;
                let (lo, hi) = (rpm_to_rad_s(a.min(b)), rpm_to_rad_s(a.max(b)));
                let linear = (0..d.sweep.speeds_rad_s.len())
                    .filter(|&k| (lo..=hi).contains(&d.sweep.speeds_rad_s[k]))
                    .map(|k| self.disk_max(d, case, k).0)
                    .fold(0.0, f64::max);
                let alpha = rpm_to_rad_s(rate.abs()).max(1e-12);
                let mode = forward
                    .iter()
                    .find(|c| (lo..=hi).contains(&c.speed_rad_s))
                    .map(|c| timing(c, 2.0 * c.damping_ratio * c.speed_rad_s / alpha));
                (
                    TransientProfile::RunUp {
                        from_rpm: a,
                        to_rpm: b,
                        rate_rpm_per_s: rate,
                    },
                    linear,
                    mode,
                )
            }
            _ => return None,
        };
        Some(TransientFinding {
            design: r.design,
            case: r.case.clone(),
            // the envelope test where the check made one: long enough and no longer moving
            steady: r.steady.as_ref().map_or_else(
                || {
                    mode.as_ref()
                        .is_some_and(|m| m.time_constants >= STEADY_TIME_CONSTANTS)
                },
                |c| c.steady,
            ),
            envelope_change: r.steady.as_ref().map(|c| c.envelope_change),
            mechanisms: r.mechanisms.clone(),
            perturbed_one_x_m: r.steady.as_ref().and_then(|c| c.perturbed_m),
            profile,
            duration_s: r.duration_s,
            completed: r.outcome == Outcome::Completed,
            one_x_major_m: one_x,
            max_amplitude_m: max_amp,
            max_at_rpm: at,
            linear_m,
            mode,
        })
    }

    /// The findings, and the support-orbit curves.
    pub fn findings(&self) -> (Findings, Vec<SupportOrbitCurve>) {
        let hand = self.optimisation.and_then(|o| {
            (!o.hand_constraints.is_empty()).then(|| {
                let violated: Vec<ConstraintFinding> = worst_constraints(&o.hand_constraints)
                    .into_iter()
                    .filter(|c| c.value > VIOLATED)
                    .collect();
                HandFinding {
                    feasible: violated.is_empty(),
                    violated,
                }
            })
        });
        let names: Vec<String> = self
            .problem
            .dampers
            .iter()
            .map(|d| d.site.name.clone())
            .collect();
        let front_bounds = |o: &Optimisation, front: &[crate::optimise::ParetoPoint]| {
            let bounds: Vec<_> = o.spec.dampers.iter().map(|d| d.bounds).collect();
            front
                .iter()
                .map(|p| {
                    if p.optimum.feasible {
                        on_bounds(&names, &bounds, &p.optimum.designs)
                    } else {
                        Vec::new()
                    }
                })
                .collect::<Vec<_>>()
        };
        let optimum = self.optimisation.map(|o| {
            let bounds: Vec<_> = o.spec.dampers.iter().map(|d| d.bounds).collect();
            OptimumFinding {
                feasible: o.optimum.feasible,
                power_w: o.optimum.power_w,
                power_budget_w: o.spec.power_budget_w,
                binding: o.optimum.active_constraints.clone(),
                on_bounds: on_bounds(&names, &bounds, &o.optimum.designs),
            }
        });
        let findings = Findings {
            scenario: LINEAR_SCENARIO,
            objectives: self.objectives(),
            hand,
            optimum,
            damping: self.damping(),
            support_orbits: self.support_orbits(),
            transients: self
                .transients
                .iter()
                .filter_map(|r| self.transient(r))
                .collect(),
            pareto_on_bounds: self
                .optimisation
                .map(|o| front_bounds(o, &o.pareto))
                .unwrap_or_default(),
            pareto_free_on_bounds: self
                .optimisation
                .map(|o| front_bounds(o, &o.pareto_without_rules))
                .unwrap_or_default(),
        };
        (findings, self.support_curves())
    }
}
