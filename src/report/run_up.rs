//! The run-up study in summary.json (rpm, um at this edge): the profile,
//! every design on both measures (the steady-state peak and the run-up
//! peak) with the scenario of each, the run-up optimiser, the rate study.

use crate::study::run_up::{RunUpDesign, RunUpMeasure};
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
        model: "reduced (Craig-Bampton) model, cage angle 0; the design is re-run on the full model in run_up.designs.optimized_run_up",
    })
}

/// The run-up in `run`'s text: the cross table of every design on both
/// measures, each with its scenario, and the constant-speed checks beside
/// the linear values.
pub fn text(study: &Study) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    for r in &study.transients {
        if let (Some(rpm), Some(c)) = (r.rpm, &r.steady) {
            let amp = r
                .disks
                .values()
                .filter_map(|d| d.one_x_major_um)
                .fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "{} at {:.0} rpm ({}), nonlinear transient {:.1} time constants: 1x {:.1} um {} against linear steady state {:.1} um ({:+.1} %)",
                r.design,
                rpm,
                r.case,
                c.time_constants,
                amp,
                if c.steady {
                    "(steady)".to_string()
                } else {
                    format!("(NOT steady: the 1x envelope still moves {:.1} % between its last windows)", 100.0 * c.envelope_change)
                },
                m_to_um(c.linear_m),
                100.0 * (amp - m_to_um(c.linear_m)) / m_to_um(c.linear_m)
            );
        }
    }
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
    }
    s
}
