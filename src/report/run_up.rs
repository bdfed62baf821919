//! The run-up study in summary.json (rpm, um at this edge): the profile,
//! every design on both measures (the steady-state peak and the run-up
//! peak) with the scenario of each, the run-up optimiser, the rate study.

use crate::study::run_up::{Origin, RunUpDesign, RunUpMeasure, RunUpOptimum, StepCheck};
use crate::study::{Study, Termination};
use crate::units::{m_to_um, rad_s_to_rpm};
use serde::Serialize;
use std::collections::BTreeMap;

/// The profile as run.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileRow {
    from_rpm: f64,
    to_rpm: f64,
    rate_rpm_per_s: f64,
    duration_s: f64,
    cases: Vec<String>,
    cage_start_deg: Vec<f64>,
    full_dofs: usize,
    reduced_coordinates: usize,
    reduction_cutoff_hz: f64,
}

/// One design on the run-up.
#[derive(Debug, Clone, Serialize)]
pub struct RunUpDesignRow {
    /// Largest distance of a disk centre from its static position during
    /// the profile, full model, mean over the cage start angles.
    max_disk_amplitude_um: f64,
    /// The largest over the cage start angles (the worst case of that scatter).
    max_disk_amplitude_worst_um: f64,
    /// Smallest and largest over the cage start angles.
    spread_um: [f64; 2],
    /// Per cage start angle.
    per_cage_start_um: Vec<f64>,
    at_rpm: f64,
    case: String,
    disk: String,
    /// Per damper, the largest distance of its support from its static position.
    max_support_orbit_um: BTreeMap<String, f64>,
    /// Per damper, the air-gap limit eta G of that orbit.
    support_orbit_limit_um: BTreeMap<String, f64>,
    /// Every support orbit inside its limit (full model, every cage angle and case).
    support_orbits_within_limits: bool,
    /// Electrical energy per run-up, all dampers, both axes.
    energy_j: f64,
    /// The same figure from the reduced model the optimiser uses.
    predicted_um: f64,
    /// (predicted - full) / full.
    predicted_error_percent: f64,
    window_rpm: Vec<[f64; 2]>,
    /// The steady-state measure beside it: the linear harmonic band peak.
    steady_peak_um: Option<f64>,
    stopped: bool,
}

/// The run-up study.
#[derive(Debug, Clone, Serialize)]
pub struct RunUpSummary {
    profile: ProfileRow,
    scenario: &'static str,
    /// The full model's time step checked by halving it.
    step_check: StepCheckRow,
    designs: BTreeMap<&'static str, RunUpDesignRow>,
    /// Per design, the run-up peak against the rate (reduced model, cage angle 0).
    rates: BTreeMap<&'static str, Vec<RatePointRow>>,
}

/// One point of the rate study.
#[derive(Debug, Clone, Serialize)]
pub struct RatePointRow {
    rate_rpm_per_s: f64,
    max_disk_amplitude_um: f64,
}

/// The run-up optimiser.
#[derive(Debug, Clone, Serialize)]
pub struct RunUpOptimizerRow {
    termination: Termination,
    iterations: usize,
    evaluations: usize,
    starts: usize,
    active_constraints: Vec<String>,
    feasible: bool,
    /// Its own objective: the reduced model from cage angle 0.
    objective_um: f64,
    model: &'static str,
    /// The end point and the start on the full model; the optimum is the
    /// better feasible one.
    candidates: Vec<CandidateRow>,
    /// Which one: `end_point` or `start`.
    chosen: Origin,
}

/// A candidate of the run-up optimum on the full model.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateRow {
    origin: Origin,
    /// Nonlinear run-up, full model, nominal rotor: mean over the cage
    /// start angles of the largest disk excursion.
    max_disk_amplitude_um: f64,
    spread_um: [f64; 2],
    feasible: bool,
}

