//! The report: it formats the study's results, and computes nothing.
//! summary.json ([`summary`]), the CSV tables ([`table`]), the charts and
//! report.html, and the terminal texts. Every file is written whole or not
//! at all ([`crate::files`]).

pub mod charts;
mod glyphs;
pub mod html;
pub mod output;
mod pieces;
pub mod robust;
pub mod run_up;
pub mod sections;
pub mod summary;
pub mod table;
pub mod text;
pub mod verdict;

use crate::damper::DamperDesign;
use crate::files::{write_atomic, Batch};
use crate::study::{DesignKind, DesignResult, Optimisation, ParetoPoint, Study, TransientReport};
use crate::units::{m_to_mm, m_to_um, rad_s_to_hz, rad_s_to_rpm};
use serde::Serialize;
use std::path::{Path, PathBuf};
use summary::{to_json, OutcomeRow, Summary};
use table::{Row, Table};

/// The problem's reference figures (`[reference]`) beside ours:
/// `(label, published rpm, samd-opt rpm)` per forward critical speed.
pub fn reference_rows(study: &Study) -> Vec<(String, f64, Option<f64>)> {
    let forward: Vec<f64> = study.designs[0]
        .critical_speeds
        .iter()
        .filter(|c| c.whirl == crate::study::Whirl::Forward)
        .map(|c| c.speed_rpm())
        .collect();
    study
        .problem
        .reference
        .iter()
        .flat_map(|r| r.forward_critical_speeds_rpm.iter().copied())
        .enumerate()
        .map(|(i, r)| {
            (
                format!("forward critical speed {}", i + 1),
                r,
                forward.get(i).copied(),
            )
        })
        .collect()
}

/// What the results assume: the problem's stated assumptions, and how ball
/// bearings enter the linear analyses when there are any.
pub fn assumptions(study: &Study) -> Vec<String> {
    let mut out: Vec<String> = study
        .problem
        .reference
        .iter()
        .flat_map(|r| r.assumptions.iter().cloned())
        .collect();
    if study.problem.bearings.iter().any(|b| b.ball.is_some()) {
        out.push("Bearing linearisation: ball bearings enter the linear analyses as isotropic springs equal to the vertical Hertz tangent stiffness at the static equilibrium under gravity, ball 1 at the bottom.".into());
    }
    out
}

/// samd-opt's version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git commit samd-opt was built from ("unknown" without git; "-dirty"
/// when its sources differed from it).
pub const COMMIT: &str = env!("SAMD_OPT_COMMIT");

/// Where results come from: samd-opt's version and commit, the input file
/// and the SHA-256 of its bytes (`sha256sum FILE` prints the same).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// samd-opt's version.
    pub samd_opt_version: &'static str,
    /// Its commit.
    pub samd_opt_commit: &'static str,
    /// The input file as given.
    pub input_file: String,
    /// SHA-256 of its bytes, hex.
    pub input_sha256: String,
}

impl Provenance {
    /// The provenance of results from `file`, whose bytes are `bytes`.
    pub fn of(file: &str, bytes: &[u8]) -> Self {
        use sha2::Digest as _;
        let hash = sha2::Sha256::digest(bytes);
        Provenance {
            samd_opt_version: VERSION,
            samd_opt_commit: COMMIT,
            input_file: file.to_string(),
            input_sha256: hash.iter().map(|b| format!("{b:02x}")).collect(),
        }
    }
}

/// The summary, without provenance (for callers of the library).
pub fn summary(study: &Study) -> Summary {
    Summary::new(study, None)
}

/// transient.json of one run (the `transient` command). No wall time:
/// the same run gives the same bytes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TransientJson<'a> {
    rpm: Option<f64>,
    run_up_rpm: Option<[f64; 2]>,
    duration_s: f64,
    dt_s: f64,
    scheme: crate::study::transient_run::Scheme,
    case: &'a str,
    design: DesignKind,
    newton_per_step: f64,
    disks: &'a std::collections::BTreeMap<String, crate::study::DiskFigures>,
    spectrum: Vec<SpectralLine>,
    varying_compliance_hz: Option<f64>,
    outcome: OutcomeRow,
    provenance: Option<&'a Provenance>,
    /// Constant speed: whether the run reached its steady state, the
    /// envelope time constants it simulated, and the linear steady state
    /// beside it (SI: s, m).
    #[serde(skip_serializing_if = "Option::is_none")]
    steady: Option<&'a crate::study::transient_run::SteadyCheck>,
    /// The same run at half the step: whether the figures are converged.
    #[serde(skip_serializing_if = "Option::is_none")]
    step_check: Option<RunStepCheckRow>,
}

