//! Any bytes given as a problem file (or as a ROSS rotor file): parsing,
//! validation, the ROSS import and the model build (assembly and the
//! static equilibrium of the ball bearings) must return a value or an
//! error, never panic, hang or overflow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use samd_opt::input::{ross, Problem};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let problem = if ross::is_ross(text) {
        ross::problem(text, "fuzz.toml", "fuzz").map(|(p, _)| p)
    } else {
        Problem::from_toml(text, "fuzz.toml")
    };
    if let Ok(problem) = problem {
        if let Ok(built) = samd_opt::study::build(&problem) {
            // the export reads everything the build made
            let k: Vec<f64> = built.bearing_stiffness.iter().map(|s| s.used_n_per_m).collect();
            let _ = ross::export(&problem, &k, true);
        }
    }
});
