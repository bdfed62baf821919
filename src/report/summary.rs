//! summary.json: a [`Summary`] built from the study's results, with the
//! units of the edges (rpm, um) in its key names. Serialised through
//! `serde_json::Value`, whose maps keep their keys sorted, so the file's
//! layout does not depend on the order of the fields here.

use crate::damper::DamperDesign;
use crate::study::{
    BearingStiffness, CriticalSpeed, DamperReport, DesignResult, DiskFigures, EigenAccuracy,
    Findings, FoldBranch, FoldReport, Front, Limit, Optimisation, Outcome, ParetoPoint, PlanRecord,
    Study, Termination, TransientReport, Verdict, Whirl, MODAL_CUTOFF_HZ, VIOLATED,
};
use crate::units::{a_per_m2_to_a_per_mm2, m_to_um, rad_s_to_hz, rad_s_to_rpm};
use serde::Serialize;
use std::collections::BTreeMap;

/// A critical speed (rpm).
#[derive(Debug, Clone, Serialize)]
pub struct CriticalRow {
    rpm: f64,
    whirl: Whirl,
    mode: usize,
    damping_ratio: f64,
}

impl From<&CriticalSpeed> for CriticalRow {
    fn from(c: &CriticalSpeed) -> Self {
        CriticalRow {
            rpm: c.speed_rpm(),
            whirl: c.whirl,
            mode: c.mode,
            damping_ratio: c.damping_ratio,
        }
    }
}

/// The model's figures.
#[derive(Debug, Clone, Serialize)]
struct ModelRow {
    dofs: usize,
    elements: usize,
    mesh_refine: usize,
    total_mass_kg: f64,
    bearing_linear_stiffness_n_per_m: Vec<f64>,
    bearings: Vec<BearingStiffness>,
}

/// The oscillating modes at rest, each figure named for what it is.
#[derive(Debug, Clone, Serialize)]
struct AtRestRow {
    undamped_hz: Vec<f64>,
    damped_hz: Vec<f64>,
    damping_ratios: Vec<f64>,
    log_decrements: Vec<f64>,
}

/// How the eigenvalues were found and how accurate they are.
#[derive(Debug, Clone, Serialize)]
struct EigenvaluesRow {
    range_hz: f64,
    at_rest: EigenAccuracy,
    campbell: BTreeMap<&'static str, EigenAccuracy>,
}

