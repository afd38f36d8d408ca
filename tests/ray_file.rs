//! Ray stream files end to end: the bench's own workload dumped and read back gives the same
//! figures; rays written by `scripts/write_rays.py` from another program are benchmarked; the
//! C ABI records batches; every malformed file of `tests/data/bad/rays_*` is a clear error with
//! its byte offset (exit status 1, never a panic).

#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use cli_support::{command as clustray, stdout_json};
use clustray::capi::*;
use clustray::rayfile::{self, RayLabel};
use serde_json::Value;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::process::Command;

const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.obj");

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ray_file");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Runs `clustray bench` on the bundled Cornell box and returns its JSON report.
fn bench_json(extra: &[&str]) -> Value {
    bench_json_of(SCENE, extra)
}

/// Runs `clustray bench SCENE` and returns its JSON report.
fn bench_json_of(scene: &str, extra: &[&str]) -> Value {
    let out = clustray()
        .args([
            "bench",
            scene,
            "--reps",
            "1",
            "--threads",
            "1",
            "--json",
            "-q",
        ])
        .args(extra)
        .output()
        .unwrap();
    stdout_json(&out)
}

/// The deterministic figures of a report: streams, and per row its key, clusters and the BVH
/// counting run's figures (timings differ between runs; these must not).
fn figures(v: &Value) -> Vec<String> {
    let mut f = vec![v["rays"].to_string(), v["streams"].to_string()];
    for r in v["results"].as_array().unwrap() {
        f.push(
            [
                "backend",
                "mode",
                "order",
                "clusters",
                "nodes_per_ray",
                "node_fetches_per_ray",
                "tris_per_ray",
                "classes",
                "entries_per_class",
            ]
            .iter()
            .map(|k| r[*k].to_string())
            .collect::<Vec<_>>()
            .join(" "),
        );
    }
    f
}

#[test]
fn a_dumped_workload_read_back_gives_the_same_figures() {
    for name in ["dump.rays", "dump.csv"] {
        let file = tmp(name);
        let made = bench_json(&[
            "--rays",
            "8000",
            "--order",
            "all",
            "--dump-rays",
            file.to_str().unwrap(),
        ]);
        let read = bench_json(&["--rays-file", file.to_str().unwrap(), "--order", "all"]);
        assert_eq!(figures(&made), figures(&read), "{name}");
        assert_eq!(read["rays_file"].as_str(), file.to_str());
        assert_eq!(made["emitter_shadows"], read["emitter_shadows"]);
        // All ten orderings on both backends (four Embree modes on Embree 3, seven on Embree 4;
        // two BVH modes), plus the BVH's entry mode.
        let embree_modes = if clustray::embree::HAS_STREAMS { 4 } else { 7 };
        let results = read["results"].as_array().unwrap();
        assert_eq!(results.len(), embree_modes * 10 + 2 * 10 + 1);
        let entry = results.iter().find(|r| r["mode"] == "entry").unwrap();
        assert_eq!(entry["order"], "ray-classes");
        assert!(entry["classes"].as_u64().unwrap() > 0);
        let f = rayfile::read(&file).unwrap();
        assert!(f.columns.label && f.columns.prev_len);
        assert_eq!(f.rays.len() as u64, read["rays"].as_u64().unwrap());
    }
}

