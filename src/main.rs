//! The samd-opt binary: parse the command line, call the library, map
//! errors to exit codes (0 success, 1 result not acceptable, 2 bad input or
//! failure to run).

mod cli;

use anyhow::Context;
use clap::Parser;
use cli::{Cli, Command, Format};
use samd_opt::analysis::rpm_to_rad_s;
use samd_opt::analysis::transient::{SpeedProfile, TransientSettings};
use samd_opt::checkpoint::Checkpoints;
use samd_opt::input::Problem;
use samd_opt::study::{Study, StudySettings};
use samd_opt::{report, AnalysisError, InputError};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn out_dir(out: &Option<PathBuf>, problem: &Problem) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| Path::new("results").join(&problem.name))
}

/// A problem file, or a rotor saved by ROSS (read as its import would be).
fn load(file: &Path) -> anyhow::Result<Problem> {
    Ok(load_any(file, false)?.0)
}

/// The problem, and whether it came from a ROSS file; tells what a ROSS
/// import assumed unless `quiet`.
fn load_any(file: &Path, tell: bool) -> Result<(Problem, bool), InputError> {
    let text = read_text(file)?;
    let name = file.display().to_string();
    if samd_opt::input::ross::is_ross(&text) {
        let stem = file
            .file_stem()
            .map_or("rotor".into(), |s| s.to_string_lossy().to_string());
        let (p, imported) = samd_opt::input::ross::problem(&text, &name, &stem)?;
        if tell {
            eprintln!("{name}: a ROSS rotor");
            for n in &imported.notes {
                eprintln!("  {n}");
            }
        }
        return Ok((p, true));
    }
    Ok((Problem::from_toml(&text, &name)?, false))
}

fn read_text(file: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(file).map_err(|e| InputError {
        file: file.display().to_string(),
        line: 0,
        column: 0,
        key: "(file)".into(),
        message: format!("cannot read: {e}"),
    })
}

/// The kept work of a long command in `dir`, stamped with the input file's
/// bytes and the command, so that a resume cannot mix two problems.
fn checkpoints(
    cli: &Cli,
    file: &Path,
    dir: &Path,
    cancel: &Arc<AtomicBool>,
) -> anyhow::Result<Checkpoints> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let command = format!("{:?}", cli.command);
    let stamp = samd_opt::checkpoint::stamp_of(&[
        env!("CARGO_PKG_VERSION").as_bytes(),
        &bytes,
        command.as_bytes(),
    ]);
    Ok(Checkpoints::open(
        dir,
        &stamp,
        cli.resume,
        Some(cancel.clone()),
    )?)
}

/// Stage progress: a spinner on a terminal, plain timed lines otherwise
/// (CI, pipes), nothing with --quiet.
struct Progress {
    start: std::time::Instant,
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
}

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
        Progress {
            start: std::time::Instant::now(),
            bar,
            quiet,
        }
    }
}

