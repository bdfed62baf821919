//! The samd-opt binary: parse the command line, call the library, write
//! what was computed, then map verdicts and errors to exit codes (0
//! success, 1 a result that is not acceptable, 2 bad input or failure to
//! run, 130 interrupted).

mod cli;

use anyhow::Context;
use clap::Parser;
use cli::{ChartChoice, Cli, Command, DesignChoice, Format, Keep, ObjectiveChoice};
use samd_opt::analysis::transient::{SpeedProfile, TransientSettings};
use samd_opt::checkpoint::{stamp_of, Cancel, Store};
use samd_opt::input::Problem;
use samd_opt::report::output::{self, Holds};
use samd_opt::report::{charts::Formats, Provenance};
use samd_opt::study::{ModelFacts, Observer, Plan, Study, TransientJob, TransientKey, Work};
use samd_opt::units::rpm_to_rad_s;
use samd_opt::{report, StudyError};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The results folder: `--out`, else results/<name> for `run` and
/// results/<name>-<command> for the others, so that no partial command
/// lands on a full run.
fn out_dir(out: &Option<PathBuf>, problem: &Problem, holds: Holds) -> PathBuf {
    out.clone().unwrap_or_else(|| {
        let name = match holds {
            Holds::Full => problem.name.clone(),
            h => format!("{}-{}", problem.name, h.command()),
        };
        Path::new("results").join(name)
    })
}

fn formats(c: ChartChoice) -> Formats {
    match c {
        ChartChoice::Svg => Formats::Svg,
        ChartChoice::Png => Formats::Png,
        ChartChoice::Both => Formats::Both,
        ChartChoice::None => Formats::None,
    }
}

/// The provenance of results from `file`.
fn provenance(file: &Path) -> anyhow::Result<Provenance> {
    let bytes = std::fs::read(file).map_err(|e| Unreadable(file.to_path_buf(), e))?;
    Ok(Provenance::of(&file.display().to_string(), &bytes))
}

/// A problem file, or a rotor saved by ROSS (read as its import would be);
/// tells what a ROSS import assumed if `tell`.
fn load(file: &Path, tell: bool) -> anyhow::Result<Problem> {
    let text = read_text(file)?;
    let name = file.display().to_string();
    if samd_opt::input::ross::is_ross(&text) {
        let (p, imported) = samd_opt::input::ross::problem(&text, &name, &stem(file))?;
        if tell {
            eprintln!("{name}: a ROSS rotor");
            for n in &imported.notes {
                eprintln!("  {n}");
            }
        }
        return Ok(p);
    }
    Ok(Problem::from_toml(&text, &name)?)
}

/// Refuse Pareto budgets the fronts cannot tell apart: for the commands
/// that build fronts, and `check`, which vouches for the file to `run`.
fn check_front_budgets(file: &Path, p: &Problem) -> anyhow::Result<()> {
    let text = read_text(file)?;
    Ok(p.check_front_budgets(&text, &file.display().to_string())?)
}

fn stem(file: &Path) -> String {
    file.file_stem()
        .map_or("rotor".into(), |s| s.to_string_lossy().to_string())
}

fn read_text(file: &Path) -> anyhow::Result<String> {
    Ok(std::fs::read_to_string(file).map_err(|e| Unreadable(file.to_path_buf(), e))?)
}

/// A file that cannot be read (exit code 2).
#[derive(Debug)]
struct Unreadable(PathBuf, std::io::Error);

impl std::fmt::Display for Unreadable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: cannot read: {}", self.0.display(), self.1)
    }
}

impl std::error::Error for Unreadable {}

/// The kept work of a long command in `dir`, stamped with the input file's
/// bytes, the command and the integration methods, so that a resume cannot
/// mix two problems or two methods.
fn store(command: &Command, keep: &Keep, file: &Path, dir: &Path) -> anyhow::Result<Store> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let stamp = stamp_of(&[
        env!("CARGO_PKG_VERSION").as_bytes(),
        samd_opt::study::kept_work_methods().as_bytes(),
        &bytes,
        command.stamp().as_bytes(),
    ]);
    Ok(Store::open(dir, &stamp, keep.resume)?)
}

/// Stage progress: a spinner on a terminal, plain timed lines otherwise
/// (CI, pipes: at each stage, then at most every two seconds), nothing
/// with --quiet. It keeps each stage's start for timings.json.
struct Progress {
    start: std::time::Instant,
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    /// When the last plain line was printed.
    last_line: Mutex<std::time::Instant>,
    /// Each stage's name, start and end once told (s from the start).
    stages: Mutex<Vec<(String, f64, Option<f64>)>>,
}

