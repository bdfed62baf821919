//! End-to-end tests of the built binary, each in its own temporary folder.

mod common;
use common::{bin, problem, succeed, temp_dir};
use std::path::Path;

/// Run the binary with `args` and `--out dir`.
fn run_out(args: &[&str], dir: &Path) -> std::process::Output {
    bin().args(args).arg("--out").arg(dir).output().unwrap()
}

/// One full run of lp_rotor (two threads, SVG and PNG charts) shared by
/// the tests that read it: its folder and what it printed.
fn full_run() -> &'static (std::path::PathBuf, std::process::Output) {
    static RUN: std::sync::OnceLock<(std::path::PathBuf, std::process::Output)> =
        std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = temp_dir("full-run");
        let out = run_out(
            &[
                "run",
                problem().to_str().unwrap(),
                "--threads",
                "2",
                "--charts",
                "both",
            ],
            &dir,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        (dir, out)
    })
}

#[test]
fn run_writes_the_summary_and_tables() {
    let (dir, out) = full_run();
    let dir = dir.as_path();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("critical speeds") && stdout.contains("VERDICT"),
        "{stdout}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["model"]["dofs"], 56);
    assert!(summary["model"]["total_mass_kg"].as_f64().unwrap() > 3.0);
    assert_eq!(
        summary["model"]["bearing_linear_stiffness_n_per_m"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    let rest = &summary["natural_frequencies_at_rest"];
    let f = rest["damped_hz"].as_array().unwrap();
    assert!(f.len() >= 8 && f.windows(2).all(|w| w[0].as_f64() <= w[1].as_f64()));
    // |lambda| >= Im lambda, and the damping ratio ties them: wd = wn sqrt(1 - zeta^2)
    for (k, wd) in f.iter().enumerate() {
        let (wd, wn) = (
            wd.as_f64().unwrap(),
            rest["undamped_hz"][k].as_f64().unwrap(),
        );
        let zeta = rest["damping_ratios"][k].as_f64().unwrap();
        assert!(
            (wd - wn * (1.0 - zeta * zeta).sqrt()).abs() <= 1e-9 * wn,
            "mode {k}"
        );
    }
    let eig = &summary["eigenvalues"];
    assert_eq!(eig["range_hz"], 3000.0);
    assert!(
        eig["campbell"]["baseline"]["max_relative_error"]
            .as_f64()
            .unwrap()
            < 1e-9
    );
    assert!(eig["at_rest"]["method"]
        .as_str()
        .unwrap()
        .contains("refined on the full"));
    let crit = summary["critical_speeds"].as_array().unwrap();
    assert!(
        crit.iter().any(|c| c["whirl"] == "forward")
            && crit.iter().any(|c| c["whirl"] == "backward")
    );
    for case in ["static", "couple", "worst_phase"] {
        for design in ["baseline", "hand"] {
            let r = &summary["response"][case][design];
            for key in ["peak_um", "peak_rpm", "band_peak_um", "band_peak_rpm"] {
                assert!(
                    r[key].as_f64().unwrap().is_finite(),
                    "{case}.{design}.{key}"
                );
            }
        }
        let csv = std::fs::read_to_string(dir.join(format!("response_{case}.csv"))).unwrap();
        assert!(csv.starts_with("speed_rpm,baseline_node1_major_um"));
        assert!(csv.lines().next().unwrap().contains("hand_node2_major_um"));
        assert_eq!(csv.lines().count(), 1 + 1101);
    }
    let hand = summary["dampers"]["hand"].as_array().unwrap();
    for key in [
        "support",
        "node",
        "r_ohm",
        "n_turns",
        "v_volt",
        "gap_m",
        "k_m_n_per_m",
        "l0_h",
        "w_rl_rad_s",
        "w_z_rad_s",
        "k_em_n_per_m",
        "k_eq_n_per_m",
        "power_w",
        "current_a",
        "flux_density_t",
        "c_nominal_ns_per_m",
        "c_eq_ns_per_m",
    ] {
        assert!(!hand[0][key].is_null(), "dampers.hand[0].{key}");
    }
    assert!(
        summary["objective_um"]["hand"].as_f64().unwrap()
            < summary["objective_um"]["baseline"].as_f64().unwrap()
    );
    let campbell = std::fs::read_to_string(dir.join("campbell.csv")).unwrap();
    assert_eq!(campbell.lines().count(), 1 + 61);
    // the optimiser's keys
    for key in [
        "termination",
        "iterations",
        "starts",
        "starts_at_best",
        "evaluations",
        "active_constraints",
    ] {
        assert!(!summary["optimizer"][key].is_null(), "optimizer.{key}");
    }
    assert!(summary["objective_um"]["optimized"].as_f64().is_some());
    assert!(!summary["dampers"]["optimized"].is_null());
    assert_eq!(summary["pareto"].as_array().unwrap().len(), 16);
    let front: Vec<f64> = summary["pareto_without_pole_zero_rules"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["objective_um"].as_f64())
        .collect();
    assert!(
        front.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-9)),
        "the front must not rise with the budget: {front:?}"
    );
    // charts: valid SVG with the expected series, PNG signature
    for (name, series) in [
        ("campbell", 3),
        ("response_static", 6),
        ("response_couple_log", 6),
        ("pareto", 2),
        ("modes", 4),
        ("damper_hand", 2),
    ] {
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}.svg"
        );
        let lines = svg.matches("<polyline").count();
        assert!(
            lines >= series,
            "{name}.svg has {lines} polylines, expected at least {series}"
        );
        let png = std::fs::read(dir.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png");
    }
    let svg = std::fs::read_to_string(dir.join("campbell.svg")).unwrap();
    assert!(
        svg.contains("forward whirl")
            && svg.contains("backward whirl")
            && svg.contains("shaft speed (rpm)")
    );
    let report = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for needle in [
        "Campbell diagram, baseline design",
        "Unbalance response, couple case",
        "Mode shapes",
        "Damper impedance, hand design",
        "Pareto fronts",
        "Damper designs",
        "Constraint status of the hand design",
        "Against the paper",
        "Baseline damping assumption",
    ] {
        assert!(report.contains(needle), "report.html lacks {needle}");
    }
    let charts = std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert_eq!(report.matches("<svg").count(), charts, "every chart inline");
    assert!(
        charts >= 21,
        "3 Campbell, 4 response, support orbits, modes, 2 damper, Pareto, 6 transient, 3 waterfall: {charts}"
    );
    assert!(
        !report.contains("http://")
            || report.matches("http://").count() == report.matches("xmlns").count(),
        "no network references"
    );
    // no temporary files left behind
    assert!(std::fs::read_dir(dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
}

#[test]
fn optimize_and_campbell_subcommands() {
    let dir = temp_dir("optimize");
    let out = run_out(&["optimize", problem().to_str().unwrap()], &dir);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("optimizer: Converged"));
    assert!(dir.join("campbell_optimized.csv").exists() && !dir.join("pareto.csv").exists());
    let dir = temp_dir("pareto");
    let out = run_out(&["pareto", problem().to_str().unwrap(), "--quiet"], &dir);
    assert_eq!(out.status.code(), Some(0));
    let csv = std::fs::read_to_string(dir.join("pareto.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 16);
    let dir = temp_dir("response");
    let out = run_out(&["response", problem().to_str().unwrap(), "--quiet"], &dir);
    assert_eq!(out.status.code(), Some(0));
    assert!(dir.join("response_static.csv").exists() && dir.join("response_couple.svg").exists());
    let dir = temp_dir("campbell");
    let out = run_out(&["campbell", problem().to_str().unwrap(), "--quiet"], &dir);
    assert!(out.status.success() && out.stdout.is_empty());
    assert!(dir.join("campbell.csv").exists() && dir.join("campbell.svg").exists());
    let out = bin().arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for cmd in [
        "check", "design", "campbell", "response", "optimize", "pareto", "run",
    ] {
        assert!(help.contains(cmd), "--help lists {cmd}");
    }
}

// Truth: determinism. The shared run (two threads, SVG and PNG) and a
// run with one thread and SVG only write the same bytes in every file the
// second writes (summary.json, report.html, every table and SVG chart),
// whichever thread made which file; timings.json (wall times) and
// manifest.json (the PNGs listed) apart.
#[test]
fn every_file_is_identical_with_one_or_two_threads() {
    let dir = temp_dir("threads1");
    let out = run_out(
        &[
            "run",
            problem().to_str().unwrap(),
            "--quiet",
            "--threads",
            "1",
        ],
        &dir,
    );
    assert!(out.status.success());
    let mut compared = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name();
        if name == "timings.json" || name == "manifest.json" {
            continue;
        }
        assert_eq!(
            std::fs::read(dir.join(&name)).unwrap(),
            std::fs::read(full_run().0.join(&name)).unwrap(),
            "{name:?}"
        );
        compared += 1;
    }
    assert!(compared > 50, "{compared} files");
}

// Truth: what timings.json promises: every stage with its start and wall
// time, each inside the run (ended before the report began, which comes
// last), the stages that run side by side named once each.
#[test]
fn timings_give_each_stage_its_start_and_its_seconds() {
    let (dir, _) = full_run();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("timings.json")).unwrap()).unwrap();
    let stages = t["stages"].as_array().unwrap();
    let report = stages.last().unwrap();
    assert_eq!(report["stage"], "charts and report");
    let report_start = report["start_s"].as_f64().unwrap();
    for s in stages {
        let (start, seconds) = (
            s["start_s"].as_f64().unwrap(),
            s["seconds"].as_f64().unwrap(),
        );
        assert!(start >= 0.0 && seconds >= 0.0, "{s}");
        if s != report {
            assert!(
                start + seconds <= report_start + 1e-9,
                "{s} ends before the report"
            );
        }
    }
    for name in ["robust optimiser", "run-up optimiser", "Monte Carlo"] {
        let n = stages
            .iter()
            .filter(|s| s["stage"].as_str().unwrap().starts_with(name))
            .count();
        assert_eq!(n, 1, "{name}");
    }
    // each stage's end is told, not taken as the next stage's start: the
    // robust optimiser runs until its own branch's next stage (the worst
    // case) begins, though the run-up optimiser began beside it long before
    let stage = |name: &str| {
        let s = stages
            .iter()
            .find(|s| s["stage"].as_str().unwrap().starts_with(name))
            .unwrap();
        (
            s["start_s"].as_f64().unwrap(),
            s["seconds"].as_f64().unwrap(),
        )
    };
    let (robust, worst) = (stage("robust optimiser"), stage("worst case of"));
    assert!(
        robust.1 >= 0.5 * (worst.0 - robust.0),
        "the robust optimiser {robust:?} ends where the worst case {worst:?} begins"
    );
}

