//! Helpers of the tests that run the `clustray` command (included with `#[path]`; no tests of
//! its own).
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `clustray` command this test build made.
pub fn command() -> Command {
    Command::new(env!("CARGO_BIN_EXE_clustray"))
}

/// Runs `clustray ARGS` to the end.
pub fn clustray(args: &[&str]) -> Output {
    command().args(args).output().expect("run clustray")
}

/// A fresh, empty directory `name` in the tests' temporary directory.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// The bundled Cornell box's OBJ path.
pub fn cornell() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/cornell-box.obj")
        .display()
        .to_string()
}

/// The JSON that a successful run wrote to stdout; panics with its stderr if it failed.
pub fn stdout_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}
