//! End-to-end tests of the built binary, each in its own temporary folder.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_samd-opt"))
}

fn problem() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("samd-opt-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn run_writes_the_summary_and_tables() {
    let dir = temp_dir("run");
    let out = bin()
        .args(["run", problem().to_str().unwrap(), "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("critical speeds") && stdout.contains("objective"),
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
    let f = summary["natural_frequencies_hz"].as_array().unwrap();
    assert!(f.len() >= 8 && f.windows(2).all(|w| w[0].as_f64() <= w[1].as_f64()));
    let crit = summary["critical_speeds"].as_array().unwrap();
    assert!(
        crit.iter().any(|c| c["whirl"] == "forward")
            && crit.iter().any(|c| c["whirl"] == "backward")
    );
    for case in ["static", "couple"] {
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
    // no temporary files left behind
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
}

#[test]
fn summary_is_identical_with_one_or_two_threads() {
    let read = |threads: &str| {
        let dir = temp_dir(&format!("threads{threads}"));
        let out = bin()
            .args([
                "run",
                problem().to_str().unwrap(),
                "--quiet",
                "--threads",
                threads,
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(out.status.success());
        std::fs::read(dir.join("summary.json")).unwrap()
    };
    assert_eq!(read("1"), read("2"));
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
    let out = bin()
        .args(["run", file.to_str().unwrap(), "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:39:") && err.contains("disks[1].node = 9") && err.contains("1..7"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(!out_dir.exists());
}
