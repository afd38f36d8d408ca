//! Shared by the C and C++ host tests: finds the `libclustray.so` that this `cargo test` built,
//! stages it with its SONAME link and a generated `clustray.pc`, compiles a host program with
//! `pkg-config --cflags --libs clustray`, and runs it (under valgrind when asked).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The shared library built alongside this test binary.
///
/// `cargo test` (and nextest) compile the library once with all its crate types, so the
/// `cdylib` lies next to the test binary in `target/<profile>/deps/`, fresh for this very
/// build; `target/<profile>/libclustray.so` is only refreshed by `cargo build`, so it is a
/// fallback. Works for any target directory, since it starts from the test binary.
pub fn built_library() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let deps = exe.parent().expect("test binary directory");
    let candidates = [
        deps.join("libclustray.so"),
        deps.parent()
            .map(|p| p.join("libclustray.so"))
            .unwrap_or_default(),
    ];
    for c in &candidates {
        if c.is_file() {
            return c.clone();
        }
    }
    panic!(
        "libclustray.so not found next to {} (looked at {candidates:?}); \
         the library must keep crate-type cdylib",
        exe.display()
    );
}

/// A private prefix for one host test: `lib/` with the library under both names and
/// `lib/pkgconfig/clustray.pc` from `clustray.pc.in`.
pub struct Stage {
    /// The staging directory.
    pub dir: PathBuf,
    /// `dir/lib`.
    pub lib: PathBuf,
}

pub fn stage(name: &str) -> Stage {
    let so = built_library();
    let profile_dir = so.parent().unwrap();
    let profile_dir = if profile_dir.ends_with("deps") {
        profile_dir.parent().unwrap()
    } else {
        profile_dir
    };
    let dir = profile_dir.join("capi-host").join(name);
    let lib = dir.join("lib");
    let pc_dir = lib.join("pkgconfig");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&pc_dir).unwrap();
    std::fs::copy(&so, lib.join("libclustray.so")).unwrap();
    // The SONAME is libclustray.so.<CLUSTRAY_ABI_VERSION>.
    let header = std::fs::read_to_string(root().join("include/clustray.h")).unwrap();
    let abi = header
        .lines()
        .find_map(|l| l.strip_prefix("#define CLUSTRAY_ABI_VERSION "))
        .expect("CLUSTRAY_ABI_VERSION in the header")
        .trim();
    std::os::unix::fs::symlink("libclustray.so", lib.join(format!("libclustray.so.{abi}")))
        .unwrap();
    let template = std::fs::read_to_string(root().join("clustray.pc.in")).unwrap();
    let pc = template
        .replace("@PREFIX@", dir.to_str().unwrap())
        .replace("@INCLUDEDIR@", root().join("include").to_str().unwrap())
        .replace("@LIBDIR@", lib.to_str().unwrap())
        .replace("@VERSION@", env!("CARGO_PKG_VERSION"));
    std::fs::write(pc_dir.join("clustray.pc"), pc).unwrap();
    Stage { dir, lib }
}

/// A finished command's exit status, stdout and stderr, for failure messages.
pub fn text(o: &Output) -> String {
    format!(
        "status {}\n--- stdout\n{}\n--- stderr\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Whether a program is on PATH.
pub fn have(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

impl Stage {
    /// `pkg-config --cflags --libs clustray` against this stage.
    pub fn pkg_config(&self) -> Vec<String> {
        let out = Command::new("pkg-config")
            .args(["--cflags", "--libs", "clustray"])
            .env("PKG_CONFIG_PATH", self.lib.join("pkgconfig"))
            .output()
            .expect("pkg-config not runnable (apt-get install pkg-config)");
        assert!(out.status.success(), "pkg-config failed: {}", text(&out));
        let flags = String::from_utf8(out.stdout).unwrap();
        assert!(flags.contains("-lclustray"), "{flags}");
        flags.split_whitespace().map(str::to_owned).collect()
    }

    /// Compiles `source` with `compiler` and `flags` plus the pkg-config flags; returns the
    /// executable.
    pub fn compile(&self, compiler: &str, flags: &[&str], source: &Path, exe: &str) -> PathBuf {
        let out_path = self.dir.join(exe);
        let out = Command::new(compiler)
            .args(flags)
            .arg(source)
            .arg("-o")
            .arg(&out_path)
            .args(self.pkg_config())
            .output()
            .unwrap_or_else(|e| panic!("{compiler} not runnable: {e}"));
        assert!(
            out.status.success(),
            "{compiler} failed on {}: {}",
            source.display(),
            text(&out)
        );
        out_path
    }

    /// Runs `exe args` with the staged library on `LD_LIBRARY_PATH`, optionally under a
    /// wrapper (valgrind). Panics with the output unless it exits 0; returns stdout.
    pub fn run(&self, wrapper: &[&str], exe: &Path, args: &[&str]) -> String {
        let (program, pre): (&str, &[&str]) = match wrapper.split_first() {
            Some((p, rest)) => (p, rest),
            None => (exe.to_str().unwrap(), &[]),
        };
        let mut cmd = Command::new(program);
        cmd.args(pre);
        if !wrapper.is_empty() {
            cmd.arg(exe);
        }
        let out = cmd
            .args(args)
            .env("LD_LIBRARY_PATH", &self.lib)
            .current_dir(root())
            .output()
            .unwrap_or_else(|e| panic!("cannot run {program}: {e}"));
        assert!(
            out.status.success(),
            "{} failed: {}",
            exe.display(),
            text(&out)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}
