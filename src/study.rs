//! The whole linear study of a problem: model, modes, Campbell diagram,
//! critical speeds and unbalance response, for the baseline and for each
//! damper design. The results are plain data for the report.

use crate::analysis::campbell::{
    campbell, critical_speeds, Campbell, CampbellSettings, CriticalSpeed,
};
use crate::analysis::modal::modes_at;
use crate::analysis::unbalance::{peak, sweep, Peak, ResponsePoint, Sweep};
use crate::analysis::{rad_s_to_rpm, rpm_to_rad_s, FittedDamper, LinearSystem};
use crate::checkpoint::Checkpoints;
use crate::damper::{DamperDesign, DamperProperties, Impedance};
use crate::error::AnalysisError;
use crate::input::{Built, Problem};
use crate::model::Point;
use crate::optimise::design::{
    budgets, optimise, pareto, variables_of, DesignProblem, DesignSpec, Optimum, ParetoPoint,
};
use crate::optimise::evaluator::Evaluator;
use serde::Serialize;
use std::collections::BTreeMap;

/// The modal analyses find the full model's eigenvalues with `|lambda|`
/// up to 2 pi times this (estimates from the undamped modes below it plus
/// static corrections, each refined on the full model); the harmonic
/// response always uses the full model.
pub const MODAL_CUTOFF_HZ: f64 = 3000.0;

/// Peak response of one design in one unbalance case (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResponsePeaks {
    /// Largest disk orbit over the whole sweep.
    pub peak: Peak,
    /// Largest disk orbit inside the operating band.
    pub band_peak: Peak,
}

/// Everything computed for one damper configuration.
#[derive(Debug, Clone)]
pub struct DesignResult {
    /// "baseline", "hand", ...
    pub label: String,
    /// Dampers fitted (empty for the baseline).
    pub dampers: Vec<FittedDamper>,
    /// Campbell diagram.
    pub campbell: Campbell,
    /// Critical speeds.
    pub critical_speeds: Vec<CriticalSpeed>,
    /// Unbalance sweep, all cases.
    pub sweep: Sweep,
    /// Peaks per case, in problem case order.
    pub peaks: Vec<ResponsePeaks>,
}

impl DesignResult {
    /// The objective: the largest band peak over the cases (m).
    pub fn objective_m(&self) -> f64 {
        self.peaks
            .iter()
            .map(|p| p.band_peak.amplitude_m)
            .fold(0.0, f64::max)
    }
}

/// One damper's derived quantities with c_eq at named speeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DamperReport {
    /// Damper name.
    pub name: String,
    /// Support name.
    pub support: String,
    /// Paper node number of the bearing on that support.
    pub node: usize,
    /// The design.
    pub design: DamperDesign,
    /// Derived quantities.
    pub properties: DamperProperties,
    /// Exact c_eq (N s/m) at speeds (rpm).
    pub c_eq_ns_per_m: BTreeMap<String, f64>,
}

/// The study of a problem.
#[derive(Debug, Clone)]
pub struct Study {
    /// The problem.
    pub problem: Problem,
    /// The built model.
    pub built: Built,
    /// Damped natural frequencies at rest (rad/s, `Im lambda`), ascending.
    pub natural_frequencies_rad_s: Vec<f64>,
    /// Undamped and damped natural frequencies, damping ratios and log
    /// decrements at rest, with their accuracy.
    pub at_rest: crate::analysis::modal::NaturalFrequencies,
    /// Baseline first, then the hand design if the problem has one.
    pub designs: Vec<DesignResult>,
    /// Where the response is reported.
    pub points: Vec<ResponsePoint>,
    /// Indices into `points` of the disk nodes.
    pub disk_points: Vec<usize>,
    /// The optimisation, if the problem allows one and it was asked for.
    pub optimisation: Option<Optimisation>,
    /// Transient checks: per design, a constant-speed run and a run-up.
    pub transients: Vec<crate::transient_study::TransientReport>,
}

/// What to run beyond the linear analyses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudySettings {
    /// Optimise the dampers.
    pub optimise: bool,
    /// Compute the Pareto fronts (with and without the pole/zero rules).
    pub pareto: bool,
    /// Run the transient checks.
    pub transient: bool,
}