/// transient.json's `step_check`.
#[derive(Debug, Clone, serde::Serialize)]
struct RunStepCheckRow {
    figure: &'static str,
    dt_s: f64,
    value_um: f64,
    half_step_value_um: f64,
    perturbed_value_um: f64,
    scatter_percent: f64,
    change_percent: f64,
    tolerance_percent: f64,
    same_outcome: bool,
    converged: bool,
}

impl From<&crate::study::transient_run::RunStepCheck> for RunStepCheckRow {
    fn from(c: &crate::study::transient_run::RunStepCheck) -> Self {
        RunStepCheckRow {
            figure: c.figure,
            dt_s: c.check.dt_s,
            value_um: crate::units::m_to_um(c.check.peak_m),
            half_step_value_um: crate::units::m_to_um(c.check.half_step_peak_m),
            perturbed_value_um: crate::units::m_to_um(c.perturbed_m),
            scatter_percent: 100.0 * c.scatter,
            change_percent: 100.0 * c.check.change,
            tolerance_percent: 100.0 * c.check.tolerance,
            same_outcome: c.same_outcome,
            converged: c.check.converged,
        }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
struct SpectralLine {
    freq_hz: f64,
    amp_um: f64,
}

impl<'a> TransientJson<'a> {
    /// The JSON of run `r`, from the input of `provenance`.
    pub fn new(r: &'a TransientReport, provenance: Option<&'a Provenance>) -> Self {
        TransientJson {
            rpm: r.rpm,
            run_up_rpm: r.run_up_rpm,
            duration_s: r.duration_s,
            dt_s: r.dt_s,
            scheme: r.scheme,
            case: &r.case,
            design: r.design,
            provenance,
            newton_per_step: r.newton_per_step,
            disks: &r.disks,
            spectrum: r
                .spectrum
                .iter()
                .map(|l| SpectralLine {
                    freq_hz: l.freq_hz,
                    amp_um: l.amp,
                })
                .collect(),
            varying_compliance_hz: r.varying_compliance_hz,
            outcome: OutcomeRow::from(&r.outcome),
            steady: r.steady.as_ref(),
            step_check: r.step_check.as_ref().map(RunStepCheckRow::from),
        }
    }
}

/// Stem of a transient run's files: a constant-speed run is named by its
/// speed too, since a study runs one at each critical speed.
pub fn transient_stem(r: &TransientReport) -> String {
    match r.rpm {
        Some(rpm) => constant_stem(&r.design.to_string(), rpm),
        None => format!("transient_{}_run_up", r.design),
    }
}

/// Stem of a constant-speed transient's files.
pub fn constant_stem(design: &str, speed_rpm: f64) -> String {
    format!("transient_{design}_constant_{speed_rpm:.0}_rpm")
}

/// A row of pareto.csv.
struct ParetoRow<'a> {
    front: &'static str,
    point: &'a ParetoPoint,
}

impl Row for ParetoRow<'_> {
    fn cells(&self) -> Vec<String> {
        let op = &self.point.optimum;
        let mut c = vec![
            self.front.to_string(),
            format!("{:.6e}", self.point.power_budget_w),
            format!("{:.6e}", op.power_w),
            if op.feasible {
                format!("{:.6}", m_to_um(op.objective_m))
            } else {
                String::new()
            },
            op.feasible.to_string(),
        ];
        for d in &op.designs {
            c.extend(design_cells(d));
        }
        c
    }
}

fn design_cells(d: &DamperDesign) -> [String; 5] {
    [
        format!("{:.6e}", d.r_ohm),
        format!("{:.6e}", d.n_turns),
        format!("{:.6e}", d.v_volt),
        format!("{:.6e}", m_to_mm(d.gap_m)),
        format!("{:.6e}", d.k_m_n_per_m),
    ]
}

/// pareto.csv: both fronts, one row per budget.
pub fn pareto_table(o: &Optimisation) -> Table {
    let mut header: Vec<String> = [
        "front",
        "power_budget_w",
        "power_w",
        "objective_um",
        "feasible",
    ]
    .map(String::from)
    .to_vec();
    for d in 0..o.optimum.designs.len() {
        for v in ["r_ohm", "n_turns", "v_volt", "gap_mm", "k_m_n_per_m"] {
            header.push(format!("d{d}_{v}"));
        }
    }
    let rows = o
        .pareto
        .iter()
        .map(|point| ParetoRow {
            front: "with_rules",
            point,
        })
        .chain(o.pareto_without_rules.iter().map(|point| ParetoRow {
            front: "without_pole_zero_rules",
            point,
        }));
    Table::new(header, rows)
}

