//! ROSS's own results for rotors saved by ROSS (tests/ross/, made by
//! tests/ross/make_fixtures.py with ross-rotordynamics 2.3): samd-opt reads
//! the same files and must find the same natural frequencies (0.1 %) and
//! unbalance response (1 %). The truth is ROSS's computation, recorded in
//! the .results.json files, not samd-opt's.

use samd_opt::analysis::modal::modes_at;
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::LinearSystem;
use samd_opt::input::{ross, Problem};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ross")
}

fn fixture(name: &str) -> (PathBuf, serde_json::Value) {
    let path = ["toml", "json"]
        .iter()
        .map(|e| dir().join(format!("{name}.{e}")))
        .find(|p| p.exists())
        .unwrap();
    let results = serde_json::from_str(
        &std::fs::read_to_string(dir().join(format!("{name}.results.json"))).unwrap(),
    )
    .unwrap();
    (path, results)
}

fn import(path: &Path) -> Problem {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(ross::is_ross(&text));
    ross::problem(&text, &path.display().to_string(), "fixture")
        .unwrap()
        .0
}

fn f64s(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// The largest relative difference between each lateral mode ROSS found
/// at each speed and the nearest of `sys`'s modes (damped frequency).
fn worst_frequency_deviation(name: &str, sys: &LinearSystem, results: &serde_json::Value) -> f64 {
    let mut worst = 0.0f64;
    for at in results["modes"].as_array().unwrap() {
        let w = f64s(&at["speed_rad_s"]);
        let ours = modes_at(sys, w).unwrap();
        for m in at["modes"].as_array().unwrap() {
            let wd = f64s(&m["wd_rad_s"]);
            let (best, dev) = ours
                .modes
                .iter()
                .map(|o| (o.frequency_rad_s, (o.frequency_rad_s / wd - 1.0).abs()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            println!("{name} at {w:.1} rad/s: ROSS {wd:.4}, samd-opt {best:.4} ({dev:.2e})");
            worst = worst.max(dev);
        }
    }
    worst
}

/// Every lateral mode ROSS found at each speed has a samd-opt mode within
/// `tol` (relative damped frequency); returns the worst deviation.
fn natural_frequencies_match(name: &str, tol: f64) -> f64 {
    let (path, results) = fixture(name);
    let p = import(&path);
    let built = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(built.model, vec![]).unwrap();
    let worst = worst_frequency_deviation(name, &sys, &results);
    assert!(
        worst < tol,
        "{name}: worst natural frequency deviation {worst:.3e}"
    );
    worst
}

/// The unbalance response at ROSS's speeds: x and y amplitudes at the disks
/// within `tol` of ROSS's (relative to the larger of the two).
fn unbalance_matches(name: &str, tol: f64) -> f64 {
    let (path, results) = fixture(name);
    let p = import(&path);
    let built = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(built.model, vec![]).unwrap();
    assert!(
        (results["eccentricity_m"].as_f64().unwrap() - ross::ASSUMED_ECCENTRICITY_UM * 1e-6).abs()
            < 1e-15
    );
    let mut worst = 0.0f64;
    for at in results["unbalance"].as_array().unwrap() {
        let w = f64s(&at["speed_rad_s"]);
        let r = response_at(&sys, &p.cases, w).unwrap();
        for (node, v) in at["nodes"].as_object().unwrap() {
            let n: usize = node.parse().unwrap();
            let node = built.input_nodes[n];
            let rx = (f64s(&v["x_re"]).powi(2) + f64s(&v["x_im"]).powi(2)).sqrt();
            let ry = (f64s(&v["y_re"]).powi(2) + f64s(&v["y_im"]).powi(2)).sqrt();
            let (ox, oy) = (r[(4 * node, 0)].norm(), r[(4 * node + 1, 0)].norm());
            let scale = rx.max(ry);
            let dev = ((ox - rx).abs().max((oy - ry).abs())) / scale;
            println!("{name} at {w:.1} rad/s node {n}: ROSS ({rx:.4e}, {ry:.4e}) samd-opt ({ox:.4e}, {oy:.4e}) ({dev:.2e})");
            worst = worst.max(dev);
        }
    }
    assert!(worst < tol, "{name}: worst unbalance deviation {worst:.3e}");
    worst
}

#[test]
fn ross_example_rotor() {
    // constant coefficients: the same element matrices as ROSS, to round-off
    natural_frequencies_match("rotor_example", 1e-6);
    unbalance_matches("rotor_example", 1e-6);
}

#[test]
fn critical_speeds_of_the_ross_example() {
    // ROSS iterates its critical speeds to rtol = 0.5 %; each lateral one
    // inside the Campbell range has one of samd-opt's within that
    let (path, results) = fixture("rotor_example");
    let p = import(&path);
    let top = p.analysis.campbell.to_rad_s;
    let study = samd_opt::study::Study::run(&p, samd_opt::study::Plan::Linear).unwrap();
    let ours: Vec<f64> = study.designs[0]
        .critical_speeds
        .iter()
        .map(|c| c.speed_rad_s)
        .collect();
    let other: Vec<f64> = results["non_lateral_wn_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(f64s)
        .collect();
    // torsional and axial criticals (speed-independent) are not lateral
    let theirs: Vec<f64> = results["critical_speeds_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(f64s)
        .filter(|&w| w < 0.95 * top && other.iter().all(|o| (o / w - 1.0).abs() > 1e-6))
        .collect();
    assert!(theirs.len() >= 6, "{theirs:?}");
    for w in theirs {
        let dev = ours
            .iter()
            .map(|o| (o / w - 1.0).abs())
            .fold(f64::INFINITY, f64::min);
        println!("ROSS critical speed {w:.3} rad/s: nearest samd-opt deviation {dev:.2e}");
        assert!(
            dev < 5e-3,
            "ROSS critical speed {w} rad/s: samd-opt's nearest is {dev:.3e} away; ours {ours:?}"
        );
    }
}

#[test]
fn ross_compressor_with_speed_dependent_bearings_and_seals() {
    natural_frequencies_match("compressor_example", 1e-3);
    unbalance_matches("compressor_example", 1e-2);
}

// Truth: ROSS's own eigenvalues (its full first-order model) of its
// compressor example, recorded in the fixture: heavy, speed-dependent and
// cross-coupled bearing and seal damping (log decrements 0.6 to 7.7).
// Through the commands' path (the study's range, estimates refined on the
// full model) every lateral mode ROSS lists at each speed inside its tables
// has a samd-opt mode with its log decrement within 0.1 % and its damped
// frequency within 0.01 %. (Before, the commands' truncated basis gave log
// decrements 12-36 % below ROSS's.)
#[test]
fn compressor_log_decrements_on_the_commands_path() {
    let (path, results) = fixture("compressor_example");
    let p = import(&path);
    let built = samd_opt::study::build(&p).unwrap();
    let sys = samd_opt::study::base_system(&built).unwrap();
    let (mut worst_ld, mut worst_wd) = (0.0f64, 0.0f64);
    for at in results["modes"].as_array().unwrap() {
        let w = f64s(&at["speed_rad_s"]);
        let ours = modes_at(&sys, w).unwrap();
        for m in at["modes"].as_array().unwrap() {
            let (wd, ld) = (f64s(&m["wd_rad_s"]), f64s(&m["log_dec"]));
            let best = ours
                .modes
                .iter()
                .min_by(|a, b| {
                    (a.frequency_rad_s - wd)
                        .abs()
                        .total_cmp(&(b.frequency_rad_s - wd).abs())
                })
                .unwrap();
            let (dwd, dld) = (
                (best.frequency_rad_s / wd - 1.0).abs(),
                (best.log_decrement() / ld - 1.0).abs(),
            );
            println!(
                "{w:.2} rad/s: ROSS wd {wd:.3} log dec {ld:.4}, samd-opt {:.3} {:.4} ({dwd:.1e}, {dld:.1e})",
                best.frequency_rad_s,
                best.log_decrement()
            );
            worst_ld = worst_ld.max(dld);
            worst_wd = worst_wd.max(dwd);
        }
    }
    assert!(worst_ld < 1e-3, "log decrements: {worst_ld:.3e}");
    assert!(worst_wd < 1e-4, "damped frequencies: {worst_wd:.3e}");
}

#[test]
fn ross_rotor_with_internal_damping() {
    // constant coefficients: the same element matrices as ROSS, to round-off
    natural_frequencies_match("rotor_example_with_damping", 1e-6);
    unbalance_matches("rotor_example_with_damping", 1e-6);
}

#[test]
fn tapered_hollow_two_material_rotor() {
    // constant coefficients: the same element matrices as ROSS, to round-off
    natural_frequencies_match("tapered", 1e-6);
    unbalance_matches("tapered", 1e-6);
}

#[test]
fn supports_from_linked_point_masses_json() {
    // constant coefficients: the same element matrices as ROSS, to round-off
    natural_frequencies_match("linked_supports", 1e-6);
    unbalance_matches("linked_supports", 1e-6);
}

#[test]
fn speed_dependent_cross_coupled_bearings() {
    natural_frequencies_match("speed_bearings", 1e-3);
    unbalance_matches("speed_bearings", 1e-2);
}

/// The assembled matrices of two problems agree to `tol` (relative to each
/// matrix's largest entry), and so do their speed-dependent parts.
fn same_model(a: &Problem, b: &Problem, tol: f64) {
    use samd_opt::model::BearingTreatment;
    let (ma, mb) = (
        samd_opt::study::build(a).unwrap().model,
        samd_opt::study::build(b).unwrap().model,
    );
    assert_eq!(ma.dofs(), mb.dofs());
    let (x, y) = (
        ma.assemble(BearingTreatment::Linear),
        mb.assemble(BearingTreatment::Linear),
    );
    for (name, p, q) in [
        ("M", &x.M, &y.M),
        ("C", &x.C, &y.C),
        ("G", &x.G, &y.G),
        ("K", &x.K, &y.K),
    ] {
        let n = p.nrows();
        let scale = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| p[(i, j)].abs())
            .fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..n {
                assert!(
                    (p[(i, j)] - q[(i, j)]).abs() <= tol * scale.max(1e-300),
                    "{name}[{i},{j}]: {} vs {}",
                    p[(i, j)],
                    q[(i, j)]
                );
            }
        }
    }
    for w in [0.0, 300.0, 1000.0] {
        let (da, db) = (ma.speed_delta(w), mb.speed_delta(w));
        let dense = |d: &[(usize, usize, f64, f64)]| {
            let mut m = std::collections::BTreeMap::new();
            for &(i, j, k, c) in d {
                let e = m.entry((i, j)).or_insert((0.0, 0.0));
                e.0 += k;
                e.1 += c;
            }
            m
        };
        let (da, db) = (dense(&da), dense(&db));
        let keys: std::collections::BTreeSet<_> = da.keys().chain(db.keys()).collect();
        for k in keys {
            let (p, q) = (
                da.get(k).copied().unwrap_or_default(),
                db.get(k).copied().unwrap_or_default(),
            );
            assert!(
                (p.0 - q.0).abs() <= tol * p.0.abs().max(q.0.abs()).max(1.0),
                "dK{k:?} at {w}: {p:?} vs {q:?}"
            );
            assert!(
                (p.1 - q.1).abs() <= tol * p.1.abs().max(q.1.abs()).max(1.0),
                "dC{k:?} at {w}: {p:?} vs {q:?}"
            );
        }
    }
}

fn exported(p: &Problem) -> String {
    let b = samd_opt::study::build(p).unwrap();
    let k: Vec<f64> = b.bearing_stiffness.iter().map(|s| s.used_n_per_m).collect();
    ross::export(p, &k, true).unwrap().0
}

#[test]
fn import_export_import_gives_the_same_model() {
    // truth: the model itself; a round trip through ROSS's format may only
    // change the unit conversions' last digits
    for name in [
        "rotor_example",
        "compressor_example",
        "rotor_example_with_damping",
        "tapered",
        "linked_supports",
        "speed_bearings",
    ] {
        let (path, _) = fixture(name);
        let a = import(&path);
        let text = exported(&a);
        assert!(ross::is_ross(&text));
        let b = ross::problem(&text, "roundtrip.toml", "fixture").unwrap().0;
        same_model(&a, &b, 1e-12);
        println!("{name}: round trip identical to 1e-12");
    }
}

#[test]
fn the_exported_paper_rotor_is_what_ross_analysed() {
    // tests/ross/lp_rotor_exported.toml was written by export-ross and
    // analysed by ROSS (make_fixtures.py): the exporter still writes it, and
    // ROSS's frequencies and response on it are samd-opt's on the problem
    let p =
        Problem::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml"))
            .unwrap();
    let (path, results) = fixture("lp_rotor_exported");
    assert_eq!(
        exported(&p),
        std::fs::read_to_string(&path).unwrap(),
        "the exporter's output changed: rerun make_fixtures.py lp_rotor_exported"
    );
    let built = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(built.model.clone(), vec![]).unwrap();
    let worst = worst_frequency_deviation("lp_rotor_exported", &sys, &results);
    assert!(worst < 1e-6, "natural frequencies: {worst:.3e}");
    // ROSS's in-phase unbalance on the disks is the problem's "static" case
    let case = p.cases.iter().position(|c| c.name == "static").unwrap();
    for at in results["unbalance"].as_array().unwrap() {
        let w = f64s(&at["speed_rad_s"]);
        let r = response_at(&sys, &p.cases, w).unwrap();
        for (node, v) in at["nodes"].as_object().unwrap() {
            let n: usize = node.parse().unwrap();
            let rx = (f64s(&v["x_re"]).powi(2) + f64s(&v["x_im"]).powi(2)).sqrt();
            let ox = r[(4 * n, case)].norm();
            assert!(
                (ox / rx - 1.0).abs() < 1e-6,
                "node {n} at {w}: {ox} vs ROSS {rx}"
            );
        }
    }
}

#[test]
fn what_cannot_be_mapped_is_refused_naming_the_element() {
    let (path, _) = fixture("rotor_example");
    let text = std::fs::read_to_string(&path).unwrap();
    let first = |t: &str, from: &str, to: &str| {
        assert!(t.contains(from), "{from}");
        t.replacen(from, to, 1)
    };
    let cases = [
        (
            first(
                &text,
                "[\"BearingElement_Bearing 0\"]",
                "[\"MagneticBearingElement_Bearing 0\"]",
            ),
            "MagneticBearingElement_Bearing 0",
            "magnetic",
        ),
        (
            first(&text, "mxx = [ 0,]", "mxx = [ 5.0,]"),
            "BearingElement_Bearing 0",
            "mxx",
        ),
        (
            first(&text, "axial_force = 0", "axial_force = 1000.0"),
            "ShaftElement_Shaft Element 0",
            "axial_force",
        ),
        (
            first(
                &text,
                "[\"DiskElement_Disk 0\"]",
                "[\"GearElement_Disk 0\"]",
            ),
            "GearElement_Disk 0",
            "cannot be mapped",
        ),
        (
            first(
                &text,
                "n = 6\nscale_factor = 1",
                "n = 6\nn_link = 3\nscale_factor = 1",
            ),
            "BearingElement_Bearing 1",
            "n_link",
        ),
    ];
    for (bad, element, says) in cases {
        let e = ross::import(&bad, "bad.toml", "bad").unwrap_err();
        assert_eq!(e.key, element, "{e}");
        assert!(e.line > 0 && e.to_string().contains(says), "{e}");
    }
}

/// The static equilibrium assembles K alone (`Model::assemble_stiffness`);
/// the truth is the full assembly's K, whose sums the statics must make in
/// the same order: every entry to the bit, with the bearings linear and
/// omitted, on rotors with links, rotational stiffness and point masses
/// (the ROSS fixtures), lp_rotor and its contact-bearing model.
#[test]
fn stiffness_alone_is_the_full_assembly_s_k_to_the_bit() {
    use samd_opt::model::BearingTreatment;
    let mut problems: Vec<Problem> = [
        "compressor_example",
        "rotor_example_with_damping",
        "tapered",
        "linked_supports",
        "speed_bearings",
    ]
    .iter()
    .map(|name| import(&fixture(name).0))
    .collect();
    problems.push(
        Problem::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml"))
            .unwrap(),
    );
    for p in &problems {
        let model = samd_opt::study::build(p).unwrap().model;
        for m in [model.clone(), model.without_contact_bearings()] {
            for t in [BearingTreatment::Linear, BearingTreatment::Omitted] {
                let (full, k) = (m.assemble(t).K, m.assemble_stiffness(t));
                let n = m.dofs();
                assert_eq!((k.nrows(), k.ncols()), (n, n));
                for i in 0..n {
                    for j in 0..n {
                        assert_eq!(
                            k[(i, j)].to_bits(),
                            full[(i, j)].to_bits(),
                            "K[{i}, {j}] of {} ({t:?})",
                            p.name
                        );
                    }
                }
            }
        }
    }
}