impl StudySettings {
    /// Everything.
    pub fn all() -> Self {
        StudySettings {
            optimise: true,
            pareto: true,
            transient: true,
        }
    }
    /// The linear analyses only.
    pub fn linear() -> Self {
        StudySettings {
            optimise: false,
            pareto: false,
            transient: false,
        }
    }
}

/// The optimiser's results.
#[derive(Debug, Clone)]
pub struct Optimisation {
    /// The constraints it ran with.
    pub spec: DesignSpec,
    /// The optimum at the problem's budget.
    pub optimum: Optimum,
    /// The hand design's constraint values (value > 0 is violated), if there is one.
    pub hand_constraints: Vec<(String, f64)>,
    /// The hand design's objective by the optimiser's evaluation (m).
    pub hand_objective_m: Option<f64>,
    /// Front with the problem's constraints.
    pub pareto: Vec<ParetoPoint>,
    /// Front without the pole/zero rules.
    pub pareto_without_rules: Vec<ParetoPoint>,
    /// Wall time of the optimisation at the budget (s); not in summary.json.
    pub seconds: f64,
    /// Wall time of the fronts (s); not in summary.json.
    pub pareto_seconds: f64,
}

/// Constant speed at the baseline's first forward critical speed (0.5 s)
/// and a run-up through the band (2 s), for every design, in the case that
/// governs the baseline's objective; the runs go in parallel.
pub fn transient_checks(
    problem: &Problem,
    built: &Built,
    designs: &[DesignResult],
    obs: &dyn Observer,
    keep: &Checkpoints,
) -> Result<Vec<crate::transient_study::TransientReport>, AnalysisError> {
    use crate::analysis::transient::{SpeedProfile, TransientSettings};
    use rayon::prelude::*;
    let base = &designs[0];
    let case = (0..problem.cases.len())
        .max_by(|&a, &b| {
            base.peaks[a]
                .band_peak
                .amplitude_m
                .total_cmp(&base.peaks[b].band_peak.amplitude_m)
        })
        .unwrap_or(0);
    let crit = base
        .critical_speeds
        .iter()
        .find(|c| c.whirl == crate::analysis::modal::Whirl::Forward)
        .map_or(problem.band_rad_s.0, |c| rpm_to_rad_s(c.rpm));
    let (lo, hi) = problem.band_rad_s;
    let mut jobs = Vec::new();
    for d in designs {
        jobs.push((d, SpeedProfile::Constant(crit), 0.5));
        jobs.push((
            d,
            SpeedProfile::Ramp {
                from: 0.8 * lo,
                to: 1.1 * hi,
                duration: 2.0,
            },
            2.0,
        ));
    }
    let finished = std::sync::atomic::AtomicUsize::new(0);
    jobs.par_iter()
        .map(|(d, profile, duration)| {
            let _tell = Tell(&finished, obs, jobs.len());
            let label = if d.label == "baseline" {
                "none"
            } else {
                d.label.as_str()
            };
            let settings = TransientSettings {
                duration_s: *duration,
                gravity_m_per_s2: problem.analysis.gravity_m_per_s2,
                ..Default::default()
            };
            crate::transient_study::run(
                problem,
                built,
                label,
                &d.dampers,
                case,
                profile.clone(),
                &settings,
                false,
                keep,
                &format!(
                    "transient-{label}-{}",
                    if matches!(profile, SpeedProfile::Constant(_)) {
                        "constant"
                    } else {
                        "run-up"
                    }
                ),
            )
        })
        .collect()
}

/// Counts a finished job when dropped, whichever way the job ended.
struct Tell<'a>(&'a std::sync::atomic::AtomicUsize, &'a dyn Observer, usize);

impl Drop for Tell<'_> {
    fn drop(&mut self) {
        let n = self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        self.1.step("transient checks", n, self.2);
    }
}