// Truth: the run's own printed verdict and the facts it rests on, read
// back from summary.json: the last line names report.html; the page
// opens with the verdict, draws the binding constraint (support orbits
// against eta G), and names samd-opt's version and the input's SHA-256
// as sha256sum computes it.
#[test]
fn the_report_opens_with_the_verdict_and_says_where_it_comes_from() {
    let (dir, out) = full_run();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap();
    assert!(last.ends_with("report.html"), "{last}");
    assert!(stdout.contains("VERDICT") && stdout.contains("The hand design is infeasible"));
    let report = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let verdict = report.find("id=\"verdict\"").expect("a verdict section");
    let model = report.find("<h2>Model</h2>").unwrap();
    assert!(verdict < model, "the verdict comes first");
    assert!(report.contains("id=\"support_orbits\"") && report.contains("eta G"));
    assert!(report.contains(&format!("samd-opt {}", env!("CARGO_PKG_VERSION"))));
    let sha = std::process::Command::new("sha256sum")
        .arg(problem())
        .output()
        .unwrap();
    let sha = String::from_utf8_lossy(&sha.stdout);
    let sha = sha.split_whitespace().next().unwrap();
    assert_eq!(sha.len(), 64);
    assert!(
        report.contains(sha),
        "report.html names the input's SHA-256"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["provenance"]["input_sha256"], sha);
    // the verdict's numbers are the summary's
    let base = s["objective_um"]["baseline"].as_f64().unwrap();
    let opt = s["objective_um"]["optimized"].as_f64().unwrap();
    let change = 100.0 * (opt - base) / base;
    assert!(
        stdout.contains(&format!("({change:+.1} % against the baseline)")),
        "{change}"
    );
    let f = &s["findings"];
    assert_eq!(f["hand"]["feasible"], false);
    for t in f["transients"].as_array().unwrap() {
        // the verdict follows its stated rule: a constant-speed check is
        // steady when it simulated 3 time constants 1/(zeta w) of the mode
        // before its 1x window and its envelope moved less than 5 %; a
        // 500 rpm/s run-up crosses the half-power band 2 zeta w in well
        // under one time constant and never is
        let tc = t["mode"]["time_constants"].as_f64().unwrap();
        match t["profile"]["profile"].as_str().unwrap() {
            "constant" => {
                let rule = tc >= 3.0 && t["envelope_change"].as_f64().unwrap() < 0.05;
                assert_eq!(t["steady"], rule, "{t}");
            }
            _ => {
                assert!(tc < 0.2, "{t}");
                assert_eq!(t["steady"], false, "{t}");
            }
        }
    }
    // links to the tables, relative
    assert!(
        report.contains("<a href=\"pareto.csv\">") && report.contains("<a href=\"summary.json\">")
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["holds"], "full");
}

