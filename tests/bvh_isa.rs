//! The BVH's runtime instruction-set dispatch as a user meets it: `CLUSTRAY_ISA` forces a path
//! on the command line, every path renders the same image bit for bit, a bad value is an
//! error, and under valgrind (whose virtual CPU has no AVX-512) the default build runs the
//! AVX2 path and still renders that image.

mod common;

use clustray::bvh::Isa;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmpdir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// `clustray render` of the bundled Cornell box with the BVH backend, run through `wrapper`
/// (e.g. valgrind) with `CLUSTRAY_ISA` set to `isa` (unset for `None`). Returns the process
/// output, the EXR's bytes and the ISA the stats JSON reports.
fn render(
    dir: &Path,
    tag: &str,
    wrapper: &[&str],
    isa: Option<&str>,
    size: &str,
) -> (Output, Option<(Vec<u8>, String)>) {
    let (exr, png, json) = (
        dir.join(format!("{tag}.exr")),
        dir.join(format!("{tag}.png")),
        dir.join(format!("{tag}.json")),
    );
    let scene = common::root().join("scenes/cornell-box.obj");
    let exe = env!("CARGO_BIN_EXE_clustray");
    let (prog, pre) = match wrapper.split_first() {
        Some((w, rest)) => (*w, [rest, &[exe]].concat()),
        None => (exe, vec![]),
    };
    let mut cmd = Command::new(prog);
    cmd.args(pre)
        .arg("render")
        .arg(&scene)
        .args(["--backend", "bvh", "--width", size, "--height", size])
        .args(["--spp", "2", "--threads", "2", "--quiet"])
        .arg("--out")
        .arg(&png)
        .arg("--exr")
        .arg(&exr)
        .arg("--stats-json")
        .arg(&json);
    match isa {
        Some(v) => cmd.env("CLUSTRAY_ISA", v),
        None => cmd.env_remove("CLUSTRAY_ISA"),
    };
    let out = cmd.output().expect("run clustray");
    if !out.status.success() {
        return (out, None);
    }
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("stats json")).expect("parse");
    let used = stats["bvh_isa"].as_str().unwrap_or("none").to_string();
    (out, Some((std::fs::read(&exr).expect("exr"), used)))
}

#[test]
fn every_isa_renders_the_same_image() {
    let dir = tmpdir("bvh_isa_images");
    let isas = Isa::all_available();
    let mut first: Option<(Isa, Vec<u8>)> = None;
    for &isa in &isas {
        let (out, got) = render(&dir, isa.name(), &[], Some(isa.name()), "32");
        let (exr, used) = got.unwrap_or_else(|| {
            panic!(
                "{isa}: render failed: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
        assert_eq!(used, isa.name(), "the stats report the forced ISA");
        match &first {
            None => first = Some((isa, exr)),
            Some((f, want)) => assert!(exr == *want, "{isa} renders another image than {f}"),
        }
    }
    // Unset, the best one runs.
    let (_, got) = render(&dir, "default", &[], None, "32");
    let (exr, used) = got.expect("default render");
    assert_eq!(used, Isa::best().name());
    assert!(first.is_some_and(|(_, want)| exr == want));
    eprintln!("same image on {isas:?}");
}

#[test]
fn a_bad_isa_is_a_parameter_error() {
    let dir = tmpdir("bvh_isa_bad");
    let (out, got) = render(&dir, "bad", &[], Some("sse9"), "8");
    assert!(got.is_none());
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("CLUSTRAY_ISA") && err.contains("sse9"),
        "{err}"
    );
    for isa in Isa::ALL.into_iter().filter(|i| !i.available()) {
        let (out, _) = render(&dir, "missing", &[], Some(isa.name()), "8");
        assert_eq!(out.status.code(), Some(2), "{isa} is not available here");
    }
}

/// The default build under valgrind: valgrind's virtual CPU reports AVX2 but no AVX-512, so
/// the dispatch picks AVX2 (on a host with AVX2), the run is clean, and the image is the one
/// the host renders natively on its own best path.
#[test]
fn valgrind_runs_the_avx2_path_and_renders_the_same_image() {
    // valgrind is part of the set-up (`make deps`): missing, it fails here, as in
    // tests/capi_cpp.rs; only an explicit CLUSTRAY_SKIP_VALGRIND leaves it out.
    if std::env::var_os("CLUSTRAY_SKIP_VALGRIND").is_some() {
        eprintln!("valgrind not run (CLUSTRAY_SKIP_VALGRIND set)");
        return;
    }
    assert!(
        Command::new("valgrind").arg("--version").output().is_ok(),
        "valgrind is not installed (make deps)"
    );
    let dir = tmpdir("bvh_isa_valgrind");
    let (_, native) = render(&dir, "native", &[], None, "12");
    let (native, native_isa) = native.expect("native render");
    let (out, got) = render(
        &dir,
        "valgrind",
        &["valgrind", "-q", "--error-exitcode=1"],
        None,
        "12",
    );
    let (exr, used) = got.unwrap_or_else(|| {
        panic!(
            "render under valgrind failed: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let want = if Isa::Avx2.available() {
        "avx2"
    } else {
        "baseline"
    };
    assert_eq!(used, want, "the path valgrind's CPU gets");
    assert!(
        exr == native,
        "valgrind ({used}) renders another image than the host ({native_isa})"
    );
    eprintln!("valgrind ran {used}; the host ran {native_isa}; same image");
}
