//! The linear analyses of one damper configuration: Campbell diagram,
//! critical speeds, stability verdict, unbalance sweep and peaks, and the
//! damper tables (derived quantities, exact c_eq at named speeds, the
//! paper's procedure).

use super::{DesignKind, DesignResult, ResponsePeaks, Verdict};
use crate::analysis::campbell::{campbell, critical_speeds, CampbellSettings, CriticalSpeed};
use crate::analysis::unbalance::{peak, sweep, ResponsePoint, Sweep};
use crate::analysis::LinearSystem;
use crate::damper::{
    DamperDesign, DamperProperties, FittedDamper, Impedance, PaperDesign, PaperProcedure,
};
use crate::error::AnalysisError;
use crate::input::Problem;
use crate::model::Point;
use crate::units::{rad_s_to_rpm, rpm_to_rad_s};
use serde::Serialize;

/// Exact equivalent damping at one named speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CEq {
    /// The speed (rpm, as it is named in the tables).
    pub speed_rpm: f64,
    /// `Im Z(i w) / w` there (N s/m).
    pub c_eq_ns_per_m: f64,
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
    /// Speeds between which its voltage is on (rad/s).
    pub window_rad_s: (f64, f64),
    /// Derived quantities.
    pub properties: DamperProperties,
    /// Exact c_eq at the band edges and the baseline's critical speeds.
    pub c_eq: Vec<CEq>,
    /// The paper's procedure (section 3.2) for the damping ratio the design
    /// was made for, if the file gives one.
    pub paper: Option<PaperDesign>,
}