/// A row of campbell.csv: one speed.
struct CampbellRow<'a> {
    d: &'a DesignResult,
    k: usize,
}

impl Row for CampbellRow<'_> {
    fn cells(&self) -> Vec<String> {
        let c = &self.d.campbell;
        let mut cells = vec![format!("{:.3}", rad_s_to_rpm(c.speeds_rad_s[self.k]))];
        for b in &c.branches {
            cells.push(format!("{:.6}", rad_s_to_hz(b.frequency_rad_s[self.k])));
            cells.push(format!("{:.6e}", b.damping_ratio[self.k]));
            cells.push(b.whirl[self.k].as_str().to_string());
        }
        cells
    }
}

/// campbell.csv of one design: speed and, per branch, frequency, damping ratio, whirl.
pub fn campbell_table(d: &DesignResult) -> Table {
    let mut header = vec!["speed_rpm".to_string()];
    for b in &d.campbell.branches {
        header.extend([
            format!("mode{}_hz", b.mode),
            format!("mode{}_damping_ratio", b.mode),
            format!("mode{}_whirl", b.mode),
        ]);
    }
    let rows = (0..d.campbell.speeds_rad_s.len()).map(|k| CampbellRow { d, k });
    Table::new(header, rows)
}

/// `response_<case>.csv`: per speed, per design, per point the major
/// semi-axis (um) and x phase (deg). The rows hold numbers only, which
/// CSV never quotes: they are written straight into the text, the header
/// through the `csv` crate ([`Table`]).
pub fn response_csv(study: &Study, case: usize) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut header = vec!["speed_rpm".to_string()];
    for d in &study.designs {
        for p in &study.points {
            header.push(format!("{}_{}_major_um", d.kind, p.name));
            header.push(format!("{}_{}_phase_deg", d.kind, p.name));
        }
    }
    let mut csv = Table {
        header,
        rows: Vec::new(),
    }
    .to_csv();
    let speeds = &study.designs[0].sweep.speeds_rad_s;
    let mut text = String::with_capacity(csv.len() * (speeds.len() + 1));
    for (k, &w) in speeds.iter().enumerate() {
        table::push_fixed(&mut text, rad_s_to_rpm(w), 3);
        for d in &study.designs {
            for (i, (x, _)) in d.sweep.amplitudes[case][k].iter().enumerate() {
                let _ = write!(text, ",{:.6e},", m_to_um(d.sweep.major_m(case, k, i)));
                table::push_fixed(&mut text, x.arg().to_degrees(), 3);
            }
        }
        text.push('\n');
    }
    csv.extend_from_slice(text.as_bytes());
    csv
}

/// The time histories as CSV, every `every`-th step (and the last instant
/// of a run that stopped at a limit): displacements in um, forces in N.
/// The rows hold numbers only, which CSV never quotes: they are written
/// straight into the text (megabytes of them), the header through the
/// `csv` crate ([`Table`]), as the other tables.
pub fn history_csv(r: &TransientReport, every: usize) -> Vec<u8> {
    let h = &r.result.history;
    let mut header = vec!["time_s".to_string(), "speed_rpm".to_string()];
    for ch in &h.channels {
        let unit = if ch.quantity.is_force() { "n" } else { "um" };
        header.push(format!(
            "{}_{}_{}_{unit}",
            ch.quantity.prefix(),
            ch.element,
            ch.component()
        ));
    }
    let mut steps: Vec<usize> = (0..h.len()).step_by(every.max(1)).collect();
    if !r.completed() && steps.last() != Some(&(h.len() - 1)) {
        steps.push(h.len() - 1);
    }
    let head = Table {
        header,
        rows: Vec::new(),
    }
    .to_csv();
    let mut text = String::with_capacity(head.len() * (steps.len() + 1));
    for k in steps {
        table::push_fixed(&mut text, h.t[k], 5);
        text.push(',');
        table::push_fixed(&mut text, rad_s_to_rpm(h.speed_rad_s[k]), 3);
        for (c, ch) in h.channels.iter().enumerate() {
            let v = h.values[c][k];
            text.push(',');
            let v = if ch.quantity.is_force() {
                v
            } else {
                m_to_um(v)
            };
            table::push_fixed(&mut text, v, 5);
        }
        text.push('\n');
    }
    let mut csv = head;
    csv.extend_from_slice(text.as_bytes());
    csv
}