/// `bench --workload photons`: the streams are the photon rays of a `--caustics photons`
/// render's first pass, depth by depth (as many as that render reports tracing), the first
/// leaving the ceiling light downwards, later ones leaving a bounce off the spheres; dumped
/// with `photonN` labels, read back to the same figures; bad combinations are refused.
#[test]
fn the_photon_workload_is_a_renders_photon_pass() {
    let scene = common::unzip::shared_scene_dir("CornellBox").join("CornellBox-Sphere.obj");
    let scene = scene.to_str().unwrap();
    let file = tmp("photons.rays");
    let bench = |extra: &[&str]| bench_json_of(scene, extra);
    let made = bench(&[
        "--workload",
        "photons",
        "--rays",
        "20000",
        "--max-depth",
        "6",
        "--dump-rays",
        file.to_str().unwrap(),
    ]);
    assert_eq!(made["workload"], "photons");
    let streams = made["streams"].as_array().unwrap();
    let names: Vec<&str> = streams
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert!(names.len() >= 3 && names.len() <= 6, "{names:?}");
    for (d, n) in names.iter().enumerate() {
        assert_eq!(*n, format!("photon{}", d + 1));
    }
    let count = |i: usize| streams[i]["rays"].as_u64().unwrap();
    assert!(count(0) > 19_000 && count(0) <= 20_000, "{}", count(0));
    assert!(count(1) > 100 && count(1) < count(0) / 2, "{}", count(1));

    // The same rays as the render's first photon pass: its photon ray count, to the ray.
    let json = tmp("photons.json");
    let out = clustray()
        .args([
            "render",
            scene,
            "--width",
            "16",
            "--height",
            "16",
            "--spp",
            "1",
            "--max-depth",
            "6",
            "--caustics",
            "photons",
            "--photons",
            "20000",
            "-q",
            "--out",
        ])
        .arg(tmp("photons.png"))
        .arg("--stats-json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(stats["photons"]["rays"], made["rays"]);

    let f = rayfile::read(&file).unwrap();
    assert_eq!(f.rays.len() as u64, made["rays"].as_u64().unwrap());
    for r in &f.rays {
        match r.label {
            RayLabel::Photon(1) => {
                // Emitted from the light quad (y = 1.58), downwards; no segment before it.
                assert!((r.org[1] - 1.58).abs() < 1e-3, "{:?}", r.org);
                assert!((-0.241..=0.231).contains(&r.org[0]), "{:?}", r.org);
                assert!((-0.221..=0.161).contains(&r.org[2]), "{:?}", r.org);
                assert!(r.dir[1] < 0.0 && r.prev_len.is_nan());
            }
            RayLabel::Photon(_) => {
                // After a bounce off a sphere: below the light, a segment before it.
                assert!(
                    r.org[1] < 1.5 && r.prev_len > 0.0,
                    "{:?} {}",
                    r.org,
                    r.prev_len
                );
            }
            l => panic!("label {l:?} in a photon workload"),
        }
    }
    let read = bench(&["--rays-file", file.to_str().unwrap()]);
    assert_eq!(figures(&made), figures(&read));

    for (args, says) in [
        (vec!["--workload", "light"], "--workload light"),
        (
            vec!["--workload", "photons", "--render"],
            "--workload photons",
        ),
        (
            vec![
                "--workload",
                "photons",
                "--rays-file",
                file.to_str().unwrap(),
            ],
            "--workload photons",
        ),
    ] {
        let out = clustray()
            .args(["bench", scene, "-q"])
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // A scene without emissive triangles under a black sky sends no photons: an error naming
    // the scene.
    let dark = tmp("dark.obj");
    std::fs::write(
        &dark,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n",
    )
    .unwrap();
    let out = clustray()
        .args([
            "bench",
            dark.to_str().unwrap(),
            "-q",
            "--workload",
            "photons",
            "--rays",
            "1000",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no emissive triangle and a black sky"),
        "{err}"
    );
}

#[test]
fn rays_written_by_the_python_script_are_benchmarked() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let file = tmp("from_python.rays");
    // "Another program": a pinhole camera at the Cornell box's sidecar camera, every camera ray
    // followed by a bounce ray from a point on the floor and a shadow ray to the light.
    let prog = format!(
        r#"
import math, random, sys
sys.path.insert(0, {scripts:?})
from write_rays import write_rays
rng = random.Random(3)
rays = []
for y in range(40):
    for x in range(40):
        dx, dy = (x + 0.5) / 40 * 2 - 1, 1 - (y + 0.5) / 40 * 2
        d = (dx * 0.357, dy * 0.357, 1.0)
        rays.append((278, 273, -800, *d, 0.0, math.inf, "camera"))
        p = (rng.uniform(10, 540), 0.01, rng.uniform(10, 550))
        b = (rng.uniform(-1, 1), rng.uniform(0.05, 1), rng.uniform(-1, 1))
        rays.append((*p, *b, 0.0, math.inf, "bounce1", 812.5))
        l = (rng.uniform(213, 343) - p[0], 548.7 - p[1], rng.uniform(227, 332) - p[2])
        rays.append((*p, *l, 0.0, 0.999, "shadow1"))
write_rays({out:?}, rays)
"#,
        scripts = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts"),
        out = file.to_str().unwrap()
    );
    let st = Command::new(&python)
        .args(["-c", &prog])
        .status()
        .unwrap_or_else(|e| panic!("{python}: {e} (set PYTHON to a Python 3)"));
    assert!(st.success());
    let v = bench_json(&[
        "--rays-file",
        file.to_str().unwrap(),
        "--order",
        "generation,clustered,termination",
    ]);
    let streams: Vec<(String, u64)> = v["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                s["rays"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        streams,
        vec![
            ("camera".to_string(), 1600),
            ("bounce1".to_string(), 1600),
            ("shadow1".to_string(), 1600)
        ]
    );
    assert_eq!(v["streams"][2]["kind"], "shadow");
    assert!(v["emitter_shadows"].as_bool().unwrap());
    for r in v["results"].as_array().unwrap() {
        assert!(r["mrays_per_s"].as_f64().unwrap() > 0.0, "{r}");
    }
    // The file is what the script meant: ray 1 is a bounce ray with its prev_len.
    let f = rayfile::read(&file).unwrap();
    assert_eq!(f.rays[1].label, RayLabel::Bounce(1));
    assert_eq!(f.rays[1].prev_len, 812.5);
    assert_eq!(f.rays[2].tfar, 0.999);
}

/// Every file of the bad corpus: (file, byte offset, line for text files, words of the message).
const BAD: &[(&str, u64, Option<usize>, &str)] = &[
    ("rays_bad_magic.bin", 0, None, "not a clustray ray file"),
    ("rays_empty.bin", 0, None, "not a clustray ray file"),
    ("rays_truncated_header.bin", 20, None, "truncated header"),
    ("rays_truncated.bin", 172, None, "inside ray 3"),
    (
        "rays_trailing_bytes.bin",
        192,
        None,
        "7 bytes after the last",
    ),
    ("rays_bad_version.bin", 8, None, "version 2"),
    ("rays_unknown_flags.bin", 12, None, "unknown flag"),
    ("rays_record_size.bin", 24, None, "record size 36"),
    ("rays_huge_count.bin", 16, None, "impossibly large"),
    (
        "rays_nan_direction.bin",
        132,
        None,
        "ray 2: direction y is NaN",
    ),
    (
        "rays_zero_direction.bin",
        88,
        None,
        "ray 1: the direction is zero",
    ),
    ("rays_inf_origin.bin", 156, None, "ray 3: origin y is -inf"),
    ("rays_tnear_beyond_tfar.bin", 60, None, "ray 0: tfar is 1"),
    ("rays_bad_label.bin", 184, None, "ray 3: label kind 9"),
    (
        "rays_negative_prev_len.bin",
        108,
        None,
        "ray 1: prev_len is -2",
    ),
    (
        "rays_bad_number.csv",
        83,
        Some(4),
        "oy = 'abc' is not a number",
    ),
    ("rays_nan.csv", 56, Some(3), "origin y is NaN"),
    ("rays_short_line.csv", 54, Some(3), "7 fields"),
    ("rays_missing_column.csv", 19, Some(2), "column header"),
    ("rays_bad_label.csv", 72, Some(3), "depth"),
];

fn bad(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bad")
        .join(name)
}

#[test]
fn malformed_ray_files_are_errors_with_the_byte_offset() {
    for &(name, offset, line, words) in BAD {
        let e = rayfile::read(&bad(name)).expect_err(name);
        assert_eq!((e.offset, e.line), (offset, line), "{name}: {e}");
        assert!(e.message.contains(words), "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    // Every corpus file is in the table.
    let listed: Vec<&str> = BAD.iter().map(|b| b.0).collect();
    for f in std::fs::read_dir(bad("")).unwrap() {
        let n = f.unwrap().file_name().into_string().unwrap();
        if n.starts_with("rays_") {
            assert!(listed.contains(&n.as_str()), "{n} not checked");
        }
    }
}

#[test]
fn the_cli_reports_a_bad_ray_file_and_exits_1() {
    for &(name, offset, _, words) in BAD.iter().step_by(3) {
        let out = clustray()
            .args(["bench", SCENE, "-q", "--reps", "1", "--rays-file"])
            .arg(bad(name))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("byte offset {offset}")) && err.contains(words),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = clustray()
        .args(["bench", SCENE, "--rays-file", "/nonexistent/rays.bin"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/rays.bin"));
}

fn c_ray(o: [f32; 3], d: [f32; 3], tfar: f32) -> clustray_ray {
    clustray_ray {
        origin: o,
        tnear: 0.0,
        direction: d,
        tfar,
    }
}

#[test]
fn the_c_abi_records_batches_into_one_file() {
    let path = tmp("recorded.rays");
    let _ = std::fs::remove_file(&path);
    let c = CString::new(path.to_str().unwrap()).unwrap();
    let bounce: Vec<clustray_ray> = (0..100)
        .map(|i| c_ray([i as f32, 1.0, 2.0], [0.0, 1.0, 0.5], f32::INFINITY))
        .collect();
    let shadow: Vec<clustray_ray> = (0..40)
        .map(|i| c_ray([i as f32, 1.0, 2.0], [0.0, -1.0, 0.0], 3.0))
        .collect();
    // SAFETY: valid arrays and a NUL-terminated path.
    unsafe {
        assert_eq!(
            clustray_record_rays(bounce.as_ptr(), 100, CLUSTRAY_RAYS_BOUNCE, 1, c.as_ptr(), 0),
            CLUSTRAY_OK
        );
        assert_eq!(
            clustray_record_rays(shadow.as_ptr(), 40, CLUSTRAY_RAYS_SHADOW, 1, c.as_ptr(), 1),
            CLUSTRAY_OK
        );
    }
    let f = rayfile::read(&path).unwrap();
    assert_eq!(f.rays.len(), 140);
    assert_eq!(f.rays[99].label, RayLabel::Bounce(1));
    assert_eq!(f.rays[99].org, [99.0, 1.0, 2.0]);
    assert_eq!(f.rays[100].label, RayLabel::Shadow(1));
    assert_eq!(f.rays[139].tfar, 3.0);
    let before = std::fs::read(&path).unwrap();
    // A NaN ray is refused, naming it, and the file is left as it was.
    let mut bad = shadow.clone();
    bad[7].direction[1] = f32::NAN;
    // SAFETY: as above.
    let code =
        unsafe { clustray_record_rays(bad.as_ptr(), 40, CLUSTRAY_RAYS_SHADOW, 2, c.as_ptr(), 1) };
    assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT);
    // SAFETY: the message is valid until this thread's next call.
    let msg = unsafe { std::ffi::CStr::from_ptr(clustray_last_error_message()) }
        .to_string_lossy()
        .into_owned();
    assert!(msg.contains("ray 7"), "{msg}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    // SAFETY: as above (NULL path and unknown kinds are reported, not dereferenced).
    unsafe {
        assert_eq!(
            clustray_record_rays(bounce.as_ptr(), 1, 0, 0, std::ptr::null(), 0),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_record_rays(std::ptr::null(), 5, 0, 0, c.as_ptr(), 0),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_record_rays(bounce.as_ptr(), 1, 7, 1, c.as_ptr(), 0),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            clustray_record_rays(bounce.as_ptr(), 1, CLUSTRAY_RAYS_BOUNCE, 0, c.as_ptr(), 0),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        let dir = CString::new("/nonexistent-dir/x.rays").unwrap();
        assert_eq!(
            clustray_record_rays(bounce.as_ptr(), 1, 0, 0, dir.as_ptr(), 0),
            CLUSTRAY_ERROR_IO
        );
    }
    // The recorded file is benchmarked like any other.
    let v = bench_json(&["--rays-file", path.to_str().unwrap()]);
    assert_eq!(v["rays"], 140);
}