/// Seconds between plain progress lines within a stage.
const LINE_EVERY_S: f64 = 2.0;

impl Progress {
    fn new(quiet: bool) -> Self {
        use std::io::IsTerminal;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            );
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        });
        let start = std::time::Instant::now();
        Progress {
            start,
            bar,
            quiet,
            last_line: Mutex::new(start),
            stages: Mutex::new(Vec::new()),
        }
    }

    /// Seconds since the command's start.
    fn elapsed_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Each stage's start and wall time (s), up to now: a stage not told
    /// ended runs to the next one's start.
    fn stage_times(&self) -> Vec<report::StageTime> {
        let stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        let now = self.elapsed_s();
        stages
            .iter()
            .enumerate()
            .map(|(i, (n, t, end))| {
                let end = end.unwrap_or_else(|| stages.get(i + 1).map_or(now, |s| s.1));
                report::StageTime {
                    stage: n.clone(),
                    start_s: *t,
                    seconds: end - t,
                }
            })
            .collect()
    }
}

impl Observer for Progress {
    fn stage(&self, name: &str) {
        let t = self.elapsed_s();
        self.stages
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((name.to_string(), t, None));
        match &self.bar {
            Some(b) => b.set_message(name.to_string()),
            None if !self.quiet => {
                *self.last_line.lock().unwrap_or_else(|e| e.into_inner()) =
                    std::time::Instant::now();
                eprintln!("[{t:7.2} s] {name}")
            }
            None => {}
        }
    }
    fn stage_done(&self, name: &str) {
        let t = self.elapsed_s();
        let mut stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = stages
            .iter_mut()
            .rev()
            .find(|s| s.0 == name && s.2.is_none())
        {
            s.2 = Some(t);
        }
    }
    fn step(&self, stage: &str, done: usize, total: usize) {
        match &self.bar {
            Some(b) => b.set_message(format!("{stage}: {done}/{total}")),
            None if !self.quiet => {
                let mut last = self.last_line.lock().unwrap_or_else(|e| e.into_inner());
                if done == total || last.elapsed().as_secs_f64() >= LINE_EVERY_S {
                    *last = std::time::Instant::now();
                    eprintln!(
                        "[{:7.2} s]   {stage}: {done}/{total}",
                        self.start.elapsed().as_secs_f64()
                    )
                }
            }
            None => {}
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn emit(cli: &Cli, text: &str, json: &impl serde::Serialize) {
    emit_with(cli, text, || json);
}

/// [`emit`] with the JSON made only if it is printed (a study's summary
/// is made again from the whole study).
fn emit_with<J: serde::Serialize>(cli: &Cli, text: &str, json: impl FnOnce() -> J) {
    if cli.quiet {
        return;
    }
    match cli.format {
        Format::Text => print!("{text}"),
        Format::Json => print!("{}", report::summary::to_json(&json())),
    }
}

fn import_ross(
    cli: &Cli,
    file: &Path,
    out: &Option<PathBuf>,
    band: Option<cli::RpmRange>,
    eccentricity_um: Option<f64>,
) -> anyhow::Result<()> {
    let options = samd_opt::input::ross::ImportOptions {
        band_rpm: band.map(|b| [b.from, b.to]),
        eccentricity_um,
    };
    let text = read_text(file)?;
    let name = file.display().to_string();
    let (problem, imported) =
        samd_opt::input::ross::problem_with(&text, &name, &stem(file), &options)?;
    let dest = out
        .clone()
        .unwrap_or_else(|| Path::new("problems").join(format!("{}.toml", stem(file))));
    let body = samd_opt::input::ross::problem_text(&imported).map_err(anyhow::Error::msg)?;
    samd_opt::files::write_atomic(&dest, body.as_bytes())
        .with_context(|| format!("writing {}", dest.display()))?;
    let mut text = format!(
        "{}: {} shaft elements, {} disks, {} bearings, {} supports -> {}\n",
        name,
        problem.elements.len(),
        problem.disks.len(),
        problem.bearings.len(),
        problem.supports.len(),
        dest.display()
    );
    for n in &imported.notes {
        text.push_str(&format!("  {n}\n"));
    }
    emit(
        cli,
        &text,
        &serde_json::json!({"written": dest, "notes": imported.notes}),
    );
    Ok(())
}

fn export_ross(
    cli: &Cli,
    file: &Path,
    out: &Option<PathBuf>,
    without_dampers: bool,
) -> anyhow::Result<()> {
    let p = load(file, !cli.quiet)?;
    let b = samd_opt::study::build(&p)?;
    let k: Vec<f64> = b.bearing_stiffness.iter().map(|s| s.used_n_per_m).collect();
    let (body, notes) = samd_opt::input::ross::export(&p, &k, without_dampers)
        .map_err(|e| BadArgs(e.to_string()))?;
    let dest = out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}_ross.toml", p.name)));
    samd_opt::files::write_atomic(&dest, body.as_bytes())
        .with_context(|| format!("writing {}", dest.display()))?;
    let mut text = format!("{} -> {} (ROSS rotor)\n", file.display(), dest.display());
    for n in &notes {
        text.push_str(&format!("  {n}\n"));
    }
    emit(
        cli,
        &text,
        &serde_json::json!({"written": dest, "notes": notes}),
    );
    Ok(())
}

fn check(cli: &Cli, file: &Path) -> anyhow::Result<()> {
    let p = load(file, false)?;
    check_front_budgets(file, &p)?;
    let b = samd_opt::study::build(&p)?;
    let facts = ModelFacts::of(&b.model);
    let json = serde_json::json!({"dofs": facts.dofs, "elements": facts.elements, "total_mass_kg": facts.total_mass_kg, "bearings": b.bearing_stiffness});
    emit(cli, &report::text::model_text(&p, &b, &facts), &json);
    Ok(())
}

fn design(cli: &Cli, file: &Path) -> anyhow::Result<()> {
    let p = load(file, false)?;
    let reports = samd_opt::study::hand_damper_reports(&p)?;
    let text = report::text::design_text(&p, &reports);
    // every damper's hand design, or none (as summary.json's "dampers")
    let all = !p.dampers.is_empty() && p.dampers.iter().all(|d| d.hand.is_some());
    let rows: std::collections::BTreeMap<&str, Vec<report::summary::DamperRow>> = all
        .then(|| ("hand", reports.iter().map(Into::into).collect()))
        .into_iter()
        .collect();
    emit(cli, &text, &rows);
    Ok(())
}

/// The speed profile the transient command asks for (rad/s).
fn profile(
    speed_rpm: Option<f64>,
    run_up: Option<cli::RpmRange>,
    table: &Option<cli::SpeedTable>,
    duration_s: f64,
) -> Result<SpeedProfile, BadArgs> {
    match (speed_rpm, run_up, table) {
        (None, None, Some(t)) => Ok(SpeedProfile::Table(
            t.0.iter().map(|&(t, r)| (t, rpm_to_rad_s(r))).collect(),
        )),
        (Some(r), None, _) => Ok(SpeedProfile::Constant(rpm_to_rad_s(r))),
        (None, Some(r), _) => Ok(SpeedProfile::Ramp {
            from: rpm_to_rad_s(r.from),
            to: rpm_to_rad_s(r.to),
            duration: duration_s,
        }),
        _ => Err(BadArgs(
            "give --speed-rpm RPM, --run-up FROM:TO or --speed-table T:RPM,...".into(),
        )),
    }
}

/// A constant-speed run too short for its 1x fit or its mode to settle.
fn short_run_warning(cli: &Cli, duration_s: f64, tau_s: f64) {
    let window = samd_opt::study::findings::ONE_X_WINDOW_S;
    let needed = samd_opt::study::findings::STEADY_TIME_CONSTANTS * tau_s + window;
    if duration_s < needed && !cli.quiet {
        eprintln!(
            "warning: a {duration_s} s run gives the nearest forward mode (time constant 1/(zeta w) = {tau_s:.2} s) less than {} time constants before its last {window} s, where the 1x orbit is fitted: the figures are not those of a steady orbit (leave --duration-s out for a run that reaches it)",
            samd_opt::study::findings::STEADY_TIME_CONSTANTS
        );
    }
}

/// The case `--case` names (a case with phases: a worst_phase case is an
/// envelope over the phases, not one forcing), or the first such case.
fn transient_case(p: &samd_opt::input::Problem, case: Option<&String>) -> Result<usize, BadArgs> {
    let Some(c) = case else {
        return Ok(p.cases.iter().position(|x| x.is_concrete()).unwrap_or(0));
    };
    p.cases
        .iter()
        .position(|x| &x.name == c && x.is_concrete())
        .ok_or_else(|| {
            let names: Vec<&str> = p
                .cases
                .iter()
                .filter(|x| x.is_concrete())
                .map(|x| x.name.as_str())
                .collect();
            BadArgs(format!(
                "--case {c}: a transient runs one of the cases with phases: {} (worst_phase cases are envelopes over the phases)",
                names.join(", ")
            ))
        })
}

fn transient(cli: &Cli, cancel: &Cancel) -> anyhow::Result<()> {
    let Command::Transient {
        file,
        speed_rpm,
        run_up,
        speed_table,
        from_rest,
        duration_s,
        dt_s,
        scheme,
        no_step_check,
        case,
        design,
        keep,
    } = &cli.command
    else {
        unreachable!("called for the transient command");
    };
    let p = load(file, false)?;
    let prov = provenance(file)?;
    let given_s = duration_s.unwrap_or(1.0);
    let profile = profile(*speed_rpm, *run_up, speed_table, given_s)?;
    let mut settings = samd_opt::study::transient_run::settings_for(
        &profile,
        TransientSettings {
            duration_s: given_s,
            dt_s: *dt_s,
            scheme: scheme.scheme(),
            gravity_m_per_s2: p.analysis.gravity_m_per_s2,
            ..Default::default()
        },
    );
    let check_steps = |s: &TransientSettings| {
        s.steps().map(|_| ()).map_err(|e| {
            BadArgs(format!(
                "--duration-s {} / --dt-s {dt_s}: {e}",
                s.duration_s
            ))
        })
    };
    check_steps(&settings)?;
    let case = transient_case(&p, case.as_ref())?;
    if *design == DesignChoice::Hand && p.hand_dampers().is_none() {
        return Err(
            BadArgs("--design hand: the file has no hand design for every damper".into()).into(),
        );
    }
    let b = samd_opt::study::build(&p)?;
    let dir = out_dir(&keep.output.out, &p, Holds::Transient);
    let before = output::admit(&dir, Holds::Transient)?;
    let store = store(&cli.command, keep, file, &dir)?;
    let progress = Progress::new(cli.quiet);
    let work = Work {
        store: &store,
        cancel,
        observer: &progress,
    };
    let (kind, dampers) = dampers_of(&p, *design, &work)?;
    let steady = match profile {
        SpeedProfile::Constant(w) => {
            let (auto_s, tau, linear_m) =
                samd_opt::study::transient_run::steady_plan(&p, &b, &dampers, case, w)?;
            settings.duration_s = duration_s.unwrap_or(auto_s);
            check_steps(&settings)?;
            short_run_warning(cli, settings.duration_s, tau);
            Some((w, tau, linear_m))
        }
        _ => None,
    };
    let job = TransientJob {
        design: kind,
        dampers,
        case,
        profile,
        settings,
        from_rest: *from_rest,
        key: TransientKey::Command,
    };
    progress.stage(&format!(
        "transient: {} design, {} case, {} s{}",
        kind,
        p.cases[case].name,
        job.settings.duration_s,
        if *no_step_check {
            ""
        } else {
            ", and again at half the step"
        }
    ));
    let r = transient_runs(&p, &b, &job, &work, steady, !*no_step_check)?;
    if let Some(c) = r.step_check.as_ref().filter(|c| !c.check.converged) {
        if !cli.quiet {
            eprintln!("warning: {}", report::text::run_step_sentence(c));
        }
    }
    let files = report::write_transient(&r, &dir, formats(keep.output.charts), Some(&prov))
        .with_context(|| format!("writing results to {}", dir.display()))?;
    output::settle(&dir, Holds::Transient, before.as_ref(), &files)?;
    store.finish()?;
    drop(progress);
    emit(
        cli,
        &report::text::transient_text(&r, &dir),
        &report::TransientJson::new(&r, Some(&prov)),
    );
    if !r.completed() {
        return Err(NotAcceptable(
            "the run reached a physical limit; its history up to there is written".into(),
        )
        .into());
    }
    Ok(())
}

/// The transient command's run, each judged steady at constant speed
/// (`steady`: speed, time constant, linear value), with its step check
/// where `check_step`.
fn transient_runs(
    p: &Problem,
    b: &samd_opt::study::Built,
    job: &TransientJob,
    work: &Work,
    steady: Option<(f64, f64, f64)>,
    check_step: bool,
) -> Result<samd_opt::study::TransientReport, StudyError> {
    let n = b.model.disks.len();
    let mut r = if check_step {
        samd_opt::study::transient_run::run_checked(p, b, job, work)?
    } else {
        samd_opt::study::transient_run::run(p, b, job, work)?
    };
    if let Some((w, tau, linear_m)) = steady {
        r.steady = Some(samd_opt::study::transient_run::judge_steady(
            &r, w, tau, linear_m, n, r.dt_s,
        ));
    }
    Ok(r)
}

/// The design `--design` names, and its dampers.
fn dampers_of(
    p: &Problem,
    design: DesignChoice,
    work: &Work,
) -> anyhow::Result<(samd_opt::DesignKind, Vec<samd_opt::FittedDamper>)> {
    use samd_opt::DesignKind;
    Ok(match design {
        DesignChoice::Baseline => (DesignKind::Baseline, Vec::new()),
        DesignChoice::Hand => (
            DesignKind::Hand,
            p.hand_dampers().ok_or_else(|| {
                BadArgs("--design hand: the file has no hand design for every damper".into())
            })?,
        ),
        DesignChoice::Optimized => {
            let study = Study::run_with(p, Plan::Optimise, work)?;
            let d = study
                .design(DesignKind::Optimised)
                .filter(|d| d.acceptable())
                .ok_or_else(|| {
                    NotAcceptable(
                        "--design optimized: the optimiser found no acceptable design".into(),
                    )
                })?;
            (DesignKind::Optimised, d.dampers.clone())
        }
        DesignChoice::OptimizedRunUp => {
            if p.run_up.is_none() {
                return Err(BadArgs(
                    "--design optimized-run-up: the file has no [run_up] profile".into(),
                )
                .into());
            }
            let mut q = p.clone();
            q.objective = samd_opt::input::run_up::Objective::RunUp;
            let study = Study::run_with(&q, Plan::Optimise, work)?;
            let d = study
                .design(DesignKind::OptimisedRunUp)
                .filter(|d| d.acceptable())
                .ok_or_else(|| {
                    NotAcceptable(
                        "--design optimized-run-up: the run-up optimiser found no acceptable design"
                            .into(),
                    )
                })?;
            (DesignKind::OptimisedRunUp, d.dampers.clone())
        }
    })
}

fn study(cli: &Cli, cancel: &Cancel) -> anyhow::Result<()> {
    let (file, out, keep, plan) = match &cli.command {
        Command::Campbell { file, output } => (file, output, None, Plan::Campbell),
        Command::Response { file, output } => (file, output, None, Plan::Linear),
        Command::Optimize { file, keep, .. } => (file, &keep.output, Some(keep), Plan::Optimise),
        Command::Pareto { file, keep } => (file, &keep.output, Some(keep), Plan::Pareto),
        Command::Run { file, keep } => (file, &keep.output, Some(keep), Plan::Full),
        _ => unreachable!("called for the study commands"),
    };
    let mut p = load(file, !cli.quiet)?;
    if plan.fronts() {
        check_front_budgets(file, &p)?;
    }
    if let Command::Optimize {
        objective: Some(o), ..
    } = &cli.command
    {
        p.objective = match o {
            ObjectiveChoice::Steady => samd_opt::input::run_up::Objective::Steady,
            ObjectiveChoice::RunUp if p.run_up.is_none() => {
                return Err(BadArgs(format!(
                    "--objective run-up: {} has no [run_up] profile",
                    file.display()
                ))
                .into())
            }
            ObjectiveChoice::RunUp => samd_opt::input::run_up::Objective::RunUp,
        };
    }
    if let Command::Optimize { robust: true, .. } = &cli.command {
        if p.tolerances.is_empty() {
            return Err(BadArgs(format!(
                "--robust: {} states no tolerances ([[uncertain]])",
                file.display()
            ))
            .into());
        }
        p.robust.robust = true;
    }
    let p = p;
    let prov = provenance(file)?;
    let holds = Holds::of(plan);
    let dir = out_dir(&out.out, &p, holds);
    // refused before any work: nothing is written into an occupied folder
    let before = output::admit(&dir, holds)?;
    // the linear analyses take seconds: only the long jobs keep work
    let store = match keep {
        Some(k) => store(&cli.command, k, file, &dir)?,
        None => Store::none(),
    };
    let progress = Progress::new(cli.quiet);
    let work = Work {
        store: &store,
        cancel,
        observer: &progress,
    };
    let study = Study::run_with(&p, plan, &work)?;
    if let (Some(note), false) = (&study.plan.note, cli.quiet) {
        eprintln!("  {note}");
    }
    let stages = progress.stage_times();
    let report_start_s = progress.elapsed_s();
    progress.stage("charts and report");
    let options = report::WriteOptions {
        charts: formats(out.charts),
        provenance: Some(&prov),
        stages: &stages,
        report_start_s,
    };
    let files = report::write_study(&study, &dir, &options)
        .with_context(|| format!("writing results to {}", dir.display()))?;
    output::settle(&dir, holds, before.as_ref(), &files)?;
    store.finish()?;
    drop(progress);
    let text = report::text::study_text(&study, &dir, files.len());
    emit_with(cli, &text, || {
        report::summary::Summary::new(&study, Some(&prov))
    });
    let verdict = verdicts(&study);
    // Everything is written: the process's exit returns the study's memory
    // at once, where its destructors would free its many allocations one
    // by one on one thread while the other cores idle (some 0.06 s).
    std::mem::forget(study);
    verdict
}

/// Exit 1, once everything is written, if a result is not acceptable.
fn verdicts(study: &Study) -> anyhow::Result<()> {
    let mut bad: Vec<String> = study
        .designs
        .iter()
        .filter(|d| !d.acceptable())
        .map(|d| format!("{} design: {}", d.kind, d.verdict.describe()))
        .collect();
    for r in study.transients.iter().filter(|r| !r.completed()) {
        if let samd_opt::study::Outcome::Stopped(s) = &r.outcome {
            bad.push(format!(
                "{}: {}",
                report::transient_stem(r),
                s.limit.describe().0
            ));
        }
    }
    if let Some(o) = &study.optimisation {
        if !o.optimum.feasible
            || o.optimum.termination != samd_opt::optimise::slp::Termination::Converged
        {
            bad.push(format!(
                "the optimiser stopped with {:?} (feasible: {}): no acceptable optimum; relax the budget, the bounds or the limits",
                o.optimum.termination, o.optimum.feasible
            ));
        }
    }
    if bad.is_empty() {
        return Ok(());
    }
    Err(NotAcceptable(format!("results are written, but {}", bad.join("; "))).into())
}

fn run(cli: &Cli, cancel: &Cancel) -> anyhow::Result<()> {
    match &cli.command {
        Command::ImportRoss {
            file,
            out,
            band_rpm,
            eccentricity_um,
        } => import_ross(cli, file, out, *band_rpm, *eccentricity_um),
        Command::ExportRoss {
            file,
            out,
            without_dampers,
        } => export_ross(cli, file, out, *without_dampers),
        Command::Check { file } => check(cli, file),
        Command::Design { file } => design(cli, file),
        Command::Transient { .. } => transient(cli, cancel),
        Command::Campbell { .. }
        | Command::Response { .. }
        | Command::Optimize { .. }
        | Command::Pareto { .. }
        | Command::Run { .. } => study(cli, cancel),
    }
}

/// The command line asks for something impossible (exit code 2).
#[derive(Debug)]
struct BadArgs(String);

impl std::fmt::Display for BadArgs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadArgs {}

/// The job ran, but its result is not acceptable (exit code 1).
#[derive(Debug)]
struct NotAcceptable(String);

impl std::fmt::Display for NotAcceptable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotAcceptable {}

fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<NotAcceptable>().is_some() {
        return 1;
    }
    match e.downcast_ref::<StudyError>() {
        Some(StudyError::Interrupted { .. }) => 130,
        _ => 2,
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(cli.threads.unwrap_or(0))
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot start worker threads: {e}");
            return ExitCode::from(2);
        }
    };
    // Ctrl-C: finish the piece of work in hand, keep it, stop; a second
    // Ctrl-C quits at once (kept work stays whole: files are renamed in)
    let flag = Arc::new(AtomicBool::new(false));
    let handler_flag = flag.clone();
    let quiet = cli.quiet;
    let handler = ctrlc::set_handler(move || {
        if handler_flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        if !quiet {
            eprintln!("stopping after the work in hand (Ctrl-C again to quit at once)");
        }
    });
    if let Err(e) = handler {
        eprintln!("warning: Ctrl-C will stop the run without keeping work in hand: {e}");
    }
    let cancel = Cancel::from_flag(flag);
    match pool.install(|| run(&cli, &cancel)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}
