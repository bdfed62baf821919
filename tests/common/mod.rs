//! Small models built through the library API for the physics tests.
#![allow(dead_code)]

use samd_opt::model::{BeamSection, Disk, Link, Model, Point, ShaftElement};

pub mod tapered;

pub const E: f64 = 207e9;
pub const RHO: f64 = 7840.0;

pub fn section(od: f64, id: f64, rho: f64, kappa: f64) -> BeamSection {
    BeamSection {
        length_m: 0.0,
        outer_diameter_m: od,
        inner_diameter_m: id,
        youngs_modulus_pa: E,
        shear_modulus_pa: E / 2.6,
        density_kg_per_m3: rho,
        shear_factor: kappa,
        taper: None,
    }
}

/// A uniform shaft of `n` elements over `length`.
pub fn shaft(length: f64, n: usize, s: BeamSection) -> Model {
    let z: Vec<f64> = (0..=n).map(|i| length * i as f64 / n as f64).collect();
    Model {
        elements: (0..n)
            .map(|i| {
                ShaftElement::new(
                    i,
                    BeamSection {
                        length_m: z[i + 1] - z[i],
                        ..s
                    },
                )
            })
            .collect(),
        node_z_m: z,
        ..Default::default()
    }
}

/// Ground spring on the translations of a rotor node (and its rotations if `k_rot` > 0).
pub fn ground(node: usize, k: f64, c: f64, k_rot: f64) -> Link {
    let mut l = Link::isotropic("ground", Point::Rotor(node), None, k, c);
    l.rotational_stiffness_n_m_per_rad = k_rot;
    l
}

pub fn disk(node: usize, m: f64, ip: f64, id: f64, e: f64) -> Disk {
    Disk {
        name: format!("disk{node}"),
        node,
        mass_kg: m,
        polar_inertia_kg_m2: ip,
        diametral_inertia_kg_m2: id,
        eccentricity_m: e,
    }
}

/// Make `model` anisotropic and cross-coupled: a seal from its first disk
/// to the ground with kxx != kyy and skew stiffness, so that no
/// forward-whirl half system exists and both axes are solved.
pub fn add_seal(model: &mut Model) {
    model.links.push(Link {
        stiffness_n_per_m: [[1.0e3, 1.0e3], [-1.0e3, 3.0e3]],
        damping_ns_per_m: [[30.0, 0.0], [0.0, 10.0]],
        ..Link::isotropic("seal", Point::Rotor(model.disks[0].node), None, 0.0, 0.0)
    });
}

pub fn lp_rotor() -> samd_opt::input::Problem {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    samd_opt::input::Problem::from_file(&path).expect("lp_rotor.toml is valid")
}

/// Lowest root of f on (a, b) by scanning and bisection: an independent solver.
pub fn lowest_root(f: impl Fn(f64) -> f64, a: f64, b: f64, steps: usize) -> f64 {
    let h = (b - a) / steps as f64;
    let mut x0 = a;
    let mut f0 = f(x0);
    for k in 1..=steps {
        let x1 = a + h * k as f64;
        let f1 = f(x1);
        if f0 * f1 <= 0.0 {
            let (mut lo, mut hi, mut flo) = (x0, x1, f0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                let fm = f(mid);
                if fm * flo <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                    flo = fm;
                }
            }
            return 0.5 * (lo + hi);
        }
        x0 = x1;
        f0 = f1;
    }
    panic!("no root in ({a}, {b})");
}

/// The built binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_samd-opt"))
}

/// The paper's problem file.
pub fn problem() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml")
}

/// A fresh, empty temporary folder for one test.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("samd-opt-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `cmd` to its end; it must succeed (its stderr is the message if not).
pub fn succeed(cmd: &mut std::process::Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A response point at each disk, named by it.
pub fn disk_points(model: &Model) -> Vec<samd_opt::analysis::unbalance::ResponsePoint> {
    model
        .disks
        .iter()
        .map(|d| samd_opt::analysis::unbalance::ResponsePoint {
            name: d.name.clone(),
            point: Point::Rotor(d.node),
        })
        .collect()
}