// Truth: the full run's own bytes. A partial command given the run's
// folder is refused (exit 2) and leaves summary.json as it was; by
// default it writes a folder of its own; a second run into that folder
// with fewer chart formats leaves no stale PNG behind.
#[test]
fn a_partial_command_never_overwrites_a_full_run() {
    let (dir, _) = full_run();
    let before = std::fs::read(dir.join("summary.json")).unwrap();
    for cmd in ["campbell", "response", "optimize"] {
        let out = run_out(&[cmd, problem().to_str().unwrap()], dir);
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("holds the results of `samd-opt run`"), "{err}");
    }
    let out = run_out(
        &[
            "transient",
            problem().to_str().unwrap(),
            "--speed-rpm",
            "2000",
            "--duration-s",
            "0.01",
        ],
        dir,
    );
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), before);
    let own = temp_dir("partial");
    let out = bin()
        .current_dir(&own)
        .args(["campbell", problem().to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(own.join("results/lp_rotor-campbell/campbell.csv").exists());
    assert!(!own.join("results/lp_rotor").exists());
    let d = own.join("response");
    succeed(
        bin()
            .args([
                "response",
                problem().to_str().unwrap(),
                "--quiet",
                "--charts",
                "both",
                "--out",
            ])
            .arg(&d),
    );
    assert!(d.join("response_couple.png").exists());
    succeed(
        bin()
            .args(["response", problem().to_str().unwrap(), "--quiet", "--out"])
            .arg(&d),
    );
    let pngs = std::fs::read_dir(&d)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "png")
        })
        .count();
    assert_eq!(pngs, 0, "no stale PNG beside the new SVGs");
    // a richer command may replace a poorer one's results
    let out = run_out(&["campbell", problem().to_str().unwrap(), "--quiet"], &d);
    assert_eq!(
        out.status.code(),
        Some(2),
        "campbell over response is refused"
    );
    let help =
        String::from_utf8_lossy(&bin().args(["campbell", "--help"]).output().unwrap().stdout)
            .to_string();
    assert!(
        help.contains("results/<name>-campbell/") && help.contains("summary.json"),
        "{help}"
    );
}

