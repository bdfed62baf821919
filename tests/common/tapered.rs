//! A second rotor layout with the nonlinear bearings, shared by the
//! run-up tests and the step-error probe (examples/run_up_step_probe.rs).

use samd_opt::input::Problem;

/// tapered_rotor.toml with its two linear bearings replaced by lp_rotor's
/// ball bearings (Hertz, 8 balls, 20 um clearance) on the ground: another
/// layout (a tapered shaft, two overhung-free disks, no support masses, no
/// dampers) with the nonlinear contact.
pub fn tapered_on_balls() -> Problem {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/tapered_rotor.toml"),
    )
    .unwrap();
    let (head, rest) = text.split_at(text.find("[[bearings]]").unwrap());
    let tail = &rest[rest.find("[[unbalance_cases]]").unwrap()..];
    let ball = |name: &str, node: usize| {
        format!(
            "[[bearings]]\nname = \"{name}\"\nnode = {node}\ntype = \"ball\"\nballs = 8\nclearance_um = 20.0\ncontact_stiffness_n_per_m1_5 = 3.527e9\ninner_race_radius_mm = 20.046\nouter_race_radius_mm = 31.95\n\n"
        )
    };
    let text = format!(
        "{head}{}{}{tail}",
        ball("Bearing 0", 2),
        ball("Bearing 1", 12)
    );
    Problem::from_toml(&text, "tapered_on_balls.toml").unwrap()
}