fn design_row(study: &Study, d: &RunUpDesign) -> RunUpDesignRow {
    let full: &RunUpMeasure = &d.full;
    let names: Vec<String> = study
        .problem
        .dampers
        .iter()
        .map(|x| x.site.name.clone())
        .collect();
    RunUpDesignRow {
        max_disk_amplitude_um: m_to_um(full.mean_m),
        max_disk_amplitude_worst_um: m_to_um(full.range_m.1),
        spread_um: [m_to_um(full.range_m.0), m_to_um(full.range_m.1)],
        per_cage_start_um: full.per_start_m.iter().map(|&v| m_to_um(v)).collect(),
        at_rpm: rad_s_to_rpm(full.at_rad_s),
        case: full.case.clone(),
        disk: full.disk.clone(),
        max_support_orbit_um: names
            .iter()
            .zip(&full.support_max_m)
            .map(|(n, &v)| (n.clone(), m_to_um(v)))
            .collect(),
        support_orbit_limit_um: names
            .iter()
            .zip(&d.support_limits_m)
            .filter_map(|(n, l)| l.map(|l| (n.clone(), m_to_um(l))))
            .collect(),
        support_orbits_within_limits: d.orbits_within_limits,
        energy_j: d.energy_j,
        predicted_um: m_to_um(d.predicted.mean_m),
        predicted_error_percent: 100.0 * (d.predicted.mean_m - full.mean_m) / full.mean_m,
        window_rpm: d
            .windows_rad_s
            .iter()
            .map(|w| [rad_s_to_rpm(w.0), rad_s_to_rpm(w.1)])
            .collect(),
        steady_peak_um: study.design(d.kind).map(|x| m_to_um(x.objective_m())),
        stopped: full.stopped,
    }
}

/// `run_up` of summary.json.
pub fn summary(study: &Study) -> Option<RunUpSummary> {
    let r = study.run_up.as_ref()?;
    let p = &r.profile;
    Some(RunUpSummary {
        profile: ProfileRow {
            from_rpm: rad_s_to_rpm(p.from_rad_s),
            to_rpm: rad_s_to_rpm(p.to_rad_s),
            rate_rpm_per_s: rad_s_to_rpm(p.rate_rad_s2),
            duration_s: p.duration_s,
            cases: p.cases.clone(),
            cage_start_deg: p.cage_starts_rad.iter().map(|a| a.to_degrees()).collect(),
            full_dofs: p.full_dofs,
            reduced_coordinates: p.reduced_coordinates,
            reduction_cutoff_hz: p.reduction_cutoff_hz,
        },
        scenario: "run-up, nonlinear transient (Hertz ball bearings with clearance, gravity, damper states and windows), full FE model, mean over the cage start angles",
        step_check: StepCheckRow {
            scenario: "nonlinear run-up, full model, nominal rotor, the baseline from cage angle 0, largest over the cases, at dt_s and at dt_s / 2",
            dt_s: r.step_check.dt_s,
            max_disk_amplitude_um: m_to_um(r.step_check.peak_m),
            half_step_max_disk_amplitude_um: m_to_um(r.step_check.half_step_peak_m),
            change_percent: 100.0 * r.step_check.change,
            tolerance_percent: 100.0 * r.step_check.tolerance,
            converged: r.step_check.converged,
        },
        designs: r
            .designs
            .iter()
            .map(|d| (d.kind.label(), design_row(study, d)))
            .collect(),
        rates: r
            .rates
            .iter()
            .map(|c| {
                (
                    c.kind.label(),
                    c.points
                        .iter()
                        .map(|&(rate, peak)| RatePointRow {
                            rate_rpm_per_s: rad_s_to_rpm(rate),
                            max_disk_amplitude_um: m_to_um(peak),
                        })
                        .collect(),
                )
            })
            .collect(),
    })
}

/// `optimizer_run_up` of summary.json.
pub fn optimizer_row(study: &Study) -> Option<RunUpOptimizerRow> {
    let o = study.run_up.as_ref()?.optimum.as_ref()?;
    Some(RunUpOptimizerRow {
        termination: o.termination,
        iterations: o.iterations,
        evaluations: o.evaluations,
        starts: o.starts,
        active_constraints: o.active_constraints.clone(),
        feasible: o.feasible,
        objective_um: m_to_um(o.objective_m),
        model: "reduced (Craig-Bampton) model, cage angle 0; its end point and its start re-run on the full model (candidates), the better feasible one reported in run_up.designs.optimized_run_up",
        candidates: o
            .candidates
            .iter()
            .map(|c| CandidateRow {
                origin: c.origin,
                max_disk_amplitude_um: m_to_um(c.full.mean_m),
                spread_um: [m_to_um(c.full.range_m.0), m_to_um(c.full.range_m.1)],
                feasible: c.feasible,
            })
            .collect(),
        chosen: o.chosen,
    })
}

