//! Interrupted runs: a run killed part-way (SIGKILL: no chance to tidy up)
//! or stopped with Ctrl-C (SIGINT) and then resumed must give the same
//! result as a run that was never interrupted: the truth is the
//! uninterrupted run's output, compared byte for byte.

mod common;
use common::{bin, problem, succeed, temp_dir};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// Start `args --out dir` in the background.
fn start(args: &[&str], dir: &Path) -> Child {
    bin()
        .args(args)
        .arg("--out")
        .arg(dir)
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until `file` exists in the checkpoint folder (the run is part-way).
fn wait_for(dir: &Path, file: &str, child: &mut Child) {
    let path = dir.join(".checkpoint").join(file);
    let t = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before {file} was kept"
        );
        assert!(t.elapsed() < Duration::from_secs(300), "{file} never kept");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn run_to_end(args: &[&str], dir: &Path) {
    succeed(bin().args(args).arg("--out").arg(dir).arg("--quiet"));
}

/// The paper's problem with a shorter front, so the test stays short.
fn small_problem(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(problem())
        .unwrap()
        .replace("pareto_budgets = 16", "pareto_budgets = 6");
    assert!(text.contains("pareto_budgets = 6"));
    let path = dir.join("lp_small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_run_killed_part_way_resumes_to_the_same_summary() {
    let base = temp_dir("resume-run");
    let file = small_problem(&base);
    let args = ["run", file.to_str().unwrap()];
    let whole = base.join("whole");
    run_to_end(&args, &whole);

    let cut = base.join("cut");
    let mut child = start(&args, &cut);
    // killed once the first Pareto point of the free front is kept: the
    // optimiser and the rules front are done, the rest is not
    wait_for(&cut, "pareto-free-spread-budget0-start0.toml", &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !cut.join("summary.json").exists(),
        "a killed run writes no summary"
    );
    let files = ["summary.json", "pareto.csv", "response_static.csv"];
    resume_to_the_same(&args, &whole, &cut, &files);
    assert!(
        !cut.join(".checkpoint").exists(),
        "a finished run leaves no kept work"
    );
}

// Truth: the uninterrupted run's outputs, byte for byte. The baseline's
// and the hand design's transient checks run beside the optimisers: a run
// stopped with Ctrl-C once a check has kept its second stretch of history,
// before the run-up optimiser has kept its first start, stops both sides,
// says what it kept, and its resume continues the checks from their
// snapshots and the optimisers from their kept starts.
#[test]
fn a_run_stopped_while_the_checks_run_beside_the_optimisers_resumes_to_the_same_outputs() {
    let base = temp_dir("resume-beside");
    let file = small_problem(&base);
    // two threads whatever the machine: with one, the join runs the
    // optimisers to their end before the checks begin
    let args = ["run", file.to_str().unwrap(), "--threads", "2"];
    let whole = base.join("whole");
    run_to_end(&args, &whole);

    let cut = base.join("cut");
    let mut child = start(&args, &cut);
    wait_for(&cut, "transient-baseline-constant-seg1.bin", &mut child);
    let kept = cut.join(".checkpoint");
    let optimisers_on = !kept.join("run-up-start0.toml").exists();
    ctrl_c(child);
    assert!(optimisers_on, "stopped beside the optimisers");
    assert!(
        !cut.join("summary.json").exists(),
        "a stopped run writes no summary"
    );
    let files = [
        "summary.json",
        "pareto.csv",
        "transient_baseline_constant_2820_rpm.csv",
        "transient_hand_run_up.csv",
        "run_up.csv",
        "run_up_rates.csv",
    ];
    resume_to_the_same(&args, &whole, &cut, &files);
}

#[test]
fn a_transient_stopped_with_ctrl_c_says_what_it_kept_and_resumes_exactly() {
    let base = temp_dir("resume-transient");
    let p = problem();
    let args = hand_transient(p.to_str().unwrap());
    let whole = base.join("whole");
    run_to_end(&args, &whole);

    let cut = base.join("cut");
    interrupt_part_way(&args, &cut);

    // a resume of a different command is refused, and keeps the work
    let mut other = args.to_vec();
    other[5] = "13";
    other.push("--resume");
    let refused = bin().args(&other).arg("--out").arg(&cut).output().unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("different input"));

    resume_and_compare(&args, &whole, &cut, "transient_hand_constant_2800_rpm.csv");
}

// Truth: the uninterrupted run. A run-up keeps its Jacobian over 1 rad/s
// of speed (a modified Newton), so a resumed run must rebuild it at the
// speed the kept state's factorisation was made at, not where it resumes:
// at the resumed speed the steps part within Newton's tolerance and the
// chaotic run drifts (an LPC peak 447.09 against 443.40 um before the fix).
#[test]
fn a_transient_run_up_stopped_with_ctrl_c_resumes_exactly() {
    let base = temp_dir("resume-run-up");
    let p = problem();
    let args = [
        "transient",
        p.to_str().unwrap(),
        "--run-up",
        "2000:4500",
        "--duration-s",
        "12",
        "--design",
        "hand",
        "--no-step-check",
    ];
    let whole = base.join("whole");
    run_to_end(&args, &whole);
    let cut = base.join("cut");
    interrupt_part_way(&args, &cut);
    resume_and_compare(&args, &whole, &cut, "transient_hand_run_up.csv");
}

// Truth: the uninterrupted run. The kept files are not flushed to disk,
// so a system crash may leave one torn: here a kept stretch of history
// with a block of zeros in it (its length unchanged, as a crash can leave
// a file whose blocks were never written) and the run's snapshot cut
// short. The resume must refuse both and give the uninterrupted run's
// history, not one with the zeros in it.
#[test]
fn a_transient_resumed_over_torn_kept_files_refuses_them_and_is_exact() {
    let base = temp_dir("resume-torn");
    let p = problem();
    let mut args = hand_transient(p.to_str().unwrap()).to_vec();
    args.push("--no-step-check");
    let whole = base.join("whole");
    run_to_end(&args, &whole);
    let cut = base.join("cut");
    interrupt_part_way(&args, &cut);
    let kept = cut.join(".checkpoint");
    let segment = kept.join("transient-seg1.bin");
    let mut bytes = std::fs::read(&segment).unwrap();
    let n = bytes.len();
    bytes[n / 4..n / 2].fill(0);
    std::fs::write(&segment, bytes).unwrap();
    resume_and_compare(&args, &whole, &cut, "transient_hand_constant_2800_rpm.csv");

    // the same with the snapshot cut short (the segments whole)
    let cut = base.join("cut-snapshot");
    interrupt_part_way(&args, &cut);
    let snapshot = cut.join(".checkpoint").join("transient.toml");
    let bytes = std::fs::read(&snapshot).unwrap();
    std::fs::write(&snapshot, &bytes[..bytes.len() - 30]).unwrap();
    resume_and_compare(&args, &whole, &cut, "transient_hand_constant_2800_rpm.csv");
}

/// The hand design's 12 s transient at 2800 rpm of the problem `p`.
fn hand_transient(p: &str) -> [&str; 8] {
    [
        "transient",
        p,
        "--speed-rpm",
        "2800",
        "--duration-s",
        "12",
        "--design",
        "hand",
    ]
}

/// Resume `args` in `cut`: each of `files` the same bytes as the
/// uninterrupted run's in `whole`.
fn resume_to_the_same(args: &[&str], whole: &Path, cut: &Path, files: &[&str]) {
    let mut resumed = args.to_vec();
    resumed.push("--resume");
    run_to_end(&resumed, cut);
    for f in files {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
            "{f} differs after the resume"
        );
    }
}

