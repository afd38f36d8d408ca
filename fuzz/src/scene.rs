//! The `scene_obj` fuzz target's logic, shared with `tests/fuzz_regressions.rs` (which
//! includes this file by path, so it must depend on nothing but `clustray`).

use clustray::scene::{load_obj, LoadOptions, Scene};
use std::path::Path;

/// Inputs above this are ignored (the loader's cost is linear; bigger inputs only slow the
/// fuzzer down).
pub const MAX_INPUT: usize = 64 * 1024;

/// Splits the input into OBJ, MTL and sidecar parts at the first `\0MTL\0` and `\0TOML\0`.
pub fn split(data: &[u8]) -> (&[u8], &[u8], Option<&[u8]>) {
    fn find(h: &[u8], n: &[u8]) -> Option<usize> {
        h.windows(n.len()).position(|w| w == n)
    }
    let (rest, toml) = match find(data, b"\0TOML\0") {
        Some(i) => (&data[..i], Some(&data[i + 6..])),
        None => (data, None),
    };
    let (obj, mtl) = match find(rest, b"\0MTL\0") {
        Some(i) => (&rest[..i], &rest[i + 5..]),
        None => (rest, &[][..]),
    };
    (obj, mtl, toml)
}

/// The first `mtllib` argument, if it names a file inside the scene's directory.
pub fn mtl_name(obj: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(obj);
    let arg = text
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("mtllib"))?
        .trim();
    let plain = !arg.is_empty()
        && arg.len() <= 64
        && arg != "."
        && arg != ".."
        && arg
            .bytes()
            .all(|b| b.is_ascii_graphic() && b != b'/' && b != b'\\');
    plain.then(|| arg.to_string())
}

/// True when an `mtllib` could name a file outside the temporary directory (an absolute or
/// `../` path, e.g. `/dev/zero`). Such inputs are skipped: the harness must not read the fuzzing
/// machine's files or devices (that the loader follows such paths is reported apart). Face
/// slashes (`1/2/3`, `1//3`, `1/-2`) do not count.
pub fn escapes_dir(obj: &[u8]) -> bool {
    let has_mtllib = obj.windows(6).any(|w| w == b"mtllib");
    has_mtllib
        && (obj.windows(2).any(|w| w == b"..")
            || obj.contains(&b'\\')
            || obj.contains(&b'~')
            || obj.windows(2).any(|w| {
                w[0] == b'/' && !(w[1].is_ascii_digit() || matches!(w[1], b'/' | b'-' | b' '))
            })
            || obj.last() == Some(&b'/'))
}

/// True when the MTL names a texture that could lie outside the temporary directory (an
/// absolute, `../` or `~` path): like [`escapes_dir`] for `mtllib`, such inputs are skipped so
/// the harness never reads the machine's files or devices.
pub fn texture_escapes_dir(mtl: &[u8]) -> bool {
    let names_texture = [&b"map_"[..], b"bump", b"norm"]
        .iter()
        .any(|k| mtl.windows(k.len()).any(|w| w == *k));
    names_texture
        && (mtl.contains(&b'/')
            || mtl.contains(&b'\\')
            || mtl.contains(&b'~')
            || mtl.windows(2).any(|w| w == b".."))
}

/// Panics unless `scene` is internally consistent.
pub fn check_scene(scene: &Scene) {
    let mesh = &scene.mesh;
    let nv = mesh.positions.len();
    assert!(!mesh.indices.is_empty(), "Ok scene without triangles");
    assert_eq!(mesh.indices.len(), mesh.material_ids.len());
    for (t, tri) in mesh.indices.iter().enumerate() {
        for &i in tri {
            assert!(
                (i as usize) < nv,
                "triangle {t}: index {i} >= {nv} vertices"
            );
        }
    }
    for (t, &m) in mesh.material_ids.iter().enumerate() {
        assert!(
            (m as usize) < scene.materials.len(),
            "triangle {t}: material {m} >= {}",
            scene.materials.len()
        );
    }
    for (i, p) in mesh.positions.iter().enumerate() {
        assert!(
            p.iter().all(|x| x.is_finite()),
            "vertex {i} not finite: {p:?}"
        );
    }
    if let Some(n) = &mesh.normals {
        assert_eq!(n.len(), nv, "normals and positions differ in length");
    }
    if let Some(uv) = &mesh.uvs {
        assert_eq!(uv.len(), nv, "uvs and positions differ in length");
        assert!(
            uv.iter().all(|t| t.iter().all(|x| x.is_finite())),
            "non-finite uv"
        );
    }
    for m in &scene.materials {
        assert!(
            m.emission.is_finite() && m.emission.min_element() >= 0.0,
            "emission {:?}",
            m.emission
        );
    }
    let _ = scene.emissive_triangles();
    let _ = mesh.bounds();
}

/// Runs one `scene_obj` input: writes OBJ, MTL and sidecar into `dir` (emptied first) and loads
/// it strictly and leniently; panics if a property fails. Inputs over [`MAX_INPUT`] and inputs
/// whose `mtllib` could leave `dir` are skipped.
pub fn run(data: &[u8], dir: &Path) {
    if data.len() > MAX_INPUT {
        return;
    }
    let (obj, mtl, toml) = split(data);
    if escapes_dir(obj) || texture_escapes_dir(mtl) {
        return;
    }
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("temp dir");
    let obj_path = dir.join("scene.obj");
    std::fs::write(&obj_path, obj).expect("write obj");
    let name = mtl_name(obj).unwrap_or_else(|| "scene.mtl".to_string());
    std::fs::write(dir.join(name), mtl).expect("write mtl");
    if let Some(t) = toml {
        std::fs::write(dir.join("scene.toml"), t).expect("write toml");
    }
    for lenient in [false, true] {
        let opts = LoadOptions {
            ignore_sidecar: false,
            lenient,
            max_triangles: Some(1 << 20),
            sky: None,
            camera: None,
        };
        match load_obj(&obj_path, &opts) {
            Ok(scene) => check_scene(&scene),
            Err(e) => {
                // Every message must name the file (scene.obj, its MTL or scene.toml).
                let msg = e.to_string();
                assert!(
                    msg.contains("scene."),
                    "error does not name the file: {msg}"
                );
            }
        }
    }
}
