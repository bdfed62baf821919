//! The samd-opt binary: parse the command line, call the library, map
//! errors to exit codes (0 success, 1 result not acceptable, 2 bad input or
//! failure to run).

mod cli;

use anyhow::Context;
use clap::Parser;
use cli::{Cli, Command, Format};
use samd_opt::input::Problem;
use samd_opt::study::{Study, StudySettings};
use samd_opt::{report, AnalysisError, InputError};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn out_dir(out: &Option<PathBuf>, problem: &Problem) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| Path::new("results").join(&problem.name))
}

fn load(file: &Path) -> anyhow::Result<Problem> {
    Ok(Problem::from_file(file)?)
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

fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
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
        Command::Campbell { file, out }
        | Command::Response { file, out }
        | Command::Optimize { file, out }
        | Command::Pareto { file, out }
        | Command::Run { file, out } => {
            let p = load(file)?;
            let settings = match cli.command {
                Command::Campbell { .. } | Command::Response { .. } => StudySettings::linear(),
                Command::Optimize { .. } => StudySettings {
                    optimise: true,
                    pareto: false,
                },
                _ => StudySettings::all(),
            };
            let study = Study::run(&p, settings)?;
            let dir = out_dir(out, &p);
            let files = report::write_study(&study, &dir)
                .with_context(|| format!("writing results to {}", dir.display()))?;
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
        Some(AnalysisError::Unstable { .. }) => 1,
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
    match pool.install(|| run(&cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}