/// Refuse to write a result with a non-finite number in it: JSON would turn
/// it into null and a CSV into "NaN", both silently.
pub fn check_finite(study: &Study) -> Result<(), String> {
    let bad = |what: &str| {
        Err(format!(
            "non-finite {what}: the model or a design is numerically broken; check the inputs"
        ))
    };
    if study
        .natural_frequencies_rad_s
        .iter()
        .any(|v| !v.is_finite())
    {
        return bad("natural frequency");
    }
    for d in &study.designs {
        if d.critical_speeds
            .iter()
            .any(|c| !c.speed_rad_s.is_finite() || !c.damping_ratio.is_finite())
        {
            return bad(&format!("critical speed ({})", d.kind));
        }
        if d.peaks.iter().any(|p| {
            !(p.peak.amplitude_m.is_finite()
                && p.band_peak.amplitude_m.is_finite()
                && p.peak.speed_rad_s.is_finite()
                && p.band_peak.speed_rad_s.is_finite())
        }) {
            return bad(&format!("response peak ({})", d.kind));
        }
        if d.sweep.amplitudes.iter().flatten().flatten().any(|(x, y)| {
            !(x.re.is_finite() && x.im.is_finite() && y.re.is_finite() && y.im.is_finite())
        }) {
            return bad(&format!("response amplitude ({})", d.kind));
        }
        if d.campbell.branches.iter().any(|b| {
            b.frequency_rad_s
                .iter()
                .chain(&b.damping_ratio)
                .any(|v| !v.is_finite())
        }) {
            return bad(&format!("Campbell frequency ({})", d.kind));
        }
    }
    for r in &study.transients {
        if r.disks.values().any(|d| {
            !(d.max_amplitude_um.is_finite() && d.r_max_um.is_finite() && d.mean_y_um.is_finite())
        }) {
            return bad("transient figure");
        }
    }
    Ok(())
}

/// How a study's results are written.
pub struct WriteOptions<'a> {
    /// Which chart files to draw.
    pub charts: charts::Formats,
    /// Where the results come from.
    pub provenance: Option<&'a Provenance>,
    /// Each stage before the report, for timings.json.
    pub stages: &'a [StageTime],
    /// When the report began (s from the command's start).
    pub report_start_s: f64,
}

/// When a stage ran, for timings.json. Independent stages run side by
/// side, so the stages' seconds can add up to more than the wall time.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTime {
    /// The stage's name.
    pub stage: String,
    /// When it began (s from the command's start).
    pub start_s: f64,
    /// Its wall time (s).
    pub seconds: f64,
}

/// Write summary.json, the CSV tables, the charts and report.html into
/// `dir` (one [`Batch`]), then timings.json; returns the files written.
/// The tables and the charts are made side by side ([`pieces`]): none
/// needs another.
pub fn write_study(
    study: &Study,
    dir: &Path,
    options: &WriteOptions,
) -> std::io::Result<Vec<PathBuf>> {
    check_finite(study).map_err(std::io::Error::other)?;
    let t = std::time::Instant::now();
    let batch = Batch::new(dir)?;
    pieces::put_all(study, &batch, options)?;
    let mut files = batch.commit()?;
    let mut stages: Vec<serde_json::Value> = options
        .stages
        .iter()
        .map(|s| serde_json::json!({"stage": s.stage, "start_s": s.start_s, "seconds": s.seconds}))
        .collect();
    stages.push(serde_json::json!({
        "stage": "charts and report",
        "start_s": options.report_start_s,
        "seconds": t.elapsed().as_secs_f64()
    }));
    let mut timings = serde_json::json!({ "stages": stages });
    if let Some(o) = &study.optimisation {
        timings["optimizer_seconds"] = o.seconds.into();
        timings["pareto_seconds"] = o.pareto_seconds.into();
    }
    let path = dir.join("timings.json");
    write_atomic(&path, to_json(&timings).as_bytes())?;
    files.push(path);
    Ok(files)
}

/// The files of one `transient` command: transient.json, the history, a
/// chart in the formats asked for.
pub fn write_transient(
    r: &TransientReport,
    dir: &Path,
    charts: charts::Formats,
    provenance: Option<&Provenance>,
) -> std::io::Result<Vec<PathBuf>> {
    let batch = Batch::new(dir)?;
    batch.put(
        "transient.json",
        to_json(&TransientJson::new(r, provenance)).as_bytes(),
    )?;
    let stem = transient_stem(r);
    batch.put(&format!("{stem}.csv"), &history_csv(r, 10))?;
    charts::render(
        &charts::Chart::Transient(r),
        (900, 650),
        charts,
        &batch,
        &stem,
    )
    .map_err(std::io::Error::other)?;
    let mut files = batch.commit()?;
    let path = dir.join("timings.json");
    let t = serde_json::json!({"integration_seconds": r.seconds});
    write_atomic(&path, to_json(&t).as_bytes())?;
    files.push(path);
    Ok(files)
}