/// Stop `child` with Ctrl-C: it must exit with 130 and say what it kept
/// and how to resume.
fn ctrl_c(child: Child) {
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("kept") && stderr.contains("--resume") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

/// Start `args` into `cut`, stop it with Ctrl-C once its fourth history
/// segment is kept, and check it says what it kept and wrote no result.
fn interrupt_part_way(args: &[&str], cut: &Path) {
    let mut child = start(args, cut);
    wait_for(cut, "transient-seg3.bin", &mut child);
    ctrl_c(child);
    assert!(!cut.join("transient.json").exists());
}

/// Resume `args` in `cut`: its transient.json (but the wall time) and its
/// history `csv` the same as the uninterrupted run's in `whole`.
fn resume_and_compare(args: &[&str], whole: &Path, cut: &Path, csv: &str) {
    let mut resumed = args.to_vec();
    resumed.push("--resume");
    run_to_end(&resumed, cut);
    let figures = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("transient.json")).unwrap())
                .unwrap();
        // wall time is the one thing allowed to differ
        v.as_object_mut().unwrap().remove("seconds");
        v
    };
    assert_eq!(figures(whole), figures(cut));
    assert_eq!(
        std::fs::read(whole.join(csv)).unwrap(),
        std::fs::read(cut.join(csv)).unwrap()
    );
}
