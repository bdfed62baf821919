//! Any bytes given as a problem file: parsing, validation and the model
//! build (assembly and the static equilibrium of the ball bearings) must
//! return a value or an error, never panic, hang or overflow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use samd_opt::input::Problem;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(problem) = Problem::from_toml(text, "fuzz.toml") {
        let _ = problem.build();
    }
});
