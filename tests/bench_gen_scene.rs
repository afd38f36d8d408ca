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