/// Response points: every input node, then every support mass.
pub fn response_points(
    problem: &Problem,
    input_nodes: &[usize],
) -> (Vec<ResponsePoint>, Vec<usize>) {
    let mut pts: Vec<ResponsePoint> = input_nodes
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

/// Speeds (rpm) at which c_eq is reported: band edges and the baseline's
/// critical speeds.
pub fn c_eq_speeds_rpm(problem: &Problem, baseline: &[CriticalSpeed]) -> Vec<f64> {
    let mut v = vec![
        rad_s_to_rpm(problem.band_rad_s.0),
        rad_s_to_rpm(problem.band_rad_s.1),
    ];
    v.extend(baseline.iter().map(|c| c.speed_rpm()));
    v
}

/// What each of [`c_eq_speeds_rpm`] is, in the same order.
pub fn c_eq_speed_labels(baseline: &[CriticalSpeed]) -> Vec<String> {
    let mut v = vec!["band start".to_string(), "band end".to_string()];
    v.extend(
        baseline
            .iter()
            .map(|c| format!("baseline critical speed, {} whirl", c.whirl.as_str())),
    );
    v
}

/// The damper tables of a configuration, c_eq at `speeds_rpm`; with
/// `paper`, the paper's procedure for the damping ratio the file's hand
/// design was made for.
pub fn damper_reports(
    problem: &Problem,
    dampers: &[FittedDamper],
    speeds_rpm: &[f64],
    paper: bool,
) -> Vec<DamperReport> {
    dampers
        .iter()
        .map(|d| {
            let node = problem
                .bearings
                .iter()
                .find(|b| b.support == Some(d.site.support))
                .map_or(0, |b| b.node + 1);
            let z = Impedance::of(&d.design, &d.site.geometry);
            let properties = d.design.properties(&d.site.geometry);
            let spec = problem.dampers.iter().find(|s| s.site.name == d.site.name);
            let support = &problem.supports[d.site.support];
            DamperReport {
                name: d.site.name.clone(),
                support: support.name.clone(),
                node,
                design: d.design,
                window_rad_s: d.site.window_rad_s,
                properties,
                c_eq: speeds_rpm
                    .iter()
                    .map(|&rpm| CEq {
                        speed_rpm: rpm,
                        c_eq_ns_per_m: z.c_eq_ns_per_m(rpm_to_rad_s(rpm)),
                    })
                    .collect(),
                paper: spec
                    .and_then(|s| s.hand_damping_ratio)
                    .filter(|_| paper)
                    .map(|z| {
                        PaperProcedure {
                            damping_ratio: z,
                            support_mass_kg: support.mass_kg,
                            support_stiffness_n_per_m: support.stiffness_n_per_m,
                            pole_rad_s: properties.w_rl_rad_s,
                            zero_rad_s: properties.w_z_rad_s,
                            gap_m: d.design.gap_m,
                            voltage_v: d.design.v_volt,
                        }
                        .solve()
                    }),
            }
        })
        .collect()
}

/// The verdict on a configuration: a damper with no static stiffness, an
/// eigenvalue that grows within the Campbell range, or stable.
fn verdict(dampers: &[FittedDamper], c: &crate::analysis::campbell::Campbell) -> Verdict {
    for d in dampers {
        let p = d.design.properties(&d.site.geometry);
        if !(p.k_eq_n_per_m > 0.0) {
            return Verdict::NonPositiveStaticStiffness {
                damper: d.site.name.clone(),
                k_eq_n_per_m: p.k_eq_n_per_m,
            };
        }
    }
    match c.onset_rad_s {
        Some(onset) => Verdict::Unstable {
            onset_rad_s: onset,
            max_real_part_per_s: c.max_real_part,
        },
        None => Verdict::Stable,
    }
}

/// The harmonic half of a configuration's analyses: the unbalance sweep
/// over the response grid and each case's peaks (over the grid and in the
/// band). It needs no modal basis: `sys` may be
/// [`LinearSystem::harmonic_only`].
pub fn harmonic_part(
    problem: &Problem,
    sys: &LinearSystem,
    points: &[ResponsePoint],
    disk_points: &[usize],
) -> Result<(Sweep, Vec<ResponsePeaks>), AnalysisError> {
    let resp_speeds = problem.analysis.response.speeds();
    let sw = sweep(sys, &problem.cases, points, &resp_speeds)?;
    let (lo, hi) = (
        resp_speeds[0],
        *resp_speeds.last().expect("grid has points"),
    );
    let peaks = (0..problem.cases.len())
        .map(|k| {
            Ok(ResponsePeaks {
                peak: peak(sys, &problem.cases, &sw, k, disk_points, lo, hi)?,
                band_peak: peak(
                    sys,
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
    Ok((sw, peaks))
}

/// Analyse one damper configuration; without `sweeps`, its modal
/// analyses only (no unbalance sweep, no peaks).
pub fn analyse_design(
    problem: &Problem,
    base: &LinearSystem,
    kind: DesignKind,
    dampers: Vec<FittedDamper>,
    points: &[ResponsePoint],
    disk_points: &[usize],
    sweeps: bool,
) -> Result<DesignResult, AnalysisError> {
    let harmonic = if sweeps {
        let sys = base.with_dampers(dampers.clone());
        Some(harmonic_part(problem, &sys, points, disk_points)?)
    } else {
        None
    };
    analyse_modes(problem, base, kind, dampers, points, harmonic)
}

/// [`analyse_design`] with its harmonic half ([`harmonic_part`]) already
/// solved, or `None` for the modal analyses only.
pub fn analyse_modes(
    problem: &Problem,
    base: &LinearSystem,
    kind: DesignKind,
    dampers: Vec<FittedDamper>,
    points: &[ResponsePoint],
    harmonic: Option<(Sweep, Vec<ResponsePeaks>)>,
) -> Result<DesignResult, AnalysisError> {
    let sys = base.with_dampers(dampers.clone());
    let speeds = problem.analysis.campbell.speeds();
    let c = campbell(
        &sys,
        &speeds,
        CampbellSettings {
            branches: problem.analysis.branches,
        },
    )?;
    let crit = critical_speeds(&sys, &c, 0.01)?;
    let (sweep, peaks) = harmonic.unwrap_or_else(|| {
        let empty = Sweep {
            speeds_rad_s: Vec::new(),
            points: points.to_vec(),
            amplitudes: vec![Vec::new(); problem.cases.len()],
        };
        (empty, Vec::new())
    });
    Ok(DesignResult {
        kind,
        verdict: verdict(&dampers, &c),
        dampers,
        campbell: c,
        critical_speeds: crit,
        sweep,
        peaks,
        damper_reports: Vec::new(),
    })
}

/// Each design's damper reports (c_eq at the baseline's critical speeds).
pub fn attach_damper_reports(
    problem: &Problem,
    designs: &mut [DesignResult],
    c_eq_speeds_rpm: &[f64],
) {
    for d in designs {
        d.damper_reports = damper_reports(
            problem,
            &d.dampers,
            c_eq_speeds_rpm,
            d.kind == DesignKind::Hand,
        );
    }
}