/// How the run-up optimum was chosen between the optimiser's end point and
/// its start on the full model, as a sentence (empty where they are one).
pub fn choice(o: &RunUpOptimum, starts: usize) -> String {
    let [end, start] =
        [Origin::EndPoint, Origin::Start].map(|w| o.candidates.iter().find(|c| c.origin == w));
    let (Some(end), Some(start)) = (end, start) else {
        return end.map_or(String::new(), |e| {
            format!(
                "It took no step from its start (the steady optimum, or the hand design without one): the run-up optimum is that design, {:.1} um [{:.1}, {:.1}] on the full model (nonlinear run-up, nominal rotor, mean over {starts} cage start angles [spread]).",
                m_to_um(e.full.mean_m),
                m_to_um(e.full.range_m.0),
                m_to_um(e.full.range_m.1)
            )
        });
    };
    let figure = |c: &crate::study::run_up::Candidate| {
        format!(
            "{:.1} um [{:.1}, {:.1}]{}",
            m_to_um(c.full.mean_m),
            m_to_um(c.full.range_m.0),
            m_to_um(c.full.range_m.1),
            if c.feasible { "" } else { ", infeasible" }
        )
    };
    let verdict = match o.chosen {
        Origin::EndPoint => "the end point is the run-up optimum".to_string(),
        Origin::Start => "the gain the optimiser found on the reduced model from one cage angle does not hold on the full model, so its start is kept as the run-up optimum".to_string(),
    };
    format!(
        "On the full model (nonlinear run-up, nominal rotor, mean over {starts} cage start angles [spread]) its end point reads {} against its start's {}: {verdict}.",
        figure(end),
        figure(start)
    )
}

/// The full model's step check as a sentence.
pub fn step_sentence(c: &StepCheck) -> String {
    let head = format!(
        "Time step: the full model's run-up peak (nonlinear run-up, nominal rotor, the baseline from cage angle 0, largest over the cases) reads {:.1} um at {:.1e} s and {:.1} um at half that step, {:+.1} %",
        m_to_um(c.peak_m),
        c.dt_s,
        m_to_um(c.half_step_peak_m),
        100.0 * c.change
    );
    if c.converged {
        format!(
            "{head}, inside the {:.1} % a chaotic run-up moves under any perturbation: converged in its step."
        , 100.0 * c.tolerance)
    } else {
        format!(
            "{head}, beyond the {:.1} % a chaotic run-up moves under any perturbation: the run-up figures are NOT converged in the step and carry an error of that size; set [run_up] dt_s to {:.1e} s or less and run again.",
            100.0 * c.tolerance,
            0.25 * c.dt_s
        )
    }
}

/// `run_up.step_check` of summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct StepCheckRow {
    scenario: &'static str,
    dt_s: f64,
    max_disk_amplitude_um: f64,
    half_step_max_disk_amplitude_um: f64,
    change_percent: f64,
    tolerance_percent: f64,
    converged: bool,
}

