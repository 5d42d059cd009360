//! Helpers shared by the CLI test files: the binary, scratch folders, the easy scenario.
#![allow(dead_code)] // each test file uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_trainer-host");

/// The easy scenario file of the learning tests (no obstacles, near goals).
pub fn easy_scenario() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/easy.toml")
        .display()
        .to_string()
}

/// An empty folder for one test under cargo's test temp dir.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs trainer-host with `args`.
pub fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("runs trainer-host")
}

/// Runs trainer-host with `args`, asserts success and returns its stdout.
pub fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "trainer-host {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// File where a test that cannot run on this machine records itself (one line: name, reason),
/// so that `tools/test.sh` reports the skips instead of counting them as passes.
pub const SKIPPED_FILE: &str = "skipped-tests.txt";

/// Records that `test` did not run here, and why (the caller then returns).
pub fn skip(test: &str, reason: &str) {
    use std::io::Write;
    eprintln!("skipped: {test}: {reason}");
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(SKIPPED_FILE);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    writeln!(file, "{test}: {reason}").unwrap();
}
