//! The sky, camera and picture flags of `clustray render` (and the same sidecar keys), checked
//! on a scene with a closed form: a large Lambertian plane (albedo 0.5) seen from above, with
//! no emitter. Under a sky of constant radiance L (left to BSDF sampling) every camera path is
//! plane -> sky with throughput 0.5, so every pixel is exactly 0.5 L; under an environment map
//! it is 0.5 times the map's (uniform) upper half in expectation; under a sun of irradiance E
//! overhead it is 0.5 E / pi (a disc, and a delta sun, which only next-event estimation can
//! find).

#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use cli_support::clustray;
use clustray::image_io::{read_exr, PngLook, ToneMap};
use std::path::{Path, PathBuf};

fn tmpdir(name: &str) -> PathBuf {
    cli_support::tmpdir(&format!("sky_cli-{name}"))
}

/// A 200 x 200 plane at y = 0 facing +y, albedo 0.5, no emitter; returns the OBJ path.
fn plane_scene(dir: &Path, sidecar: Option<&str>) -> PathBuf {
    std::fs::write(
        dir.join("plane.mtl"),
        "newmtl grey\nKd 0.5 0.5 0.5\nKs 0 0 0\n",
    )
    .unwrap();
    let obj = dir.join("plane.obj");
    std::fs::write(
        &obj,
        "mtllib plane.mtl\nv -100 0 -100\nv -100 0 100\nv 100 0 100\nv 100 0 -100\nusemtl grey\nf 1 2 3 4\n",
    )
    .unwrap();
    if let Some(text) = sidecar {
        std::fs::write(dir.join("plane.toml"), text).unwrap();
    }
    obj
}

/// Looking straight down at the plane from height 3.
const CAMERA: [&str; 8] = [
    "--camera-position",
    "0,3,0",
    "--camera-target",
    "0,0,0",
    "--camera-up",
    "0,0,-1",
    "--fov",
    "20",
];

/// Renders `obj` at 16x16 into `dir/tag.{png,exr}`; returns (PNG RGB bytes, EXR beauty R,G,B
/// channels, EXR depth).
fn render(dir: &Path, obj: &Path, tag: &str, extra: &[&str]) -> (Vec<u8>, [Vec<f32>; 3], Vec<f32>) {
    let png = dir.join(format!("{tag}.png"));
    let exr = dir.join(format!("{tag}.exr"));
    let (png_s, exr_s, obj_s) = (
        png.display().to_string(),
        exr.display().to_string(),
        obj.display().to_string(),
    );
    let mut args = vec![
        "render", &obj_s, "--width", "16", "--height", "16", "--spp", "4", "--quiet", "--out",
        &png_s, "--exr", &exr_s,
    ];
    args.extend(extra);
    let out = clustray(&args);
    assert!(
        out.status.success(),
        "clustray {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = read_exr(&exr).unwrap();
    let ch = |n: &str| img.channel(n).unwrap().to_vec();
    let rgb = image::open(&png).unwrap().to_rgb8().into_raw();
    (rgb, [ch("R"), ch("G"), ch("B")], ch("depth.Z"))
}

/// Under an environment map next-event estimation samples the map, MIS-weighted against the
/// BSDF, so pixels are no longer exact. The map's brighter lower half draws most light samples
/// below the horizon, so at 4 spp single pixels are off by up to ~16%: every pixel within 30%
/// and the image mean within 1.5%.
fn assert_estimate(what: &str, values: &[f32], want: f32) {
    assert_all_near(what, values, want, 0.3 * want);
    let mean = values.iter().map(|&v| v as f64).sum::<f64>() / values.len() as f64;
    assert!(
        (mean - want as f64).abs() <= 0.015 * want as f64,
        "{what}: image mean {mean}, want {want}"
    );
}

fn assert_all_near(what: &str, values: &[f32], want: f32, tol: f32) {
    for (i, &v) in values.iter().enumerate() {
        assert!(
            (v - want).abs() <= tol,
            "{what}: pixel {i} is {v}, want {want}"
        );
    }
}

/// Writes a `w x h` Radiance HDR whose rows are `row(j)` (values exact in RGBE: small powers
/// of two).
fn write_hdr(path: &Path, w: usize, h: usize, row: impl Fn(usize) -> [f32; 3]) {
    let px: Vec<image::Rgb<f32>> = (0..w * h).map(|k| image::Rgb(row(k / w))).collect();
    let f = std::fs::File::create(path).unwrap();
    image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(f))
        .encode(&px, w, h)
        .unwrap();
}

