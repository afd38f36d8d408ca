//! Replays the inputs the fuzz targets (`fuzz/`, run by `scripts/fuzz.sh`) found crashing,
//! kept under `tests/data/fuzz/<target>/`, through the same checks as the targets (the check
//! code is shared: `fuzz/src/*.rs` is included by path), plus hand-made cases for the
//! structured `ray_order` target, whose raw inputs only the fuzz build can decode.

#[allow(dead_code)]
#[path = "../fuzz/src/order.rs"]
mod order;
#[allow(dead_code)]
#[path = "../fuzz/src/scene.rs"]
mod scene;
#[allow(dead_code)]
#[path = "../fuzz/src/sidecar.rs"]
mod sidecar;

use clustray::cluster::ClusterParams;
use clustray::scene::Aabb;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// The files kept for `target`: crashes the fuzzer found plus hand-made hostile inputs. The
/// corpus is committed, so a missing or empty folder is a failure, not a silent pass.
fn inputs(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(target);
    let rd = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("regression corpus {}: {e}", dir.display()));
    let mut v: Vec<PathBuf> = rd.map(|e| e.expect("dir entry").path()).collect();
    v.sort();
    assert!(
        !v.is_empty(),
        "regression corpus {} is empty",
        dir.display()
    );
    v
}

fn tmpdir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz_regressions-{name}"))
}

#[test]
fn scene_obj_inputs_load_or_fail_cleanly() {
    let dir = tmpdir("scene_obj");
    for f in inputs("scene_obj") {
        let data = std::fs::read(&f).expect("read input");
        eprintln!("replaying {}", f.display());
        scene::run(&data, &dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mtl_sidecar_inputs_parse_or_fail_cleanly() {
    let mut replayed = 0;
    for f in inputs("mtl_sidecar") {
        let data = std::fs::read(&f).expect("read input");
        if let Ok(text) = std::str::from_utf8(&data) {
            eprintln!("replaying {}", f.display());
            sidecar::run(text);
            replayed += 1;
        }
    }
    assert!(replayed > 0, "no mtl_sidecar input is UTF-8");
}

/// The seeds the fuzz script starts from go through the same checks (so the harness itself is
/// exercised by `cargo test`).
#[test]
fn scene_obj_harness_accepts_the_seed_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tmpdir("seeds");
    let mut n = 0;
    for entry in std::fs::read_dir(root.join("tests/data/bad")).expect("corpus") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "obj") {
            let mut data = std::fs::read(&p).expect("read");
            let mtl = p.with_extension("mtl");
            if let Ok(m) = std::fs::read(&mtl) {
                data.extend_from_slice(b"\0MTL\0");
                data.extend_from_slice(&m);
            }
            if let Ok(t) = std::fs::read(p.with_extension("toml")) {
                data.extend_from_slice(b"\0TOML\0");
                data.extend_from_slice(&t);
            }
            scene::run(&data, &dir);
            n += 1;
        }
    }
    assert!(n > 10, "only {n} seeds");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An `mtllib` that leaves the scene directory is skipped by the harness, face slashes are not.
#[test]
fn harness_skips_only_escaping_mtllibs() {
    assert!(scene::escapes_dir(b"mtllib /dev/zero\nf 1 2 3\n"));
    assert!(scene::escapes_dir(b"mtllib ../x.mtl\n"));
    assert!(!scene::escapes_dir(b"mtllib a.mtl\nf 1/1/1 2//2 3/-1\n"));
    assert!(!scene::escapes_dir(b"v 0 0 0\nf 1/1 2/2 3/3\n"));
    assert_eq!(
        scene::mtl_name(b"mtllib cornell-box.mtl\n").as_deref(),
        Some("cornell-box.mtl")
    );
}

fn params(angle_deg: f32, cells: u32, max_cluster: u32, min_cluster: u32) -> ClusterParams {
    let p = ClusterParams {
        angle_deg,
        cells,
        max_cluster,
        min_cluster,
    };
    p.validate().expect("valid parameters");
    p
}

/// NaN, infinite, zero and denormal directions and origins, and NaN / inverted / infinite
/// bounds, still give valid permutations and partitions.
#[test]
fn ray_order_hostile_floats() {
    let specials = [
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        f32::from_bits(1),
        f32::MIN_POSITIVE,
        f32::MAX,
        -1.0,
        1.0,
    ];
    let mut rays = Vec::new();
    for (i, &a) in specials.iter().enumerate() {
        for (j, &b) in specials.iter().enumerate() {
            let c = specials[(i + j) % specials.len()];
            rays.push((Vec3::new(a, b, c), Vec3::new(b, c, a)));
        }
    }
    let boxes = [
        Aabb::EMPTY,
        Aabb {
            min: Vec3::splat(f32::NAN),
            max: Vec3::splat(f32::NAN),
        },
        Aabb {
            min: Vec3::splat(f32::NEG_INFINITY),
            max: Vec3::splat(f32::INFINITY),
        },
        Aabb {
            min: Vec3::ONE,
            max: -Vec3::ONE,
        },
    ];
    for bounds in &boxes {
        for p in [
            params(10.0, 0, 1024, 16),
            params(0.1, 1024, 7, 1),
            params(90.0, 1, 1, 0),
        ] {
            order::check_orders(&p, bounds, &rays, 7);
            order::check_orders(&p, bounds, &[], 7);
        }
    }
}

#[test]
fn radix_sort_matches_std_on_edge_widths() {
    let mut pairs: Vec<(u64, u32)> = (0..40_000u32)
        .map(|i| ((i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15), i))
        .collect();
    pairs.push((u64::MAX, 0));
    pairs.push((0, u32::MAX));
    for bits in [0, 1, 7, 8, 9, 31, 32, 33, 63, 64] {
        order::check_radix(&pairs, bits);
        order::check_radix(&pairs[..3], bits);
        order::check_radix(&[], bits);
    }
}