// Truth: what the command line promises: --threads 0 is refused, a file
// that does not exist is named without a position.
#[test]
fn threads_zero_is_refused_and_a_missing_file_is_named_plainly() {
    let out = bin()
        .args(["check", "nosuch.toml", "--threads", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = bin().args(["check", "nosuch.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nosuch.toml: cannot read") && !err.contains("0:0"),
        "{err}"
    );
}

// Truth: the README of a clone links only what a clone has.
#[test]
fn readme_has_no_link_outside_the_repository() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    assert!(!readme.contains("../shared"));
    assert!(!readme.contains("MODEL.md"));
}

#[test]
fn check_and_design_print_the_model_and_the_paper_procedure() {
    let out = bin()
        .args(["check", problem().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("56 DOFs") && s.contains("hertz_static_equilibrium") && s.contains("disk LPT"),
        "{s}"
    );
    let out = bin()
        .args(["design", problem().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("w_RL = R/L0 = 440.00")
            && s.contains("w_RL = R/L0 = 500.00")
            && s.contains("exact c_eq"),
        "{s}"
    );
    let out = bin()
        .args(["check", problem().to_str().unwrap(), "--format", "json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dofs"], 56);
}

#[test]
fn bad_input_exits_2_naming_file_key_and_line_and_writes_nothing() {
    let dir = temp_dir("bad");
    let src = std::fs::read_to_string(problem()).unwrap();
    let bad = src.replace("node = 6", "node = 9");
    let file = dir.join("bad.toml");
    std::fs::write(&file, bad).unwrap();
    let out_dir = dir.join("out");
    let out = run_out(&["run", file.to_str().unwrap()], &out_dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:39:") && err.contains("disks[1].node = 9") && err.contains("1..7"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(!out_dir.exists());
}

/// A transient CSV's rows (every 10th step, um and N to 6 decimals) are
/// the library's history `h`.
fn assert_table_is_history(rows: &[Vec<f64>], h: &samd_opt::analysis::history::History) {
    assert_eq!(rows.len(), h.len().div_ceil(10));
    for (k, row) in rows.iter().enumerate() {
        assert!((row[0] - h.t[10 * k]).abs() <= 5e-6);
        for (c, ch) in h.channels.iter().enumerate() {
            let scale = if ch.quantity.is_force() { 1.0 } else { 1e6 };
            let v = h.values[c][10 * k] * scale;
            assert!(
                (row[2 + c] - v).abs() <= 5e-6 * 1.0001,
                "row {k} column {c}: {} vs {v}",
                row[2 + c]
            );
        }
    }
}

/// The command's run-up takes `run`'s modified Newton (README, "The
/// transient"): its Jacobian is factorised again only once the speed has
/// moved more than 1 rad/s from the one it was built at, not at every
/// step, and after the first (at the start speed) each is built 1 rad/s
/// ahead, so that it serves 2 rad/s. 2000 to 4500 rpm is 261.8 rad/s,
/// 0.131 rad/s a step of 2000: one at the start, one past its first 1 to
/// 1.131 rad/s, then one each 2 to 2.131 rad/s over the remaining 260.7
/// to 260.8, so between 2 + 260.7 / 2.131 = 124 and 2 + 260.8 / 2 = 132
/// factorisations (one more either way for the last step's rounding); at
/// every step it was 2001.
#[test]
fn the_transient_command_s_run_up_factorises_once_per_2_rad_s_of_speed() {
    let dir = temp_dir("transient-refactor");
    let path = problem();
    let o = run_out(
        &[
            "transient",
            path.to_str().unwrap(),
            "--run-up",
            "2000:4500",
            "--duration-s",
            "0.2",
            "--no-step-check",
        ],
        &dir.join("out"),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("factorisations"))
        .expect("the run's line");
    let count: usize = line
        .split(" factorisations")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("a count before \"factorisations\"");
    assert!(line.starts_with("2000 steps"), "{line}");
    assert!(
        (123..=133).contains(&count),
        "{count} factorisations: {line}"
    );
}

/// Truth: the command's --scheme is the integrator's scheme. The run's
/// table is the library's run with generalised-alpha (rho_inf 0.8, `run`'s
/// for its transients) to the table's rounding, transient.json names the
/// scheme, and the default is Wilson-theta 1.4 (the paper's).
#[test]
fn the_transient_command_integrates_with_the_scheme_asked_for() {
    let dir = temp_dir("transient-scheme");
    let args = |scheme: Option<&'static str>| {
        let mut a = vec![
            "transient",
            "--speed-rpm",
            "2680",
            "--duration-s",
            "0.05",
            "--no-step-check",
            "--format",
            "json",
        ];
        if let Some(s) = scheme {
            a.extend(["--scheme", s]);
        }
        a
    };
    let path = problem();
    let json = |scheme, out: &str| -> serde_json::Value {
        let mut a = args(scheme);
        a.insert(1, path.to_str().unwrap());
        let o = run_out(&a, &dir.join(out));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let alpha = json(Some("generalised-alpha"), "alpha");
    assert_eq!(
        alpha["scheme"],
        serde_json::json!({"generalised_alpha": 0.8})
    );
    let wilson = json(None, "wilson");
    assert_eq!(wilson["scheme"], serde_json::json!({"wilson_theta": 1.4}));
    let rows: Vec<Vec<f64>> =
        csv::Reader::from_path(dir.join("alpha/transient_baseline_constant_2680_rpm.csv"))
            .unwrap()
            .records()
            .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
            .collect();
    let p = samd_opt::Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let settings = samd_opt::TransientSettings {
        duration_s: 0.05,
        scheme: samd_opt::analysis::transient::Scheme::GeneralisedAlpha(0.8),
        gravity_m_per_s2: p.analysis.gravity_m_per_s2,
        ..Default::default()
    };
    let start = samd_opt::analysis::transient::InitialState {
        q: b.static_position(),
        v: vec![0.0; b.model.dofs()],
        f: vec![],
    };
    let profile = samd_opt::SpeedProfile::Constant(samd_opt::units::rpm_to_rad_s(2680.0));
    let res = samd_opt::simulate(&b.model, &[], &p.cases[0], &profile, &start, &settings).unwrap();
    assert_table_is_history(&rows, &res.history);
    // and the two schemes' runs differ (else the table check proves nothing)
    assert_ne!(
        alpha["disks"]["LPT"]["max_amplitude_um"],
        wilson["disks"]["LPT"]["max_amplitude_um"]
    );
}

#[test]
fn transient_subcommand_writes_its_files() {
    let dir = temp_dir("transient");
    let out = run_out(
        &[
            "transient",
            problem().to_str().unwrap(),
            "--speed-rpm",
            "2680",
            "--duration-s",
            "0.3",
            "--format",
            "json",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["rpm", "duration_s", "case", "design", "disks", "spectrum"] {
        assert!(!v[key].is_null(), "{key}");
    }
    assert!(v["seconds"].is_null(), "no wall time in transient.json");
    // the run again at half the step and from a perturbed cage angle
    let check = &v["step_check"];
    for key in [
        "dt_s",
        "value_um",
        "half_step_value_um",
        "perturbed_value_um",
        "scatter_percent",
        "change_percent",
        "tolerance_percent",
    ] {
        assert!(check[key].as_f64().unwrap().is_finite(), "step_check.{key}");
    }
    assert!(check["converged"].is_boolean() && check["figure"].is_string());
    for disk in ["LPT", "LPC"] {
        for key in [
            "mean_x_um",
            "mean_y_um",
            "one_x_major_um",
            "r_max_um",
            "max_amplitude_um",
            "at_rpm",
        ] {
            assert!(
                v["disks"][disk][key].as_f64().unwrap().is_finite(),
                "{disk}.{key}"
            );
        }
        // the static sag under gravity: the disks sit below the centre
        assert!(v["disks"][disk]["mean_y_um"].as_f64().unwrap() < -20.0);
    }
    assert!(
        dir.join("transient.json").exists()
            && dir
                .join("transient_baseline_constant_2680_rpm.csv")
                .exists()
            && dir
                .join("transient_baseline_constant_2680_rpm.svg")
                .exists()
    );
    let bad = run_out(
        &["transient", problem().to_str().unwrap(), "--run-up", "abc"],
        &dir,
    );
    assert_eq!(bad.status.code(), Some(2));
    // Truth: determinism; the same run again gives the same transient.json bytes
    let again = temp_dir("transient-again");
    let out = run_out(
        &[
            "transient",
            problem().to_str().unwrap(),
            "--speed-rpm",
            "2680",
            "--duration-s",
            "0.3",
            "--quiet",
        ],
        &again,
    );
    assert!(out.status.success());
    assert_eq!(
        std::fs::read(dir.join("transient.json")).unwrap(),
        std::fs::read(again.join("transient.json")).unwrap()
    );
}

#[test]
fn ross_files_import_export_and_run() {
    let dir = temp_dir("ross");
    let rotor = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ross/rotor_example.toml");
    // import writes a problem file that the other commands accept
    let problem_file = dir.join("rotor_example.toml");
    succeed(
        bin()
            .args(["import-ross", rotor.to_str().unwrap(), "--out"])
            .arg(&problem_file),
    );
    let text = std::fs::read_to_string(&problem_file).unwrap();
    assert!(text.starts_with("# samd-opt problem file written by `samd-opt import-ross`"));
    assert!(text.contains("rotor_example.toml (saved by ROSS"));
    // what ROSS does not save can be given with the import
    let given = dir.join("given.toml");
    succeed(
        bin()
            .args([
                "import-ross",
                rotor.to_str().unwrap(),
                "--band-rpm",
                "2000:4000",
                "--eccentricity-um",
                "5",
                "--out",
            ])
            .arg(&given),
    );
    let g = std::fs::read_to_string(&given).unwrap();
    assert!(
        g.contains("band_rpm = [2000.0, 4000.0]") && g.contains("eccentricity_um = 5.0"),
        "{g}"
    );
    let bad = bin()
        .args([
            "import-ross",
            rotor.to_str().unwrap(),
            "--band-rpm",
            "4000:2000",
            "--out",
        ])
        .arg(dir.join("bad.toml"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(!dir.join("bad.toml").exists());
    succeed(bin().args(["check"]).arg(&problem_file));
    // run reads the ROSS file itself, says what it skips, writes the summary
    let out = run_out(&["run", rotor.to_str().unwrap()], &dir.join("run"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("a ROSS rotor") && err.contains("without damper data"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/summary.json")).unwrap())
            .unwrap();
    assert!(summary["critical_speeds"].as_array().unwrap().len() >= 4);
    assert_eq!(summary["stability"]["baseline"]["stable"], true);
    // a rotor that goes unstable (ROSS's compressor: cross-coupled seals) is
    // analysed, and the instability reported with its onset, not refused
    let compressor =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ross/compressor_example.toml");
    let out = run_out(
        &["run", compressor.to_str().unwrap(), "--quiet"],
        &dir.join("compressor"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("compressor/summary.json")).unwrap(),
    )
    .unwrap();
    let st = &summary["stability"]["baseline"];
    assert_eq!(st["stable"], false);
    assert!(st["onset_rpm"].as_f64().unwrap() > 1000.0);
    // export: dampers are refused unless left out on purpose
    let out = bin()
        .args(["export-ross", problem().to_str().unwrap(), "--out"])
        .arg(dir.join("lp.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--without-dampers"));
    assert!(!dir.join("lp.toml").exists());
    succeed(
        bin()
            .args([
                "export-ross",
                problem().to_str().unwrap(),
                "--without-dampers",
                "--out",
            ])
            .arg(dir.join("lp.toml")),
    );
    succeed(bin().args(["check"]).arg(dir.join("lp.toml")));
}

/// The paper's problem with `edit` applied to its text, in `dir`.
fn edited_problem(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let text = std::fs::read_to_string(problem()).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit must change the problem");
    let path = dir.join(name);
    std::fs::write(&path, edited).unwrap();
    path
}

// Truth: the paper's design rules, recomputed here from the file's numbers
// (L0 given, w_RL = R / L0, k_m = zeta sqrt(k_s / m) w_RL, k_EM = -2 V^2 /
// (R G^2 w_RL)): at ten times the LPC voltage k_m + k_EM < 0. The verdict
// is a result: the run writes everything, the baseline's results equal
// those of the unchanged problem (the baseline has no damper), and exits 1.
#[test]
fn an_unstable_hand_design_is_a_verdict_written_with_the_results() {
    let dir = temp_dir("verdict");
    let file = edited_problem(&dir, "unstable.toml", |t| {
        t.replacen("v_volt = 0.2\n", "v_volt = 2.0\n", 1)
    });
    let out = run_out(&["response", file.to_str().unwrap()], &dir.join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("results are written") && err.contains("LPC") && !err.contains("panicked"),
        "{err}"
    );
    let read = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let s = read(&dir.join("out"));
    let v = &s["verdicts"]["hand"];
    assert_eq!(v["verdict"], "non_positive_static_stiffness");
    assert_eq!(v["damper"], "LPC");
    let (r, l0, v_volt, g) = (1.1, 2.5e-3, 2.0, 0.5e-3);
    let w_rl = r / l0;
    let k_m = 0.0043 * (300e3f64 / 0.287).sqrt() * w_rl;
    let k_eq = k_m - 2.0 * v_volt * v_volt / (r * g * g * w_rl);
    let got = v["k_eq_n_per_m"].as_f64().unwrap();
    assert!(
        k_eq < 0.0 && (got - k_eq).abs() < 1e-9 * k_eq.abs(),
        "{got} vs {k_eq}"
    );
    assert_eq!(s["verdicts"]["baseline"]["verdict"], "stable");
    // the baseline's results are there, and are those of the unchanged problem
    let plain = dir.join("plain");
    succeed(
        bin()
            .args(["response", problem().to_str().unwrap(), "--quiet", "--out"])
            .arg(&plain),
    );
    let p = read(&plain);
    for key in ["critical_speeds", "natural_frequencies_at_rest"] {
        assert_eq!(s[key], p[key], "{key}");
    }
    for case in ["static", "couple", "worst_phase"] {
        assert_eq!(
            s["response"][case]["baseline"],
            p["response"][case]["baseline"]
        );
    }
    assert!(dir.join("out/response_static.csv").exists() && dir.join("out/report.html").exists());
}

// Truth: the air gap itself. A passive LPT damper (no voltage) with a
// 70 um gap, a little above its support's static sag, lets the support
// reach the gap within the first revolutions at the critical speed; the
// hand design's runs stop there, at the first recorded instant whose
// support orbit radius, read back from the history CSV, is the gap (to
// the CSV's rounding). The baseline's runs go to their end, and everything
// is written before the exit code says the result is not acceptable.
#[test]
fn a_transient_that_reaches_an_air_gap_keeps_its_history_and_the_other_designs() {
    let dir = temp_dir("airgap");
    let file = edited_problem(&dir, "airgap.toml", |t| {
        t.replacen(
            "v_volt = 0.242\ngap_mm = 0.5\n",
            "v_volt = 0.0\ngap_mm = 0.07\n",
            1,
        )
        .replace("pareto_budgets = 16", "pareto_budgets = 2")
        .replace("starts = 8", "starts = 2")
    });
    // without the file's run-up profile (its study is not what this test is
    // about): the run-up check then crosses the band in 2 s
    let text = std::fs::read_to_string(&file).unwrap();
    let (a, b) = (
        text.find("\n[run_up]").unwrap(),
        text.find("\n[design]").unwrap(),
    );
    std::fs::write(&file, format!("{}{}", &text[..a], &text[b..])).unwrap();
    let out = run_out(
        &["run", file.to_str().unwrap(), "--quiet"],
        &dir.join("out"),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("air gap") && err.contains("results are written"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    for profile in ["constant_speed", "run_up"] {
        // a constant-speed check at each forward critical speed: the first
        let t = match profile {
            "constant_speed" => &s["transient"][profile][0],
            _ => &s["transient"][profile],
        };
        assert_eq!(t["baseline"]["outcome"]["status"], "completed", "{profile}");
        assert!(
            t["baseline"]["disks"]["LPT"]["max_amplitude_um"]
                .as_f64()
                .unwrap()
                > 0.0
        );
        let o = &t["hand"]["outcome"];
        assert_eq!(
            (&o["status"], &o["limit"], &o["element"]),
            (
                &serde_json::json!("stopped"),
                &serde_json::json!("air_gap"),
                &serde_json::json!("LPT")
            ),
            "{profile}: {o}"
        );
    }
    let first = &s["transient"]["constant_speed"][0];
    let stop = first["hand"]["outcome"]["time_s"].as_f64().unwrap();
    let rpm = first["rpm"].as_f64().unwrap();
    // every 10th step is written, and the instant of the stop
    let read = |name: &str| {
        let mut r = csv::Reader::from_path(dir.join("out").join(name)).unwrap();
        let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        let rows: Vec<Vec<f64>> = r
            .records()
            .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
            .collect();
        (head, rows)
    };
    let (head, rows) = read(&format!("transient_hand_constant_{rpm:.0}_rpm.csv"));
    let (sx, sy) = (
        head.iter().position(|h| h == "support_LPT_x_um").unwrap(),
        head.iter().position(|h| h == "support_LPT_y_um").unwrap(),
    );
    let radius: Vec<f64> = rows.iter().map(|r| r[sx].hypot(r[sy])).collect();
    let last = rows.last().unwrap();
    // the history ends at the stop, where the orbit has reached the gap
    assert!(
        stop > 0.0 && stop < 0.5 && (last[0] - stop).abs() < 1e-5,
        "{stop} {}",
        last[0]
    );
    assert!(radius[radius.len() - 1] >= 70.0 - 1e-4, "{radius:?}");
    assert!(radius[..radius.len() - 1].iter().all(|r| *r < 70.0));
    let (base_head, base_rows) = read(&format!("transient_baseline_constant_{rpm:.0}_rpm.csv"));
    assert_eq!(
        base_head.len(),
        head.len() - 4,
        "the baseline has no damper forces"
    );
    // the check lasts five time constants of the baseline's mode there
    let duration = s["findings"]["transients"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["design"] == "baseline" && t["profile"]["profile"] == "constant")
        .unwrap()["duration_s"]
        .as_f64()
        .unwrap();
    let dt = samd_opt::study::transient_run::CHECK_DT_S;
    let steps = (duration / dt).round() as usize;
    assert_eq!(
        base_rows.len(),
        1 + steps / 10,
        "{duration} s at {dt} s, every 10th step"
    );
}

// Truth: the CSV grammar, read back by the csv crate's reader; and the
// library's own history of the same run, which the CSV must hold to its
// printed rounding. The names hold a comma, quotes and `_m`, which must
// reach the header whole and unaltered.
#[test]
fn csv_round_trip_with_names_holding_commas_quotes_and_underscore_m() {
    let dir = temp_dir("csv-names");
    let file = edited_problem(&dir, "names.toml", |t| {
        t.replacen(
            "name = \"LPT\"                   # low-pressure turbine",
            "name = \"LPT, turbine\"",
            1,
        )
        .replacen(
            "name = \"LPC\"                   # low-pressure compressor",
            "name = \"m_rear\"",
            1,
        )
        .replace(
            "[[supports]]\nname = \"LPT\"",
            "[[supports]]\nname = 'say \"x\"'",
        )
        .replace("support = \"LPT\"", "support = 'say \"x\"'")
    });
    let out = run_out(
        &[
            "transient",
            file.to_str().unwrap(),
            "--speed-rpm",
            "2680",
            "--duration-s",
            "0.05",
            "--quiet",
        ],
        &dir.join("t"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r =
        csv::Reader::from_path(dir.join("t/transient_baseline_constant_2680_rpm.csv")).unwrap();
    let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    for h in [
        "disk_LPT, turbine_x_um",
        "disk_m_rear_y_um",
        "support_say \"x\"_x_um",
        "contact_LPC_fx_n",
    ] {
        assert!(head.iter().any(|x| x == h), "{h} not in {head:?}");
    }
    let rows: Vec<Vec<f64>> = r
        .records()
        .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    // the same run through the library
    let p = samd_opt::Problem::from_file(&file).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let n = b.model.dofs();
    let settings = samd_opt::TransientSettings {
        duration_s: 0.05,
        gravity_m_per_s2: p.analysis.gravity_m_per_s2,
        ..Default::default()
    };
    let start = samd_opt::analysis::transient::InitialState {
        q: b.static_position(),
        v: vec![0.0; n],
        f: vec![],
    };
    let profile = samd_opt::SpeedProfile::Constant(samd_opt::units::rpm_to_rad_s(2680.0));
    let res = samd_opt::simulate(&b.model, &[], &p.cases[0], &profile, &start, &settings).unwrap();
    assert_table_is_history(&rows, &res.history);
    // a response table with the support's name in its columns
    let out = run_out(
        &["response", file.to_str().unwrap(), "--quiet"],
        &dir.join("r"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r = csv::Reader::from_path(dir.join("r/response_static.csv")).unwrap();
    let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert!(
        head.iter().any(|x| x == "hand_support_say \"x\"_major_um"),
        "{head:?}"
    );
    assert!(r.records().all(|x| x.unwrap().len() == head.len()));
}

/// lp_rotor without the pole/zero rules, its budget at the fronts' 14th
/// grid budget (on the plateau): the file and the budget.
fn plateau_problem(dir: &Path) -> (std::path::PathBuf, f64) {
    let budget = samd_opt::optimise::pareto::budgets(0.001, 10.0, 16)[13];
    let file = edited_problem(dir, "plateau.toml", |t| {
        t.replacen(
            "[optimizer]\n",
            &format!("[optimizer]\npower_budget_w = {budget:?}\n"),
            1,
        )
        .replacen("pole_zero_rules = true", "pole_zero_rules = false", 1)
    });
    (file, budget)
}

// Truth: the files' own figures. Without the pole/zero rules and with the
// problem's budget at the front's 14th grid budget (2.93 W, above the
// front's plateau at 2.77 W, where the budget does not bind), the front's
// point there and the optimiser's optimum are the same peak to the
// solver's tolerance at powers apart by more than the 1e-5 either meets
// the budget to (review15: 2.7708 W against 2.7711 W). That point, and no
// other, carries a note in pareto.json, summary.json and report.html that
// names both powers and both peaks as the files give them, and says the
// peaks agree within the solver's tolerance exactly when they do.
#[test]
fn at_the_problem_s_budget_the_front_s_point_says_why_its_power_is_not_the_optimiser_s() {
    let dir = temp_dir("budget-note");
    let (file, budget) = plateau_problem(&dir);
    let out_dir = dir.join("out");
    succeed(
        bin()
            .args(["pareto", file.to_str().unwrap(), "--quiet", "--out"])
            .arg(&out_dir),
    );
    let read = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out_dir.join(name)).unwrap()).unwrap()
    };
    let (fronts, summary) = (read("pareto.json"), read("summary.json"));
    let o = &summary["optimizer"];
    let (pq, jq) = (
        o["power_w"].as_f64().unwrap(),
        o["objective_um"].as_f64().unwrap(),
    );
    let points = fronts["with_rules"].as_array().unwrap();
    assert_eq!(summary["pareto"].as_array().unwrap(), points);
    let mut noted = 0;
    for p in points {
        let note = p.get("note").and_then(|n| n.as_str());
        if p["power_budget_w"].as_f64() != Some(budget) {
            assert!(note.is_none(), "{p}");
            continue;
        }
        let (pp, jp) = (
            p["power_w"].as_f64().unwrap(),
            p["objective_um"].as_f64().unwrap(),
        );
        assert!((pp - pq).abs() > 1e-5 * pp.max(pq), "{pp} W against {pq} W");
        let note = note.expect("the point at the problem's budget explains its power");
        for figure in [
            format!("{pq:.6} W"),
            format!("{pp:.6} W"),
            format!("{jq:.6} um"),
            format!("{jp:.6} um"),
        ] {
            assert!(note.contains(&figure), "{figure} in {note}");
        }
        let same = (jp - jq).abs() <= 1e-6 * jp.min(jq);
        assert!(same, "lp_rotor's plateau: {jp} um against {jq} um");
        assert_eq!(
            note.contains("within the solver's tolerance"),
            same,
            "{note}"
        );
        let report = std::fs::read_to_string(out_dir.join("report.html")).unwrap();
        assert!(report.contains("more power no longer lowers the peak"));
        noted += 1;
    }
    assert_eq!(noted, 1);
    assert!(fronts["without_pole_zero_rules"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| p.get("note").is_none()));
}

// Truth: the definition of the budgets the fronts form: 16 log-spaced over
// 1.0-1.01 W are (1.01)^(1/15) - 1 = 6.6e-4 apart, under the 0.1 % a fold
// is located to. Only the fronts form them: `optimize` (one budget, the
// problem's) and `response` take the file; `pareto` and `run`, which
// build fronts, refuse it before writing anything, naming the key and its
// line; `check`, which vouches for the file to `run`, refuses it too.
#[test]
fn close_pareto_budgets_are_refused_only_where_fronts_are_built() {
    let dir = temp_dir("close-budgets");
    let file = edited_problem(&dir, "close.toml", |t| {
        t.replacen(
            "pareto_power_w = [0.001, 10.0]",
            "pareto_power_w = [1.0, 1.01]",
            1,
        )
    });
    let file = file.to_str().unwrap();
    let step = 1.01f64.powf(1.0 / 15.0) - 1.0;
    assert!(step < samd_opt::input::MIN_BUDGET_STEP, "{step}");
    for cmd in ["optimize", "response"] {
        let out = run_out(&[cmd, file, "--quiet"], &dir.join(cmd));
        assert_eq!(
            out.status.code(),
            Some(0),
            "{cmd}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(dir.join("optimize/campbell_optimized.csv").exists());
    assert!(!dir.join("optimize/pareto.csv").exists());
    for cmd in ["pareto", "run", "check"] {
        let out_dir = dir.join(cmd);
        let out = match cmd {
            "check" => bin().args([cmd, file]).output().unwrap(),
            _ => run_out(&[cmd, file, "--quiet"], &out_dir),
        };
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("close.toml:189:") && err.contains("optimizer.pareto_power_w"),
            "{cmd}: {err}"
        );
        assert!(!out_dir.exists(), "{cmd} wrote {}", out_dir.display());
    }
}

// Truth: the same definition as above, asked of the library: a caller of
// `Study::run` whose problem forms fronts with budgets 6.6e-4 apart is
// refused with the key named (no file, so no line), before any work; the
// same problem without fronts (`Plan::Optimize`) is studied.
#[test]
fn close_pareto_budgets_are_refused_by_the_library_where_fronts_are_built() {
    let dir = temp_dir("close-budgets-lib");
    let file = edited_problem(&dir, "close.toml", |t| {
        t.replacen(
            "pareto_power_w = [0.001, 10.0]",
            "pareto_power_w = [1.0, 1.01]",
            1,
        )
    });
    let problem = samd_opt::Problem::from_file(&file).unwrap();
    let Err(err) = samd_opt::study::Study::run(&problem, samd_opt::study::Plan::Pareto) else {
        panic!("not refused")
    };
    match &err {
        samd_opt::error::StudyError::Input(e) => {
            assert_eq!(e.key, "optimizer.pareto_power_w", "{err}");
            assert!(e.message.contains("6.6"), "{err}");
        }
        other => panic!("{other}"),
    }
    assert!(samd_opt::study::Study::run(&problem, samd_opt::study::Plan::Optimise).is_ok());
}

// Truth: the note's definition. At the plateau's budget above (the
// budget does not bind, the powers differ), the front's point and an
// optimum whose peak lies ten solver tolerances above or below the
// point's are two different local optima, the lower peak named as the
// better; a tenth of a tolerance apart they are one optimum at two powers.
#[test]
fn peaks_apart_by_more_than_the_solver_s_tolerance_are_two_different_optima() {
    let dir = temp_dir("two-optima");
    let (file, _) = plateau_problem(&dir);
    let problem = samd_opt::Problem::from_file(&file).unwrap();
    let study = samd_opt::study::Study::run(&problem, samd_opt::study::Plan::Pareto).unwrap();
    let o = study.optimisation.expect("the plan optimises");
    let point = o
        .pareto
        .iter()
        .find(|p| o.at_problem_budget(p))
        .expect("a grid budget is the problem's");
    let tolerance = samd_opt::optimise::slp::SlpSettings::default().tolerance;
    let peak = point.optimum.objective_m;
    for (factor, wording) in [
        (
            1.0 + 10.0 * tolerance,
            Some("the front's point has the lower peak"),
        ),
        (
            1.0 - 10.0 * tolerance,
            Some("the optimiser's design has the lower peak"),
        ),
        (1.0 + 0.1 * tolerance, None),
    ] {
        let mut other = o.clone();
        other.optimum.objective_m = peak * factor;
        let note = other.budget_point_note(point).expect("the powers differ");
        let two = note.contains("two different local optima");
        assert_eq!(two, wording.is_some(), "{factor}: {note}");
        assert_eq!(
            !two,
            note.contains("within the solver's tolerance"),
            "{note}"
        );
        if let Some(w) = wording {
            assert!(note.contains(w), "{w} in {note}");
        }
    }
}