#[test]
fn constant_sky_lights_the_plane_exactly() {
    let dir = tmpdir("constant");
    let obj = plane_scene(&dir, None);
    let mut args = CAMERA.to_vec();
    args.extend(["--environment", "1,0.5,2"]);
    let (png, [r, g, b], depth) = render(&dir, &obj, "c", &args);
    assert_all_near("R", &r, 0.5, 1e-6);
    assert_all_near("G", &g, 0.25, 1e-6);
    assert_all_near("B", &b, 1.0, 1e-6);
    // The camera flags took effect: the plane is 3 units below the eye at the centre.
    let c = depth[8 * 16 + 8];
    assert!((c - 3.0).abs() < 0.01, "centre depth {c}");
    // The default PNG look: clamp, no exposure.
    let look = PngLook::default();
    assert_eq!(
        &png[..3],
        &[look.encode(0.5), look.encode(0.25), look.encode(1.0)]
    );
}

#[test]
fn exposure_and_tonemap_change_the_png_only() {
    let dir = tmpdir("look");
    let obj = plane_scene(&dir, None);
    let mut base = CAMERA.to_vec();
    base.extend(["--environment", "2,2,2"]); // every pixel 1.0
    let (png0, rgb0, _) = render(&dir, &obj, "plain", &base);
    let mut args = base.clone();
    args.extend(["--exposure", "-1", "--tonemap", "filmic"]);
    let (png1, rgb1, _) = render(&dir, &obj, "filmic", &args);
    assert_eq!(rgb0, rgb1, "the EXR stays linear and unscaled");
    assert!(png0.iter().all(|&c| c == 255));
    // -1 EV: 0.5, then the filmic curve: 0.5 (2.51 * 0.5 + 0.03) / (0.5 (2.43 * 0.5 + 0.59) +
    // 0.14) = 0.6425 / 1.0425 = 0.616307 -> sRGB 0.808 -> code 206.
    let look = PngLook {
        exposure_ev: -1.0,
        tonemap: ToneMap::Filmic,
    };
    assert_eq!(look.encode(1.0), 206);
    assert!(png1.iter().all(|&c| c == 206), "{:?}", &png1[..6]);
}

#[test]
fn environment_map_flags_and_sidecar_keys() {
    let dir = tmpdir("envmap");
    // Upper half 0.25 (rows 0..=2 of 5: v <= 1/2), lower half 4: the plane sees only the
    // upper half, so with scale 4 every pixel is 0.5 * 0.25 * 4 = 0.5.
    let hdr = dir.join("sky.hdr");
    write_hdr(&hdr, 8, 5, |j| {
        if j <= 2 {
            [0.25, 0.25, 0.125]
        } else {
            [4.0; 3]
        }
    });
    let obj = plane_scene(&dir, None);
    let hdr_s = hdr.display().to_string();
    let mut args = CAMERA.to_vec();
    args.extend([
        "--envmap",
        &hdr_s,
        "--envmap-scale",
        "4",
        "--envmap-rotate",
        "37",
    ]);
    let (_, [r, g, b], _) = render(&dir, &obj, "map", &args);
    assert_estimate("R", &r, 0.5);
    assert_estimate("G", &g, 0.5);
    assert_estimate("B", &b, 0.25);

    // The same map from the sidecar (file relative to it), camera flags over its camera.
    let sub = dir.join("scene");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::copy(&hdr, sub.join("sky.hdr")).unwrap();
    let obj = plane_scene(
        &sub,
        Some(
            "envmap = { file = \"sky.hdr\", scale = 2.0 }\n[camera]\nposition = [0.0, 9.0, 1.0]\ntarget = [0.0, 0.0, 0.0]\n",
        ),
    );
    let mut args = CAMERA.to_vec();
    args.extend(["--envmap-scale", "4"]); // overrides the sidecar's 2
    let (_, [r, ..], depth) = render(&sub, &obj, "side", &args);
    assert_estimate("R", &r, 0.5);
    assert!((depth[8 * 16 + 8] - 3.0).abs() < 0.01);
    // Without flags the sidecar's scale and camera hold.
    let (_, [r, ..], depth) = render(&sub, &obj, "side2", &[]);
    assert_estimate("R", &r, 0.25);
    let c = depth[8 * 16 + 8];
    assert!((c - 82f32.sqrt()).abs() < 0.05, "centre depth {c}");
    // --environment replaces the sidecar's map.
    let (_, [r, ..], _) = render(&sub, &obj, "side3", &["--environment", "0.2,0.2,0.2"]);
    assert_all_near("R", &r, 0.1, 1e-6);
}

