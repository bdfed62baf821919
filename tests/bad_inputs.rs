//! Every file in tests/bad_inputs/ is refused: exit code 2, a message that
//! names the file, the key (from the file's `# expect:` line) and a line
//! number, no panic, and nothing written.

use std::process::Command;

#[test]
fn every_bad_input_is_refused_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 30, "{} files", files.len());
    let out_root = std::env::temp_dir().join(format!("samd-opt-bad-{}", std::process::id()));
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let key = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .expect("first line names the key")
            .trim()
            .to_string();
        let out_dir = out_root.join(f.file_stem().unwrap());
        let out = Command::new(env!("CARGO_BIN_EXE_samd-opt"))
            .arg("run")
            .arg(f)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let name = f.file_name().unwrap().to_string_lossy();
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(&*name) && err.contains(&key),
            "{name}: expected key {key} in: {err}"
        );
        // file:line:column, with a real line number
        let loc = err.split(&*name).nth(1).unwrap_or("");
        let line: usize = loc
            .trim_start_matches(':')
            .split(':')
            .next()
            .unwrap_or("0")
            .parse()
            .unwrap_or(0);
        assert!(line > 1, "{name}: no line number in: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
            "{name}: {err}"
        );
        assert!(!out_dir.exists(), "{name}: wrote {}", out_dir.display());
    }
}
