//! `clustray gen-scene`: exact triangle count through clustray's own loader, a working camera
//! sidecar and an emitter, and byte-identical output for the same seed.

use clustray::scene::generate::{generate, write_scene, GenParams};
use clustray::scene::{load_obj, LoadOptions};
use std::path::PathBuf;

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("clustray-gen-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn loads_with_the_exact_count_and_is_deterministic() {
    let dir = tmp_dir("lib");
    for n in [20usize, 5134, 23_456] {
        let g = generate(&GenParams {
            triangles: n,
            seed: 42,
            base: None,
        })
        .unwrap();
        // Same file name in two directories: the OBJ names its MTL, so names must match.
        std::fs::create_dir_all(dir.join("a")).unwrap();
        std::fs::create_dir_all(dir.join("b")).unwrap();
        let a = dir.join("a").join(format!("g{n}.obj"));
        let b = dir.join("b").join(format!("g{n}.obj"));
        write_scene(&g, &a).unwrap();
        write_scene(
            &generate(&GenParams {
                triangles: n,
                seed: 42,
                base: None,
            })
            .unwrap(),
            &b,
        )
        .unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        let scene = load_obj(&a, &LoadOptions::default()).unwrap();
        assert_eq!(scene.mesh.triangle_count(), n);
        assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
        assert_eq!(scene.emissive_triangles().len(), 2);
        // The sidecar camera is inside the room.
        assert!(scene.camera.position.y > 0.0 && scene.camera.position.y < 4.0);
    }
    let other = generate(&GenParams {
        triangles: 23_456,
        seed: 43,
        base: None,
    })
    .unwrap();
    std::fs::create_dir_all(dir.join("c")).unwrap();
    let p = dir.join("c").join("g23456.obj");
    write_scene(&other, &p).unwrap();
    assert_ne!(
        std::fs::read(&p).unwrap(),
        std::fs::read(dir.join("a").join("g23456.obj")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_with_a_base_mesh() {
    let dir = tmp_dir("cli");
    let out = dir.join("boxes.obj");
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.obj");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_clustray"))
        .args([
            "gen-scene",
            "--triangles",
            "1000",
            "--seed",
            "3",
            "--mesh",
            base,
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let scene = load_obj(&out, &LoadOptions::default()).unwrap();
    assert_eq!(scene.mesh.triangle_count(), 1000);
    assert!(!out.with_extension("obj.tmp").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gen-scene --instances`: one object of exactly the asked triangles, stored once, placed as
/// many times in the room (within a metre of it: displaced objects reach past their
/// placement box, as the copies do), lit by the room's light;
/// a path that is not `.gltf` and zero triangles are usage errors.
#[test]
fn cli_instances_write_a_gltf_of_one_prototype_placed_n_times() {
    use clustray::backend::{build, BackendChoice, BuildQuality};
    use clustray::render::{render, Control, RenderSettings};
    use clustray::scene::generate::{ROOM, ROOM_TRIANGLES};
    let dir = tmp_dir("instances");
    let out = dir.join("inst.gltf");
    let run = |args: &[&str], out: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_clustray"))
            .arg("gen-scene")
            .args(args)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let st = run(
        &["--triangles", "3000", "--instances", "25", "--seed", "5"],
        &out,
    );
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(stdout.contains("75014 placed triangles"), "{stdout}");
    let scene = clustray::scene::load_scene(&out, &LoadOptions::default()).unwrap();
    assert_eq!(scene.mesh.triangle_count(), ROOM_TRIANGLES + 3000);
    assert_eq!(scene.mesh.world_triangles(), ROOM_TRIANGLES);
    assert_eq!(scene.mesh.instancing.instances.len(), 25);
    assert_eq!(scene.mesh.placed_triangle_count(), 14 + 25 * 3000);
    let b = scene.mesh.bounds();
    assert!(
        b.min.cmpge(glam::Vec3::splat(-1.0)).all() && b.max.cmple(ROOM + 1.0).all(),
        "{b:?}"
    );
    assert_eq!(scene.emissive_triangles().len(), 2);
    let be = build(
        &scene,
        BackendChoice::Embree(clustray::backend::embree::EmbreeMode::Auto),
        BuildQuality::High,
    )
    .unwrap()
    .backend;
    let settings = RenderSettings {
        width: 16,
        height: 12,
        spp: 2,
        max_depth: 2,
        ..Default::default()
    };
    let (film, _) = render(&scene, be.as_ref(), &settings, &mut Control::default()).unwrap();
    assert!(film.beauty_mean().iter().any(|c| c.max_element() > 0.0));
    for f in ["inst.gltf.tmp", "inst.bin.tmp", "inst.toml.tmp"] {
        assert!(!dir.join(f).exists(), "{f} left behind");
    }
    let bad = run(
        &["--triangles", "3000", "--instances", "2"],
        &dir.join("x.obj"),
    );
    assert_eq!(
        bad.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    assert!(String::from_utf8_lossy(&bad.stderr).contains(".gltf"));
    let bad = run(&["--triangles", "0", "--instances", "2"], &out);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--triangles"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