#[test]
fn sun_disc_overhead_gives_albedo_times_irradiance_over_pi() {
    let dir = tmpdir("sun");
    let obj = plane_scene(&dir, None);
    // E = 2 pi: expected radiance 0.5 * 2 pi / pi = 1. Found by BSDF sampling alone here
    // (cosine lobe: a 10-degree disc overhead is hit with probability sin^2(5 deg) = 0.0076),
    // so the mean over 16 x 16 pixels x 1024 spp (about 2000 hits) has a ~2.2% error.
    let (png, exr) = (dir.join("s.png"), dir.join("s.exr"));
    let (obj_s, png_s, exr_s) = (
        obj.display().to_string(),
        png.display().to_string(),
        exr.display().to_string(),
    );
    let mut args = vec![
        "render",
        &obj_s,
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1024",
        "--quiet",
        "--out",
        &png_s,
        "--exr",
        &exr_s,
        "--sun",
        "0,1,0",
        "--sun-irradiance",
        "6.2831853,6.2831853,6.2831853",
        "--sun-angle",
        "10",
    ];
    args.extend(CAMERA);
    let out = clustray(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = read_exr(&exr).unwrap();
    let r = img.channel("R").unwrap();
    let mean = r.iter().map(|&v| v as f64).sum::<f64>() / r.len() as f64;
    assert!((mean - 1.0).abs() < 0.08, "mean {mean}");
}

#[test]
fn camera_flags_equal_to_the_sidecar_change_nothing() {
    let dir = tmpdir("camera");
    let cornell = common::root().join("scenes/cornell-box.obj");
    let render_to = |tag: &str, extra: &[&str]| {
        let p = dir.join(format!("{tag}.png"));
        let (c, ps) = (cornell.display().to_string(), p.display().to_string());
        let mut args = vec![
            "render", &c, "--width", "24", "--height", "24", "--spp", "2", "--quiet", "--out", &ps,
        ];
        args.extend(extra);
        let out = clustray(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(p).unwrap()
    };
    let a = render_to("a", &[]);
    let b = render_to(
        "b",
        &[
            "--camera-position=278,273,-800",
            "--camera-target=278,273,0",
            "--camera-up=0,1,0",
            "--fov=39.3",
        ],
    );
    assert_eq!(a, b);
    let c = render_to("c", &["--camera-position=278,273,-700"]);
    assert_ne!(a, c);
}

#[test]
fn bad_flags_exit_2_with_one_line_naming_flag_and_value() {
    let dir = tmpdir("bad");
    let obj = plane_scene(&dir, None);
    let (obj_s, out_s) = (
        obj.display().to_string(),
        dir.join("x.png").display().to_string(),
    );
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (vec!["--sun", "0,0,0"], &["--sun", "0,0,0", "non-zero"]),
        (vec!["--sun", "1,2"], &["--sun", "1,2", "three"]),
        (vec!["--sun=-1,2,x"], &["--sun", "'x'"]),
        (
            vec!["--environment", "1,-1,1"],
            &["--environment", "1,-1,1", "non-negative"],
        ),
        (vec!["--environment", "nan,0,0"], &["--environment", "nan"]),
        (
            vec!["--sun", "0,1,0", "--sun-irradiance", "1,1,-2"],
            &["--sun-irradiance", "-2"],
        ),
        (
            vec!["--sun", "0,1,0", "--sun-angle", "200"],
            &["--sun-angle", "200"],
        ),
        (vec!["--sun-angle", "1"], &["--sun-angle", "sun direction"]),
        (vec!["--fov", "0"], &["--fov", "0"]),
        (vec!["--fov", "180"], &["--fov", "180"]),
        (vec!["--fov", "-5"], &["--fov", "-5"]),
        (
            vec!["--camera-position", "1,2"],
            &["--camera-position", "1,2"],
        ),
        (vec!["--camera-up", "0,0,0"], &["--camera-up", "0,0,0"]),
        (
            vec!["--camera-position", "1,1,1", "--camera-target", "1,1,1"],
            &["--camera-target"],
        ),
        (vec!["--camera-up", "0,0,5"], &["parallel", "--camera-up"]),
        (
            vec!["--envmap", "/no/such/sky.exr"],
            &["--envmap", "/no/such/sky.exr", "not found"],
        ),
        (
            vec!["--envmap-scale", "2"],
            &["--envmap-scale", "environment map"],
        ),
        // The library's rule, as the C ABI and the sidecar say it (`sky.envmap_scale = -2
        // must be...`, `envmap.scale = -2 must be...`).
        (
            vec![
                "--envmap",
                concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/tests/data/reference/cornell-box-mitsuba.exr"
                ),
                "--envmap-scale",
                "-2",
            ],
            &["--envmap-scale -2 must be finite and non-negative"],
        ),
        (
            vec!["--environment", "1,1,1", "--envmap", "/x.hdr"],
            &["--environment", "--envmap"],
        ),
        (vec!["--tonemap", "aces"], &["--tonemap", "aces"]),
        (vec!["--exposure", "inf"], &["--exposure", "inf"]),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["render", &obj_s, "--out", &out_s];
        args.extend(extra.iter());
        let out = clustray(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{extra:?}: {err:?} lacks {n}");
        }
    }
    assert!(!dir.join("x.png").exists());
}