#[derive(Debug, Clone, Serialize)]
struct StabilityRow {
    stable: bool,
    onset_rpm: Option<f64>,
    max_real_part_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
enum VerdictRow {
    Stable,
    NonPositiveStaticStiffness {
        damper: String,
        k_eq_n_per_m: f64,
    },
    Unstable {
        onset_rpm: f64,
        max_real_part_per_s: f64,
    },
}

impl From<&Verdict> for VerdictRow {
    fn from(v: &Verdict) -> Self {
        match v {
            Verdict::Stable => VerdictRow::Stable,
            Verdict::NonPositiveStaticStiffness {
                damper,
                k_eq_n_per_m,
            } => VerdictRow::NonPositiveStaticStiffness {
                damper: damper.clone(),
                k_eq_n_per_m: *k_eq_n_per_m,
            },
            Verdict::Unstable {
                onset_rad_s,
                max_real_part_per_s,
            } => VerdictRow::Unstable {
                onset_rpm: rad_s_to_rpm(*onset_rad_s),
                max_real_part_per_s: *max_real_part_per_s,
            },
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct ReferenceSpeed {
    reference_rpm: f64,
    samd_opt_rpm: Option<f64>,
    difference_percent: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
struct ReferenceRow {
    source: String,
    forward_critical_speeds: Vec<ReferenceSpeed>,
}

#[derive(Debug, Clone, Serialize)]
struct PeaksRow {
    peak_um: f64,
    peak_rpm: f64,
    band_peak_um: f64,
    band_peak_rpm: f64,
}

/// One damper of a design, its tables in the units of the edges.
#[derive(Debug, Clone, Serialize)]
pub struct DamperRow {
    name: String,
    support: String,
    node: usize,
    r_ohm: f64,
    n_turns: f64,
    v_volt: f64,
    gap_m: f64,
    k_m_n_per_m: f64,
    l0_h: f64,
    w_rl_rad_s: f64,
    w_z_rad_s: f64,
    k_em_n_per_m: f64,
    k_eq_n_per_m: f64,
    power_w: f64,
    power_support_w: f64,
    current_a: f64,
    current_density_a_per_mm2: f64,
    flux_density_t: f64,
    coil_resistance_ohm: f64,
    c_nominal_ns_per_m: f64,
    /// Keyed by the speed in rpm with two decimals.
    c_eq_ns_per_m: BTreeMap<String, f64>,
    /// Speeds between which the voltage is on (rpm).
    window_rpm: [f64; 2],
}

impl From<&DamperReport> for DamperRow {
    fn from(r: &DamperReport) -> Self {
        let (x, q) = (r.design, r.properties);
        DamperRow {
            name: r.name.clone(),
            support: r.support.clone(),
            node: r.node,
            window_rpm: [
                rad_s_to_rpm(r.window_rad_s.0),
                rad_s_to_rpm(r.window_rad_s.1),
            ],
            r_ohm: x.r_ohm,
            n_turns: x.n_turns,
            v_volt: x.v_volt,
            gap_m: x.gap_m,
            k_m_n_per_m: x.k_m_n_per_m,
            l0_h: q.l0_h,
            w_rl_rad_s: q.w_rl_rad_s,
            w_z_rad_s: q.w_z_rad_s,
            k_em_n_per_m: q.k_em_n_per_m,
            k_eq_n_per_m: q.k_eq_n_per_m,
            power_w: q.power_w,
            power_support_w: 2.0 * q.power_w,
            current_a: q.current_a,
            current_density_a_per_mm2: a_per_m2_to_a_per_mm2(q.current_density_a_per_m2),
            flux_density_t: q.flux_density_t,
            coil_resistance_ohm: q.coil_resistance_ohm,
            c_nominal_ns_per_m: q.c_nominal_ns_per_m,
            c_eq_ns_per_m: r
                .c_eq
                .iter()
                .map(|c| (format!("{:.2}", c.speed_rpm), c.c_eq_ns_per_m))
                .collect(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct ConstraintRow {
    constraint: String,
    value: f64,
    violated: bool,
}

#[derive(Debug, Clone, Serialize)]
struct HandStanding {
    objective_um: Option<f64>,
    feasible: bool,
    violated_constraints: Vec<String>,
    constraints: Vec<ConstraintRow>,
}

/// A distinct optimum reached by the starts at the problem's budget.
#[derive(Debug, Clone, Serialize)]
struct LocalOptimumRow {
    objective_um: f64,
    power_w: f64,
    starts: usize,
}

#[derive(Debug, Clone, Serialize)]
struct OptimizerRow {
    termination: Termination,
    feasible: bool,
    iterations: usize,
    starts: usize,
    starts_at_best: usize,
    /// Every distinct optimum the starts reached, best first.
    local_optima: Vec<LocalOptimumRow>,
    evaluations: usize,
    active_constraints: Vec<String>,
    objective_um: Option<f64>,
    power_w: f64,
    power_budget_w: f64,
    pole_zero_rules: bool,
    tie_break: &'static str,
    designs: Vec<DamperDesign>,
    seconds: &'static str,
    hand_design: HandStanding,
}

/// One point of a front.
#[derive(Debug, Clone, Serialize)]
pub struct FrontRow {
    power_budget_w: f64,
    power_w: f64,
    objective_um: Option<f64>,
    feasible: bool,
    termination: Termination,
    active_constraints: Vec<String>,
    designs: Vec<DamperDesign>,
    /// At the problem's budget, where the optimiser's design there draws
    /// another power: why ([`Optimisation::budget_point_note`]); absent elsewhere.
    #[serde(skip_serializing_if = "Option::is_none")]
    note: Option<String>,
}

impl From<&ParetoPoint> for FrontRow {
    fn from(pt: &ParetoPoint) -> Self {
        let o = &pt.optimum;
        FrontRow {
            power_budget_w: pt.power_budget_w,
            power_w: o.power_w,
            objective_um: o.feasible.then(|| m_to_um(o.objective_m)),
            feasible: o.feasible,
            termination: o.termination,
            active_constraints: o.active_constraints.clone(),
            designs: o.designs.clone(),
            note: None,
        }
    }
}

/// The hand design at its own power, beside the fronts.
#[derive(Debug, Clone, Serialize)]
pub struct HandPoint {
    power_w: f64,
    objective_um: f64,
}

/// pareto.json: both fronts and the hand design.
#[derive(Debug, Clone, Serialize)]
pub struct Fronts {
    with_rules: Vec<FrontRow>,
    without_pole_zero_rules: Vec<FrontRow>,
    hand: Option<HandPoint>,
}

impl From<&Optimisation> for Fronts {
    fn from(o: &Optimisation) -> Self {
        Fronts {
            with_rules: o
                .pareto
                .iter()
                .map(|p| FrontRow {
                    note: o.budget_point_note(p),
                    ..FrontRow::from(p)
                })
                .collect(),
            without_pole_zero_rules: o.pareto_without_rules.iter().map(FrontRow::from).collect(),
            hand: o.hand_objective_m.map(|j| HandPoint {
                power_w: o.spec.power_budget_w,
                objective_um: m_to_um(j),
            }),
        }
    }
}

/// One damper on one side of a fold (linear steady state, nominal).
#[derive(Debug, Clone, Serialize)]
pub struct FoldDamperRow {
    name: String,
    gap_mm: f64,
    k_m_n_per_m: f64,
    k_em_n_per_m: f64,
    support_orbit_um: f64,
    orbit_limit_um: f64,
    /// Exact c_eq at each forward critical speed of this side's design.
    c_eq_ns_per_m: Vec<f64>,
    baseline_damping_ns_per_m: f64,
}

/// One side of a fold: the branch's optimum at that end of the bracket.
#[derive(Debug, Clone, Serialize)]
pub struct FoldSideRow {
    objective_um: f64,
    power_w: f64,
    /// Forward critical speeds with these dampers, and their damping ratios.
    forward_critical_speeds_rpm: Vec<f64>,
    forward_damping_ratios: Vec<f64>,
    dampers: Vec<FoldDamperRow>,
    designs: Vec<DamperDesign>,
}

/// A fold of a front: below `budget_w` the optimum lies on the branch of
/// `from_um`, from it on the branch of `to_um`.
#[derive(Debug, Clone, Serialize)]
pub struct FoldRow {
    front: &'static str,
    budget_w: f64,
    bracket_w: [f64; 2],
    from_um: f64,
    to_um: f64,
    baseline_forward_critical_speeds_rpm: Vec<f64>,
    baseline_forward_damping_ratios: Vec<f64>,
    from: FoldSideRow,
    to: FoldSideRow,
}

fn forward(c: &[CriticalSpeed]) -> (Vec<f64>, Vec<f64>) {
    c.iter()
        .filter(|c| c.whirl == Whirl::Forward)
        .map(|c| (rad_s_to_rpm(c.speed_rad_s), c.damping_ratio))
        .unzip()
}

fn fold_side(b: &FoldBranch) -> FoldSideRow {
    let (speeds, zetas) = forward(&b.critical_speeds);
    FoldSideRow {
        objective_um: m_to_um(b.side.objective_m),
        power_w: b.side.power_w,
        forward_critical_speeds_rpm: speeds,
        forward_damping_ratios: zetas,
        dampers: b
            .dampers
            .iter()
            .map(|d| FoldDamperRow {
                name: d.name.clone(),
                gap_mm: d.gap_m * 1e3,
                k_m_n_per_m: d.k_m_n_per_m,
                k_em_n_per_m: d.k_em_n_per_m,
                support_orbit_um: m_to_um(d.support_orbit_m),
                orbit_limit_um: m_to_um(d.orbit_limit_m),
                c_eq_ns_per_m: d.c_eq_ns_per_m.clone(),
                baseline_damping_ns_per_m: d.baseline_damping_ns_per_m,
            })
            .collect(),
        designs: b.side.designs.clone(),
    }
}

impl From<&FoldReport> for FoldRow {
    fn from(f: &FoldReport) -> Self {
        let (speeds, zetas) = forward(&f.baseline_critical_speeds);
        FoldRow {
            front: match f.front {
                Front::Rules => "with_rules",
                Front::Free => "without_pole_zero_rules",
            },
            budget_w: f.fold.budget_w(),
            bracket_w: [f.fold.bracket_w.0, f.fold.bracket_w.1],
            from_um: m_to_um(f.fold.from.objective_m),
            to_um: m_to_um(f.fold.to.objective_m),
            baseline_forward_critical_speeds_rpm: speeds,
            baseline_forward_damping_ratios: zetas,
            from: fold_side(&f.from),
            to: fold_side(&f.to),
        }
    }
}

/// How a transient run ended.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum OutcomeRow {
    /// To its end.
    Completed,
    /// At a physical limit.
    Stopped {
        /// When (s).
        time_s: f64,
        /// At which speed (rpm).
        speed_rpm: f64,
        /// `air_gap`, `hertz` or `diverged`.
        limit: &'static str,
        /// The damper or bearing.
        element: Option<String>,
        /// What happened.
        detail: String,
    },
}

impl From<&Outcome> for OutcomeRow {
    fn from(o: &Outcome) -> Self {
        match o {
            Outcome::Completed => OutcomeRow::Completed,
            Outcome::Stopped(s) => {
                let (limit, element) = match &s.limit {
                    Limit::AirGap { damper, .. } => ("air_gap", Some(damper.clone())),
                    Limit::Hertz { bearing, .. } => ("hertz", Some(bearing.clone())),
                    Limit::Diverged { .. } => ("diverged", None),
                };
                OutcomeRow::Stopped {
                    time_s: s.time_s,
                    speed_rpm: rad_s_to_rpm(s.speed_rad_s),
                    limit,
                    element,
                    detail: s.limit.describe().0,
                }
            }
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct ConstantRow {
    /// 1x orbit major semi-axis over the last 0.2 s, largest disk: the
    /// nonlinear steady state if `steady`.
    disk_amplitude_um: f64,
    r_max_um: f64,
    disks: BTreeMap<String, DiskFigures>,
    outcome: OutcomeRow,
    /// The envelope stopped changing (1x orbit within 1 % over the last two windows).
    steady: Option<bool>,
    envelope_change: Option<f64>,
    /// Time constants of the least damped mode simulated.
    time_constants: Option<f64>,
    /// The linear harmonic response at this speed, largest disk.
    linear_um: Option<f64>,
    /// `disk_amplitude_um` of the same run from a cage angle 1 mrad
    /// further: through the clearance the settled orbit is chaotic.
    perturbed_disk_amplitude_um: Option<f64>,
    /// The difference from `linear_um`, bearing model by bearing model.
    mechanisms: Option<MechanismsRow>,
}

/// One check's steady state with the bearing model changed one step at a
/// time (same design, case, speed; largest disk's 1x orbit major semi-axis).
#[derive(Debug, Clone, Serialize)]
struct MechanismsRow {
    /// Linear harmonic solution.
    linear_harmonic_um: f64,
    /// Step 1: linear bearings (transient, reduced model).
    linear_bearings_um: f64,
    /// Step 2: Hertz contact, zero clearance (transient, reduced model).
    hertz_no_clearance_um: f64,
    /// Step 3: Hertz contact with the clearance: the check itself (full model).
    hertz_clearance_um: f64,
    /// Step 1 over the harmonic, 2 over 1, 3 over 2.
    ratios: [f64; 3],
    /// Each step's run ran to its end with a settled envelope.
    steady: [bool; 3],
    /// The step whose ratio is farthest from one.
    dominant: crate::study::mechanisms::Dominant,
    /// Where the design's nonlinear run-up check peaked, and how high.
    nonlinear_run_up_peak_rpm: Option<f64>,
    nonlinear_run_up_peak_um: Option<f64>,
    /// What each figure is.
    scenarios: BTreeMap<&'static str, &'static str>,
}

fn mechanisms_row(m: &crate::study::mechanisms::Mechanisms) -> MechanismsRow {
    let um = |i: usize| m_to_um(m.runs[i].amplitude_m);
    let keys = [
        "linear_bearings_um",
        "hertz_no_clearance_um",
        "hertz_clearance_um",
    ];
    let mut scenarios: BTreeMap<&'static str, &'static str> = keys
        .iter()
        .zip(&m.runs)
        .map(|(k, r)| (*k, r.scenario))
        .collect();
    scenarios.insert(
        "linear_harmonic_um",
        "linear (harmonic solution), linearised bearings, steady state",
    );
    scenarios.insert(
        "nonlinear_run_up_peak_um",
        "nonlinear run-up check (Hertz bearings with clearance), largest disk displacement",
    );
    MechanismsRow {
        linear_harmonic_um: m_to_um(m.linear_harmonic_m),
        linear_bearings_um: um(0),
        hertz_no_clearance_um: um(1),
        hertz_clearance_um: um(2),
        ratios: m.ratios,
        steady: [m.runs[0].steady, m.runs[1].steady, m.runs[2].steady],
        dominant: m.dominant,
        nonlinear_run_up_peak_rpm: m.run_up_peak.map(|p| p.0),
        nonlinear_run_up_peak_um: m.run_up_peak.map(|p| m_to_um(p.1)),
        scenarios,
    }
}

#[derive(Debug, Clone, Serialize)]
struct RunUpRow {
    max_disk_amplitude_um: f64,
    at_rpm: f64,
    disks: BTreeMap<String, DiskFigures>,
    outcome: OutcomeRow,
}

#[derive(Debug, Clone, Serialize)]
struct Runs<T> {
    #[serde(skip_serializing_if = "Option::is_none")]
    rpm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    run_up_rpm: Option<Option<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    case: Option<String>,
    #[serde(flatten)]
    designs: BTreeMap<&'static str, T>,
}

impl<T> Default for Runs<T> {
    fn default() -> Self {
        Runs {
            rpm: None,
            run_up_rpm: None,
            case: None,
            designs: BTreeMap::new(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
struct TransientRow {
    /// One entry per forward critical speed in the band.
    constant_speed: Vec<Runs<ConstantRow>>,
    run_up: Runs<RunUpRow>,
    dt_s: f64,
    scheme: String,
}

/// Everything summary.json holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    problem: String,
    file: String,
    assumptions: Vec<String>,
    model: ModelRow,
    natural_frequencies_at_rest: AtRestRow,
    eigenvalues: EigenvaluesRow,
    critical_speeds: Vec<CriticalRow>,
    critical_speeds_by_design: BTreeMap<&'static str, Vec<CriticalRow>>,
    stability: BTreeMap<&'static str, StabilityRow>,
    verdicts: BTreeMap<&'static str, VerdictRow>,
    plan: PlanRecord,
    provenance: Option<super::Provenance>,
    findings: Findings,
    reference_comparison: Option<ReferenceRow>,
    /// Absent for `campbell` (no unbalance sweep).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    response: BTreeMap<String, BTreeMap<&'static str, PeaksRow>>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    objective_um: BTreeMap<&'static str, f64>,
    dampers: BTreeMap<&'static str, Vec<DamperRow>>,
    optimizer: Option<OptimizerRow>,
    pareto: Option<Vec<FrontRow>>,
    pareto_without_pole_zero_rules: Option<Vec<FrontRow>>,
    pareto_hand: Option<HandPoint>,
    /// Where a front's optimum jumps between branches.
    pareto_folds: Option<Vec<FoldRow>>,
    transient: Option<TransientRow>,
    run_up: Option<super::run_up::RunUpSummary>,
    optimizer_run_up: Option<super::run_up::RunUpOptimizerRow>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robust: Option<super::robust::RobustSummary>,
}

fn hz(rad_s: &[f64]) -> Vec<f64> {
    rad_s.iter().map(|w| rad_s_to_hz(*w)).collect()
}

fn peaks_row(d: &DesignResult, case: usize) -> PeaksRow {
    let p = &d.peaks[case];
    PeaksRow {
        peak_um: m_to_um(p.peak.amplitude_m),
        peak_rpm: rad_s_to_rpm(p.peak.speed_rad_s),
        band_peak_um: m_to_um(p.band_peak.amplitude_m),
        band_peak_rpm: rad_s_to_rpm(p.band_peak.speed_rad_s),
    }
}

fn optimizer_row(o: &Optimisation) -> OptimizerRow {
    let opt = &o.optimum;
    OptimizerRow {
        termination: opt.termination,
        feasible: opt.feasible,
        iterations: opt.iterations,
        starts: opt.starts,
        starts_at_best: opt.starts_at_best,
        local_optima: opt
            .local_optima
            .iter()
            .map(|l| LocalOptimumRow {
                objective_um: m_to_um(l.objective_m),
                power_w: l.power_w,
                starts: l.starts,
            })
            .collect(),
        evaluations: opt.evaluations,
        active_constraints: opt.active_constraints.clone(),
        objective_um: opt.feasible.then(|| m_to_um(opt.objective_m)),
        power_w: opt.power_w,
        power_budget_w: o.spec.power_budget_w,
        pole_zero_rules: o.spec.pole_zero_rules,
        tie_break:
            "least total power, then least current, at the same k_m, k_EM and w_RL per damper",
        designs: opt.designs.clone(),
        seconds: "in timings.json (wall time would make summary.json differ between runs)",
        hand_design: HandStanding {
            objective_um: o.hand_objective_m.map(m_to_um),
            feasible: o.hand_violations().is_empty(),
            violated_constraints: o.hand_violations().into_iter().map(String::from).collect(),
            constraints: o
                .hand_constraints
                .iter()
                .map(|(n, v)| ConstraintRow {
                    constraint: n.clone(),
                    value: *v,
                    violated: *v > VIOLATED,
                })
                .collect(),
        },
    }
}

fn transient_row(transients: &[TransientReport]) -> Option<TransientRow> {
    let first = transients.first()?;
    let (mut constant, mut run_up): (Vec<Runs<ConstantRow>>, Runs<RunUpRow>) =
        (Vec::new(), Runs::default());
    for r in transients {
        let disks = || r.disks.clone();
        let label = r.design.label();
        match r.rpm {
            Some(rpm) => {
                let at = match constant.iter().position(|c| c.rpm == Some(rpm)) {
                    Some(i) => i,
                    None => {
                        constant.push(Runs::default());
                        constant.len() - 1
                    }
                };
                let constant = &mut constant[at];
                constant.rpm = Some(rpm);
                constant.case = Some(r.case.clone());
                let amp = r
                    .disks
                    .values()
                    .filter_map(|d| d.one_x_major_um)
                    .fold(0.0, f64::max);
                let r_max = r.disks.values().map(|d| d.r_max_um).fold(0.0, f64::max);
                constant.designs.insert(
                    label,
                    ConstantRow {
                        disk_amplitude_um: amp,
                        r_max_um: r_max,
                        disks: disks(),
                        outcome: OutcomeRow::from(&r.outcome),
                        steady: r.steady.as_ref().map(|s| s.steady),
                        envelope_change: r.steady.as_ref().map(|s| s.envelope_change),
                        time_constants: r.steady.as_ref().map(|s| s.time_constants),
                        linear_um: r.steady.as_ref().map(|s| m_to_um(s.linear_m)),
                        perturbed_disk_amplitude_um: r
                            .steady
                            .as_ref()
                            .and_then(|s| s.perturbed_m)
                            .map(m_to_um),
                        mechanisms: r.mechanisms.as_ref().map(mechanisms_row),
                    },
                );
            }
            None => {
                run_up.run_up_rpm = Some(r.run_up_rpm);
                run_up.case = Some(r.case.clone());
                let worst = r
                    .disks
                    .values()
                    .map(|d| d.max_amplitude_um)
                    .fold(0.0, f64::max);
                let at = r
                    .disks
                    .values()
                    .max_by(|a, b| a.max_amplitude_um.total_cmp(&b.max_amplitude_um))
                    .map_or(0.0, |d| d.at_rpm);
                run_up.designs.insert(
                    label,
                    RunUpRow {
                        max_disk_amplitude_um: worst,
                        at_rpm: at,
                        disks: disks(),
                        outcome: OutcomeRow::from(&r.outcome),
                    },
                );
            }
        }
    }
    Some(TransientRow {
        constant_speed: constant,
        run_up,
        dt_s: first.dt_s,
        scheme: format!(
            "{}, Hertz ball bearings, gravity, damper states",
            super::text::scheme_name(first.scheme)
        ),
    })
}

fn reference_row(study: &Study) -> Option<ReferenceRow> {
    let r = study
        .problem
        .reference
        .as_ref()
        .filter(|r| !r.forward_critical_speeds_rpm.is_empty())?;
    Some(ReferenceRow {
        source: r.source.clone(),
        forward_critical_speeds: super::reference_rows(study)
            .into_iter()
            .map(|(_, r, ours)| ReferenceSpeed {
                reference_rpm: r,
                samd_opt_rpm: ours,
                difference_percent: ours.map(|o| 100.0 * (o - r) / r),
            })
            .collect(),
    })
}

/// The designs' damper tables.
pub fn damper_rows(study: &Study) -> BTreeMap<&'static str, Vec<DamperRow>> {
    study
        .designs
        .iter()
        .filter(|d| !d.dampers.is_empty())
        .map(|d| {
            (
                d.kind.label(),
                d.damper_reports.iter().map(DamperRow::from).collect(),
            )
        })
        .collect()
}

impl Summary {
    /// The summary of `study`, from the input of `provenance`.
    pub fn new(study: &Study, provenance: Option<&super::Provenance>) -> Self {
        let p = &study.problem;
        let b = &study.built;
        let by_design = |f: &dyn Fn(&DesignResult) -> _| {
            study
                .designs
                .iter()
                .map(|d| (d.kind.label(), f(d)))
                .collect()
        };
        let critical = |d: &DesignResult| {
            d.critical_speeds
                .iter()
                .map(CriticalRow::from)
                .collect::<Vec<_>>()
        };
        Summary {
            problem: p.name.clone(),
            file: p.file.clone(),
            assumptions: super::assumptions(study),
            model: ModelRow {
                dofs: study.model.dofs,
                elements: study.model.elements,
                mesh_refine: p.refine,
                total_mass_kg: study.model.total_mass_kg,
                bearing_linear_stiffness_n_per_m: b
                    .bearing_stiffness
                    .iter()
                    .map(|s| s.used_n_per_m)
                    .collect(),
                bearings: b.bearing_stiffness.clone(),
            },
            natural_frequencies_at_rest: AtRestRow {
                undamped_hz: hz(&study.at_rest.undamped_rad_s),
                damped_hz: hz(&study.at_rest.damped_rad_s),
                damping_ratios: study.at_rest.damping_ratios.clone(),
                log_decrements: study.at_rest.log_decrements.clone(),
            },
            eigenvalues: EigenvaluesRow {
                range_hz: MODAL_CUTOFF_HZ,
                at_rest: study.at_rest.accuracy.clone(),
                campbell: study
                    .designs
                    .iter()
                    .map(|d| (d.kind.label(), d.campbell.accuracy.clone()))
                    .collect(),
            },
            critical_speeds: critical(&study.designs[0]),
            critical_speeds_by_design: by_design(&|d| critical(d)),
            stability: study
                .designs
                .iter()
                .map(|d| {
                    (
                        d.kind.label(),
                        StabilityRow {
                            stable: d.campbell.onset_rad_s.is_none(),
                            onset_rpm: d.campbell.onset_rad_s.map(rad_s_to_rpm),
                            max_real_part_per_s: d.campbell.max_real_part,
                        },
                    )
                })
                .collect(),
            verdicts: study
                .designs
                .iter()
                .map(|d| (d.kind.label(), VerdictRow::from(&d.verdict)))
                .collect(),
            plan: study.plan.clone(),
            provenance: provenance.cloned(),
            findings: study.findings.clone(),
            reference_comparison: reference_row(study),
            response: p
                .cases
                .iter()
                .enumerate()
                .filter(|_| study.plan.ran.sweeps())
                .map(|(k, case)| {
                    (
                        case.name.clone(),
                        study
                            .designs
                            .iter()
                            .map(|d| (d.kind.label(), peaks_row(d, k)))
                            .collect(),
                    )
                })
                .collect(),
            objective_um: study
                .designs
                .iter()
                .filter(|d| !d.peaks.is_empty())
                .map(|d| (d.kind.label(), m_to_um(d.objective_m())))
                .collect(),
            dampers: damper_rows(study),
            optimizer: study.optimisation.as_ref().map(optimizer_row),
            pareto: study
                .optimisation
                .as_ref()
                .map(|o| Fronts::from(o).with_rules),
            pareto_without_pole_zero_rules: study
                .optimisation
                .as_ref()
                .map(|o| Fronts::from(o).without_pole_zero_rules),
            pareto_hand: study
                .optimisation
                .as_ref()
                .and_then(|o| Fronts::from(o).hand),
            pareto_folds: study
                .optimisation
                .as_ref()
                .filter(|o| !o.pareto.is_empty())
                .map(|o| o.folds.iter().map(FoldRow::from).collect()),
            transient: transient_row(&study.transients),
            run_up: super::run_up::summary(study),
            optimizer_run_up: super::run_up::optimizer_row(study),
            robust: super::robust::summary(study),
        }
    }
}

/// `value` as pretty JSON with sorted keys and a final newline.
pub fn to_json<T: Serialize>(value: &T) -> String {
    let v = serde_json::to_value(value).expect("plain data");
    serde_json::to_string_pretty(&v).expect("plain data") + "\n"
}