/// The optimiser's setting-up: evaluator on the band grid and the constraints.
pub fn optimiser_setup(
    problem: &Problem,
    built: &Built,
    base: &LinearSystem,
) -> Result<Option<(Evaluator, DesignSpec)>, AnalysisError> {
    let o = &problem.optimizer;
    let hand_power = problem.hand_dampers().map(|h| {
        h.iter()
            .map(|d| 2.0 * d.design.properties(&d.site.geometry).power_w)
            .sum::<f64>()
    });
    let Some(budget) = o.power_budget_w.or(hand_power) else {
        return Ok(None);
    };
    let Some(spec) = DesignSpec::from_specs(
        &problem.dampers,
        budget,
        o.support_power_budget_w,
        o.pole_zero_rules,
    ) else {
        return Ok(None);
    };
    if problem.dampers.is_empty() {
        return Ok(None);
    }
    let response: Vec<Point> = match &o.response_nodes {
        Some(nodes) => nodes
            .iter()
            .map(|&n| Point::Rotor(built.input_nodes[n]))
            .collect(),
        None => built
            .model
            .disks
            .iter()
            .map(|d| Point::Rotor(d.node))
            .collect(),
    };
    let step = problem.analysis.response.step_rad_s;
    let (lo, hi) = problem.band_rad_s;
    let n = ((hi - lo) / step).ceil().max(1.0) as usize;
    let speeds: Vec<f64> = (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect();
    let sites: Vec<_> = problem.dampers.iter().map(|d| d.site.clone()).collect();
    Ok(Some((
        Evaluator::new(base, &sites, &problem.cases, &response, &speeds)?,
        spec,
    )))
}

fn run_optimisation(
    problem: &Problem,
    ev: &Evaluator,
    spec: DesignSpec,
    settings: StudySettings,
    obs: &dyn Observer,
    keep: &Checkpoints,
) -> Result<Optimisation, AnalysisError> {
    let o = &problem.optimizer;
    let hand: Option<Vec<DamperDesign>> = problem.dampers.iter().map(|d| d.hand).collect();
    let warm: Vec<Vec<DamperDesign>> = hand.clone().into_iter().collect();
    let halton = o.starts.saturating_sub(warm.len());
    let t = std::time::Instant::now();
    let optimum = optimise(ev, &spec, &warm, halton, o.max_iterations, keep, "optimum")?;
    let seconds = t.elapsed().as_secs_f64();
    let (hand_constraints, hand_objective_m) = match &hand {
        Some(h) => {
            let (samples, cons) = DesignProblem { ev, spec: &spec }.linearise(&variables_of(h))?;
            (
                cons.into_iter().map(|c| (c.name, c.value)).collect(),
                Some(samples.iter().map(|s| s.value).fold(0.0, f64::max) * 1e-6),
            )
        }
        None => (Vec::new(), None),
    };
    let t = std::time::Instant::now();
    let (mut front, mut free) = (Vec::new(), Vec::new());
    if settings.pareto {
        obs.stage(&format!("Pareto fronts: 2 x {} budgets", o.pareto_budgets));
        let b = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
        let mut starts = warm.clone();
        if optimum.feasible {
            starts.push(optimum.designs.clone());
        }
        let total = 2 * b.len();
        front = pareto(
            ev,
            &spec,
            &b,
            &starts,
            &[],
            1,
            o.max_iterations,
            &|k| obs.step("Pareto fronts, budgets", k, total),
            keep,
            "pareto-rules",
        )?;
        // the rules only remove designs: each rules optimum seeds the free front
        let seeds: Vec<Option<Vec<DamperDesign>>> = front
            .iter()
            .map(|p| p.optimum.feasible.then(|| p.optimum.designs.clone()))
            .collect();
        let spec_free = DesignSpec {
            pole_zero_rules: false,
            ..spec.clone()
        };
        let half = b.len();
        free = pareto(
            ev,
            &spec_free,
            &b,
            &starts,
            &seeds,
            1,
            o.max_iterations,
            &|k| obs.step("Pareto fronts, budgets", half + k, total),
            keep,
            "pareto-free",
        )?;
    }
    Ok(Optimisation {
        spec,
        optimum,
        hand_constraints,
        hand_objective_m,
        pareto: front,
        pareto_without_rules: free,
        seconds,
        pareto_seconds: t.elapsed().as_secs_f64(),
    })
}

/// Response points: every input node, then every support mass.
pub fn response_points(problem: &Problem, built: &Built) -> (Vec<ResponsePoint>, Vec<usize>) {
    let mut pts: Vec<ResponsePoint> = built
        .input_nodes
        .iter()
        .enumerate()
        .map(|(i, &n)| ResponsePoint {
            name: format!("node{}", i + 1),
            point: Point::Rotor(n),
        })
        .collect();
    for (j, s) in problem.supports.iter().enumerate() {
        pts.push(ResponsePoint {
            name: format!("support_{}", s.name),
            point: Point::Support(j),
        });
    }
    let disks = problem.disks.iter().map(|d| d.node).collect();
    (pts, disks)
}

/// Analyse one damper configuration.
pub fn analyse_design(
    problem: &Problem,
    base: &LinearSystem,
    label: &str,
    dampers: Vec<FittedDamper>,
    points: &[ResponsePoint],
    disk_points: &[usize],
) -> Result<DesignResult, AnalysisError> {
    for d in &dampers {
        let p = d.design.properties(&d.site.geometry);
        if !(p.k_eq_n_per_m > 0.0) {
            return Err(AnalysisError::Unstable {
                detail: format!(
                    "{} design of damper \"{}\": k_eq = k_m + k_EM = {:.1} + ({:.1}) = {:.1} N/m <= 0; raise k_m above {:.1} N/m or lower V",
                    label, d.site.name, d.design.k_m_n_per_m, p.k_em_n_per_m, p.k_eq_n_per_m, -p.k_em_n_per_m
                ),
            });
        }
    }
    let sys = base.with_dampers(dampers.clone());
    let speeds = problem.analysis.campbell.speeds();
    let c = campbell(
        &sys,
        &speeds,
        CampbellSettings {
            branches: problem.analysis.branches,
        },
    )?;
    // a damper design that destabilises the rotor is no design; the bare
    // rotor's own instability (cross-coupled seals, say) is a finding
    if let (Some(onset), false) = (c.onset_rad_s, sys.dampers.is_empty()) {
        return Err(AnalysisError::Unstable {
            detail: format!(
                "{label} design: an eigenvalue grows from {:.0} rpm (largest real part {:.3e} 1/s within the Campbell range); add damping or move the damper zero",
                rad_s_to_rpm(onset),
                c.max_real_part
            ),
        });
    }
    let crit = critical_speeds(&sys, &c, 0.01)?;
    let resp_speeds = problem.analysis.response.speeds();
    let sw = sweep(&sys, &problem.cases, points, &resp_speeds)?;
    let (lo, hi) = (
        resp_speeds[0],
        *resp_speeds.last().expect("grid has points"),
    );
    let peaks = (0..problem.cases.len())
        .map(|k| {
            Ok(ResponsePeaks {
                peak: peak(&sys, &problem.cases, &sw, k, disk_points, lo, hi)?,
                band_peak: peak(
                    &sys,
                    &problem.cases,
                    &sw,
                    k,
                    disk_points,
                    problem.band_rad_s.0,
                    problem.band_rad_s.1,
                )?,
            })
        })
        .collect::<Result<_, AnalysisError>>()?;
    Ok(DesignResult {
        label: label.into(),
        dampers,
        campbell: c,
        critical_speeds: crit,
        sweep: sw,
        peaks,
    })
}

/// A normalised constraint value above this is violated.
pub const VIOLATED: f64 = 1e-6;

impl Optimisation {
    /// The constraints the hand design violates, each named once (a
    /// constraint sampled at several peaks appears once).
    pub fn hand_violations(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for (n, v) in &self.hand_constraints {
            if *v > VIOLATED && !out.contains(&n.as_str()) {
                out.push(n);
            }
        }
        out
    }
}

/// Told when each stage of a study starts: the binary shows progress with
/// it, the library itself prints nothing.
pub trait Observer: Sync {
    /// A stage begins.
    fn stage(&self, name: &str);
    /// Within a stage, `done` of `total` items are finished.
    fn step(&self, _stage: &str, _done: usize, _total: usize) {}
}

/// An observer that ignores everything.
pub struct Silent;

impl Observer for Silent {
    fn stage(&self, _: &str) {}
}

impl Study {
    /// Run the study.
    pub fn run(problem: &Problem, settings: StudySettings) -> Result<Study, AnalysisError> {
        Self::run_observed(problem, settings, &Silent, &Checkpoints::none())
    }

    /// Run the study, telling `obs` when each stage starts, keeping the
    /// long stages' finished work in `keep` (and stopping when it is cancelled).
    pub fn run_observed(
        problem: &Problem,
        settings: StudySettings,
        obs: &dyn Observer,
        keep: &Checkpoints,
    ) -> Result<Study, AnalysisError> {
        obs.stage("model and static equilibrium");
        let built = problem.build()?;
        let base = LinearSystem::with_cutoff(
            built.model.clone(),
            vec![],
            Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ),
        )?;
        let rest = modes_at(&base, 0.0)?;
        let natural = rest.modes.iter().map(|m| m.frequency_rad_s).collect();
        let at_rest = rest.natural_frequencies();
        let (points, disk_points) = response_points(problem, &built);
        obs.stage("baseline: Campbell diagram, critical speeds, unbalance response");
        let mut designs = vec![analyse_design(
            problem,
            &base,
            "baseline",
            vec![],
            &points,
            &disk_points,
        )?];
        if let Some(hand) = problem.hand_dampers() {
            if !hand.is_empty() {
                obs.stage("hand design: Campbell diagram, critical speeds, unbalance response");
                designs.push(analyse_design(
                    problem,
                    &base,
                    "hand",
                    hand,
                    &points,
                    &disk_points,
                )?);
            }
        }
        let mut optimisation = None;
        if settings.optimise {
            if let Some((ev, spec)) = optimiser_setup(problem, &built, &base)? {
                obs.stage(&format!("optimiser: {} starts", problem.optimizer.starts));
                let opt = run_optimisation(problem, &ev, spec, settings, obs, keep)?;
                if opt.optimum.feasible {
                    let fitted = problem
                        .dampers
                        .iter()
                        .zip(&opt.optimum.designs)
                        .map(|(d, x)| FittedDamper {
                            site: d.site.clone(),
                            design: *x,
                        })
                        .collect();
                    // the modal check: an optimum that is not stable is no optimum
                    designs.push(analyse_design(
                        problem,
                        &base,
                        "optimized",
                        fitted,
                        &points,
                        &disk_points,
                    )?);
                }
                optimisation = Some(opt);
            }
        }
        let transients = if settings.transient {
            obs.stage(&format!(
                "transient checks: {} runs with Hertz bearings",
                2 * designs.len()
            ));
            transient_checks(problem, &built, &designs, obs, keep)?
        } else {
            Vec::new()
        };
        Ok(Study {
            problem: problem.clone(),
            built,
            natural_frequencies_rad_s: natural,
            at_rest,
            designs,
            points,
            disk_points,
            optimisation,
            transients,
        })
    }

    /// Speeds (rpm, labelled) at which c_eq is reported: band edges and the
    /// baseline's forward critical speeds.
    pub fn c_eq_speeds_rpm(&self) -> Vec<f64> {
        let mut v = vec![
            rad_s_to_rpm(self.problem.band_rad_s.0),
            rad_s_to_rpm(self.problem.band_rad_s.1),
        ];
        v.extend(self.designs[0].critical_speeds.iter().map(|c| c.rpm));
        v
    }

    /// Damper reports for a configuration.
    pub fn damper_reports(&self, dampers: &[FittedDamper]) -> Vec<DamperReport> {
        dampers
            .iter()
            .map(|d| {
                let node = self
                    .problem
                    .bearings
                    .iter()
                    .find(|b| b.support == Some(d.site.support))
                    .map_or(0, |b| b.node + 1);
                let z = Impedance::of(&d.design, &d.site.geometry);
                let c_eq = self
                    .c_eq_speeds_rpm()
                    .into_iter()
                    .map(|rpm| (format!("{rpm:.2}"), z.c_eq_ns_per_m(rpm_to_rad_s(rpm))))
                    .collect();
                DamperReport {
                    name: d.site.name.clone(),
                    support: self.problem.supports[d.site.support].name.clone(),
                    node,
                    design: d.design,
                    properties: d.design.properties(&d.site.geometry),
                    c_eq_ns_per_m: c_eq,
                }
            })
            .collect()
    }
}