impl samd_opt::study::Observer for Progress {
    fn stage(&self, name: &str) {
        match &self.bar {
            Some(b) => b.set_message(name.to_string()),
            None if !self.quiet => {
                eprintln!("[{:7.2} s] {name}", self.start.elapsed().as_secs_f64())
            }
            None => {}
        }
    }
    fn step(&self, stage: &str, done: usize, total: usize) {
        match &self.bar {
            Some(b) => b.set_message(format!("{stage}: {done}/{total}")),
            // plain lines: a few per stage, not one per item
            None if !self.quiet && (done == total || done.is_multiple_of((total / 4).max(1))) => {
                eprintln!(
                    "[{:7.2} s]   {stage}: {done}/{total}",
                    self.start.elapsed().as_secs_f64()
                )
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

fn emit(cli: &Cli, text: &str, json: &serde_json::Value) {
    if cli.quiet {
        return;
    }
    match cli.format {
        Format::Text => print!("{text}"),
        Format::Json => println!("{}", serde_json::to_string_pretty(json).unwrap_or_default()),
    }
}

fn run(cli: &Cli, cancel: &Arc<AtomicBool>) -> anyhow::Result<()> {
    match &cli.command {
        Command::ImportRoss {
            file,
            out,
            band_rpm,
            eccentricity_um,
        } => {
            let band = match band_rpm {
                None => None,
                Some(s) => Some(
                    s.split_once(':')
                        .and_then(|(a, b)| {
                            Some([a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?])
                        })
                        .filter(|[a, b]| a.is_finite() && b.is_finite() && *a >= 0.0 && b > a)
                        .ok_or_else(|| {
                            BadArgs(format!(
                                "--band-rpm {s}: give FROM:TO in rpm, FROM < TO, e.g. 3000:9000"
                            ))
                        })?,
                ),
            };
            if let Some(e) = eccentricity_um {
                if !(e.is_finite() && *e >= 0.0) {
                    return Err(BadArgs(format!(
                        "--eccentricity-um {e}: give a finite value >= 0"
                    ))
                    .into());
                }
            }
            let options = samd_opt::input::ross::ImportOptions {
                band_rpm: band,
                eccentricity_um: *eccentricity_um,
            };
            let text = read_text(file)?;
            let stem = file
                .file_stem()
                .map_or("rotor".into(), |s| s.to_string_lossy().to_string());
            let name = file.display().to_string();
            let (problem, imported) =
                samd_opt::input::ross::problem_with(&text, &name, &stem, &options)?;
            let dest = out
                .clone()
                .unwrap_or_else(|| Path::new("problems").join(format!("{stem}.toml")));
            let body =
                samd_opt::input::ross::problem_text(&imported).map_err(anyhow::Error::msg)?;
            report::write_atomic(&dest, body.as_bytes())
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
        }
        Command::ExportRoss {
            file,
            out,
            without_dampers,
        } => {
            let (p, _) = load_any(file, !cli.quiet)?;
            let b = p.build()?;
            let k: Vec<f64> = b.bearing_stiffness.iter().map(|s| s.used_n_per_m).collect();
            let (body, notes) = samd_opt::input::ross::export(&p, &k, *without_dampers)
                .map_err(|e| BadArgs(e.to_string()))?;
            let dest = out
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("{}_ross.toml", p.name)));
            report::write_atomic(&dest, body.as_bytes())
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
        }
        Command::Check { file } => {
            let p = load(file)?;
            let b = p.build()?;
            let json = serde_json::json!({"dofs": b.model.dofs(), "elements": b.model.elements.len(), "total_mass_kg": b.model.rotor_mass_kg(), "bearings": b.bearing_stiffness});
            emit(cli, &report::text::model_text(&p, &b), &json);
        }
        Command::Design { file } => {
            let p = load(file)?;
            let study = Study::run(&p, StudySettings::linear())?;
            let text = report::text::design_text(&p, &study.c_eq_speeds_rpm());
            let json = report::summary(&study)["dampers"].clone();
            emit(cli, &text, &json);
        }
        Command::Transient {
            file,
            speed_rpm,
            run_up,
            speed_table,
            from_rest,
            duration_s,
            dt_s,
            case,
            design,
            out,
        } => {
            let p = load(file)?;
            let profile = match (speed_rpm, run_up) {
                (None, None) if speed_table.is_some() => {
                    let text = speed_table.as_deref().unwrap_or_default();
                    let mut table = Vec::new();
                    for item in text.split(',') {
                        let pair = item.split_once(':').and_then(|(t, r)| {
                            Some((t.trim().parse::<f64>().ok()?, r.trim().parse::<f64>().ok()?))
                        });
                        match pair {
                            Some((t, r)) if t.is_finite() && r.is_finite() && r >= 0.0 && table.last().is_none_or(|p: &(f64, f64)| t > p.0) => table.push((t, rpm_to_rad_s(r))),
                            _ => return Err(BadArgs(format!("--speed-table {text}: give T:RPM pairs with times increasing, e.g. 0:1500,2:5000")).into()),
                        }
                    }
                    SpeedProfile::Table(table)
                }
                (Some(r), None) => SpeedProfile::Constant(rpm_to_rad_s(*r)),
                (None, Some(s)) => {
                    let (a, b) = s
                        .split_once(':')
                        .and_then(|(a, b)| {
                            Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
                        })
                        .filter(|(a, b)| a.is_finite() && b.is_finite() && *a >= 0.0 && *b >= 0.0)
                        .ok_or_else(|| {
                            anyhow::anyhow!("--run-up {s}: give FROM:TO in rpm, e.g. 1500:5000")
                        })?;
                    SpeedProfile::Ramp {
                        from: rpm_to_rad_s(a),
                        to: rpm_to_rad_s(b),
                        duration: *duration_s,
                    }
                }
                _ => {
                    return Err(BadArgs(
                        "give --speed-rpm RPM, --run-up FROM:TO or --speed-table T:RPM,...".into(),
                    )
                    .into())
                }
            };
            let sane = duration_s.is_finite()
                && *duration_s > 0.0
                && *duration_s <= 60.0
                && dt_s.is_finite()
                && *dt_s > 0.0
                && *dt_s <= 1e-2;
            if !sane || duration_s / dt_s > 2e6 {
                return Err(BadArgs(format!("--duration-s {duration_s} / --dt-s {dt_s}: need 0 < duration <= 60 s, 0 < dt <= 0.01 s, at most 2e6 steps")).into());
            }
            let case_idx = match case {
                None => 0,
                Some(c) => p.cases.iter().position(|x| &x.name == c).ok_or_else(|| {
                    BadArgs(format!(
                        "--case {c}: the file has cases {}",
                        p.cases
                            .iter()
                            .map(|x| x.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })?,
            };
            let b = p.build()?;
            let dir = out_dir(out, &p);
            let keep = checkpoints(cli, file, &dir, cancel)?;
            let dampers = match design.as_str() {
                "none" => Vec::new(),
                "hand" => p.hand_dampers().ok_or_else(|| {
                    BadArgs("--design hand: the file has no hand design for every damper".into())
                })?,
                "optimized" => {
                    let study = Study::run_observed(
                        &p,
                        StudySettings {
                            optimise: true,
                            pareto: false,
                            transient: false,
                        },
                        &samd_opt::study::Silent,
                        &keep,
                    )?;
                    let d = study
                        .designs
                        .iter()
                        .find(|d| d.label == "optimized")
                        .ok_or_else(|| {
                            NotAcceptable(
                                "--design optimized: the optimiser found no acceptable design"
                                    .into(),
                            )
                        })?;
                    d.dampers.clone()
                }
                other => {
                    return Err(
                        BadArgs(format!("--design {other}: use none, hand or optimized")).into(),
                    )
                }
            };
            let settings = TransientSettings {
                duration_s: *duration_s,
                dt_s: *dt_s,
                gravity_m_per_s2: p.analysis.gravity_m_per_s2,
                ..Default::default()
            };
            let r = samd_opt::transient_study::run(
                &p,
                &b,
                design,
                &dampers,
                case_idx,
                profile,
                &settings,
                *from_rest,
                &keep,
                "transient",
            )?;
            report::write_transient(&r, &b, &dir)
                .with_context(|| format!("writing results to {}", dir.display()))?;
            keep.finish()?;
            let json = report::transient_report_json(&r);
            let mut text = String::new();
            for (name, d) in &r.disks {
                text.push_str(&format!(
                    "disk {name}: mean ({:.2}, {:.2}) um, 1x major {} um, r_max {:.2} um, max from static {:.2} um at {:.0} rpm\n",
                    d.mean_x_um, d.mean_y_um, d.one_x_major_um.map_or("-".into(), |v| format!("{v:.2}")), d.r_max_um, d.max_amplitude_um, d.at_rpm
                ));
            }
            text.push_str(&format!(
                "{} steps in {:.2} s, {:.2} Newton iterations per step, {} factorisations; results in {}\n",
                r.result.steps,
                r.seconds,
                r.newton_per_step,
                r.result.factorisations,
                dir.display()
            ));
            emit(cli, &text, &json);
        }
        Command::Campbell { file, out }
        | Command::Response { file, out }
        | Command::Optimize { file, out }
        | Command::Pareto { file, out }
        | Command::Run { file, out } => {
            let (p, from_ross) = load_any(file, !cli.quiet)?;
            let settings = match cli.command {
                Command::Campbell { .. } | Command::Response { .. } => StudySettings::linear(),
                Command::Optimize { .. } => StudySettings {
                    optimise: true,
                    pareto: false,
                    transient: false,
                },
                Command::Pareto { .. } => StudySettings {
                    optimise: true,
                    pareto: true,
                    transient: false,
                },
                _ if from_ross && p.dampers.is_empty() => {
                    if !cli.quiet {
                        eprintln!("  without damper data: the model, Campbell diagram, critical speeds and unbalance response only");
                    }
                    StudySettings::linear()
                }
                _ => StudySettings::all(),
            };
            let dir = out_dir(out, &p);
            // the linear analyses take seconds: only the long jobs keep work
            let keep = if settings.optimise || settings.transient {
                checkpoints(cli, file, &dir, cancel)?
            } else {
                Checkpoints::cancellable(cancel.clone())
            };
            let progress = Progress::new(cli.quiet);
            let study = Study::run_observed(&p, settings, &progress, &keep)?;
            samd_opt::study::Observer::stage(&progress, "charts and report");
            let files = report::write_study(&study, &dir)
                .with_context(|| format!("writing results to {}", dir.display()))?;
            keep.finish()?;
            drop(progress);
            let mut text = report::text::study_text(&study, &dir);
            if !matches!(cli.command, Command::Run { .. }) {
                text.push_str(&format!("{} files written\n", files.len()));
            }
            emit(cli, &text, &report::summary(&study));
            if let Some(o) = &study.optimisation {
                if !o.optimum.feasible
                    || o.optimum.termination != samd_opt::optimise::slp::Termination::Converged
                {
                    return Err(NotAcceptable(format!(
                        "the optimiser stopped with {:?} (feasible: {}); results are written, but no acceptable optimum: relax the budget, the bounds or the limits",
                        o.optimum.termination, o.optimum.feasible
                    ))
                    .into());
                }
            }
        }
    }
    Ok(())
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
    if e.downcast_ref::<InputError>().is_some() {
        return 2;
    }
    if e.downcast_ref::<NotAcceptable>().is_some() {
        return 1;
    }
    match e.downcast_ref::<AnalysisError>() {
        Some(AnalysisError::Interrupted { .. }) => 130,
        Some(AnalysisError::Unstable { .. } | AnalysisError::TransientFailed { .. }) => 1,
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
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    let quiet = cli.quiet;
    let handler = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        if !quiet {
            eprintln!("stopping after the work in hand (Ctrl-C again to quit at once)");
        }
    });
    if let Err(e) = handler {
        eprintln!("warning: Ctrl-C will stop the run without keeping work in hand: {e}");
    }
    match pool.install(|| run(&cli, &cancel)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}