#[test]
fn broken_sky_inputs_fail_naming_the_file() {
    let dir = tmpdir("broken");
    // An envmap that is not an image.
    let junk = dir.join("junk.hdr");
    std::fs::write(&junk, b"not a radiance file").unwrap();
    let obj = plane_scene(&dir, None);
    let (obj_s, out_s, junk_s) = (
        obj.display().to_string(),
        dir.join("x.png").display().to_string(),
        junk.display().to_string(),
    );
    let out = clustray(&["render", &obj_s, "--out", &out_s, "--envmap", &junk_s]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&junk_s), "{err}");
    // A sidecar sun with a bad value: its file and line.
    let obj = plane_scene(
        &dir,
        Some("width = 8\n[sun]\ndirection = [0.0, 0.0, 0.0]\n"),
    );
    let out = clustray(&["render", &obj.display().to_string(), "--out", &out_s]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("plane.toml:3") && err.contains("sun.direction"),
        "{err}"
    );
    // A sidecar naming a missing map.
    let obj = plane_scene(&dir, Some("envmap = { file = \"gone.exr\" }\n"));
    let out = clustray(&["render", &obj.display().to_string(), "--out", &out_s]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("gone.exr"), "{err}");
    assert!(!dir.join("x.png").exists());
}

#[test]
fn delta_sun_overhead_gives_albedo_times_irradiance_over_pi_exactly() {
    // A sun of diameter 0 straight above: next-event estimation alone reaches it, and every
    // shading point of the plane sees it at normal incidence: 0.5 * E / pi with E = 2 pi is 1
    // in every pixel (no randomness left but the pixel jitter).
    let dir = tmpdir("delta-sun");
    let obj = plane_scene(&dir, None);
    let mut args = CAMERA.to_vec();
    args.extend([
        "--sun",
        "0,1,0",
        "--sun-irradiance",
        "6.2831853,3.14159265,0",
    ]);
    let (_, [r, g, b], _) = render(&dir, &obj, "delta", &args);
    assert_all_near("R", &r, 1.0, 1e-4);
    assert_all_near("G", &g, 0.5, 1e-4);
    assert_all_near("B", &b, 0.0, 1e-6);
}