/// The run-up in `run`'s text: the cross table of every design on both
/// measures, each with its scenario.
pub fn text(study: &Study) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let Some(r) = &study.run_up else {
        return s;
    };
    let p = &r.profile;
    let _ = writeln!(
        s,
        "run-up {:.0} -> {:.0} rpm at {:.0} rpm/s ({:.1} s), cases {}; nonlinear transient, full model ({} DOFs), mean over {} cage start angles [spread]; predicted: reduced model ({} coordinates)",
        rad_s_to_rpm(p.from_rad_s),
        rad_s_to_rpm(p.to_rad_s),
        rad_s_to_rpm(p.rate_rad_s2),
        p.duration_s,
        p.cases.join(", "),
        p.full_dofs,
        p.cage_starts_rad.len(),
        p.reduced_coordinates
    );
    let _ = writeln!(
        s,
        "  {:<18} {:>16} {:>22} {:>12} {:>12}",
        "design", "steady peak um", "run-up peak um", "predicted", "energy J"
    );
    for d in &r.designs {
        let steady = study.design(d.kind).map_or("-".to_string(), |x| {
            format!("{:.1}", m_to_um(x.objective_m()))
        });
        let _ = writeln!(
            s,
            "  {:<18} {:>16} {:>9.1} [{:.1}, {:.1}] {:>12.1} {:>12.3}",
            d.kind.label(),
            steady,
            m_to_um(d.full.mean_m),
            m_to_um(d.full.range_m.0),
            m_to_um(d.full.range_m.1),
            m_to_um(d.predicted.mean_m),
            d.energy_j
        );
    }
    if let Some(o) = &r.optimum {
        let _ = writeln!(
            s,
            "  run-up optimiser: {:?}, feasible {}, {} iterations, {} evaluations; windows {}",
            o.termination,
            o.feasible,
            o.iterations,
            o.evaluations,
            o.windows_rad_s
                .iter()
                .map(|w| format!("{:.0}-{:.0} rpm", rad_s_to_rpm(w.0), rad_s_to_rpm(w.1)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let c = choice(o, p.cage_starts_rad.len());
        if !c.is_empty() {
            let _ = writeln!(s, "  {c}");
        }
    }
    let _ = writeln!(s, "  {}", step_sentence(&r.step_check));
    s
}

/// One design's row of run_up.csv.
struct DesignCsv<'a>(&'a Study, &'a RunUpDesign);

impl super::table::Row for DesignCsv<'_> {
    fn cells(&self) -> Vec<String> {
        let (study, d) = (self.0, self.1);
        let steady = study.design(d.kind).map_or(String::new(), |x| {
            format!("{:.4}", m_to_um(x.objective_m()))
        });
        let windows = d
            .windows_rad_s
            .iter()
            .map(|w| format!("{:.1}-{:.1}", rad_s_to_rpm(w.0), rad_s_to_rpm(w.1)))
            .collect::<Vec<_>>()
            .join(" ");
        vec![
            d.kind.label().to_string(),
            steady,
            format!("{:.4}", m_to_um(d.full.mean_m)),
            format!("{:.4}", m_to_um(d.full.range_m.0)),
            format!("{:.4}", m_to_um(d.full.range_m.1)),
            format!("{:.4}", m_to_um(d.predicted.mean_m)),
            format!("{:.1}", rad_s_to_rpm(d.full.at_rad_s)),
            d.full.case.clone(),
            d.full.disk.clone(),
            format!("{:.6}", d.energy_j),
            windows,
            d.full.stopped.to_string(),
        ]
    }
}

/// run_up.csv: every design on the run-up measure beside its steady peak.
pub fn design_table(study: &Study) -> Option<super::table::Table> {
    let r = study.run_up.as_ref()?;
    Some(super::table::Table::new(
        [
            "design",
            "steady_band_peak_um",
            "run_up_peak_mean_um",
            "run_up_peak_min_um",
            "run_up_peak_max_um",
            "run_up_peak_reduced_model_um",
            "at_rpm",
            "case",
            "disk",
            "energy_per_run_up_j",
            "windows_rpm",
            "stopped_at_a_limit",
        ]
        .map(String::from)
        .to_vec(),
        r.designs.iter().map(|d| DesignCsv(study, d)),
    ))
}

struct RateCsv(f64, Vec<f64>);

impl super::table::Row for RateCsv {
    fn cells(&self) -> Vec<String> {
        std::iter::once(format!("{:.1}", rad_s_to_rpm(self.0)))
            .chain(self.1.iter().map(|&v| format!("{:.4}", m_to_um(v))))
            .collect()
    }
}

/// run_up_rates.csv: the run-up peak against the rate, a column per design.
pub fn rate_table(study: &Study) -> Option<super::table::Table> {
    let r = study.run_up.as_ref()?;
    let first = r.rates.first()?;
    let header = std::iter::once("rate_rpm_per_s".to_string())
        .chain(
            r.rates
                .iter()
                .map(|c| format!("{}_peak_um", c.kind.label())),
        )
        .collect();
    let rows = (0..first.points.len()).map(|k| {
        RateCsv(
            first.points[k].0,
            r.rates.iter().map(|c| c.points[k].1).collect(),
        )
    });
    Some(super::table::Table::new(header, rows))
}

/// The run-up section of report.html: the scenario, the table of every
/// design on both measures, whether the differences stand above the
/// scatter, and the optimiser's outcome.
pub fn html(s: &mut String, study: &Study) {
    use super::html::esc;
    use std::fmt::Write as _;
    let Some(r) = &study.run_up else {
        return;
    };
    let p = &r.profile;
    let _ = write!(
        s,
        "<h2>Run-up</h2><p>Scenario: a run-up from {:.0} to {:.0} rpm at {:.0} rpm/s ({:.1} s), cases {}; nonlinear transient (Hertz ball bearings with clearance, gravity, the dampers' electromagnet states, their semi-active windows), full FE model ({} DOFs). The shaft rattles in the bearing clearance, so the peak depends on details no design controls: each design is run from {} cage start angles over one ball pitch, and its run-up peak is their mean, with the smallest and largest beside it. The optimiser judges designs on a Craig-Bampton model of the same rotor ({} coordinates, fixed-interface modes below {:.0} Hz); its figure is the 'reduced model' column.</p>",
        rad_s_to_rpm(p.from_rad_s),
        rad_s_to_rpm(p.to_rad_s),
        rad_s_to_rpm(p.rate_rad_s2),
        p.duration_s,
        esc(&p.cases.join(", ")),
        p.full_dofs,
        p.cage_starts_rad.len(),
        p.reduced_coordinates,
        p.reduction_cutoff_hz
    );
    let rows: Vec<Vec<String>> = r
        .designs
        .iter()
        .map(|d| {
            let steady = study
                .design(d.kind)
                .map_or("-".into(), |x| format!("{:.1}", m_to_um(x.objective_m())));
            vec![
                d.kind.to_string(),
                steady,
                format!(
                    "{:.1} [{:.1}, {:.1}]",
                    m_to_um(d.full.mean_m),
                    m_to_um(d.full.range_m.0),
                    m_to_um(d.full.range_m.1)
                ),
                format!("{:.1}", m_to_um(d.predicted.mean_m)),
                format!(
                    "{:.0} rpm, {}, {}",
                    rad_s_to_rpm(d.full.at_rad_s),
                    esc(&d.full.case),
                    esc(&d.full.disk)
                ),
                format!("{:.3}", d.energy_j),
                d.windows_rad_s
                    .iter()
                    .map(|w| format!("{:.0}-{:.0}", rad_s_to_rpm(w.0), rad_s_to_rpm(w.1)))
                    .collect::<Vec<_>>()
                    .join(", "),
                if d.beyond_scatter {
                    "yes".into()
                } else {
                    "no".into()
                },
            ]
        })
        .collect();
    super::html::table_html(
        s,
        &[
            "design",
            "steady band peak (um; linear, nominal)",
            "run-up peak (um; nonlinear, mean [range] over cage angles)",
            "reduced model (um)",
            "where",
            "energy per run-up (J)",
            "windows (rpm)",
            "differs from the baseline beyond the scatter",
            "support orbits against eta G (um; full model, worst)",
        ],
        &rows,
    );
    if r.designs.iter().skip(1).all(|d| !d.beyond_scatter) {
        s.push_str("<p>No design's run-up peak differs from the baseline's by more than the scatter over the cage start angles: at this power budget the dampers cannot be told apart from the baseline in a run-up. The steady-state figures, where the response builds up for many time constants, are where the dampers act.</p>");
    }
    if let Some(o) = &r.optimum {
        let _ = write!(
            s,
            "<p>Run-up optimiser: {:?} after {} iterations ({} evaluations, each a run per case and difference), {}; active: {}.</p>",
            o.termination,
            o.iterations,
            o.evaluations,
            if o.feasible { "feasible" } else { "infeasible: no design is reported" },
            esc(&o.active_constraints.join(", "))
        );
        let c = choice(o, r.profile.cage_starts_rad.len());
        if !c.is_empty() {
            let _ = write!(s, "<p>{}</p>", esc(&c));
        }
    }
    let _ = write!(s, "<p>{}</p>", esc(&step_sentence(&r.step_check)));
}
