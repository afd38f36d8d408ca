//! The `clustray render` command as a user runs it.

#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use cli_support::{clustray, cornell as scene, tmpdir};
use std::path::Path;
use std::process::Command;

fn render(dir: &Path, tag: &str, extra: &[&str]) -> (Vec<u8>, Vec<u8>) {
    let png = dir.join(format!("{tag}.png"));
    let exr = dir.join(format!("{tag}.exr"));
    let mut args = vec![
        "render",
        &scene_str(),
        "--width",
        "32",
        "--height",
        "24",
        "--spp",
        "4",
        "--quiet",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    args.extend(["--out".into(), png.display().to_string()]);
    args.extend(["--exr".into(), exr.display().to_string()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = clustray(&refs);
    assert!(
        out.status.success(),
        "clustray {refs:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (std::fs::read(png).unwrap(), std::fs::read(exr).unwrap())
}

fn scene_str() -> String {
    scene()
}

#[test]
fn orders_and_threads_give_byte_identical_files() {
    let dir = tmpdir("cli_orders");
    for backend in ["embree", "bvh"] {
        let base = render(
            &dir,
            &format!("{backend}-gen"),
            &["--backend", backend, "--order", "generation"],
        );
        for (tag, extra) in [
            ("random", vec!["--order", "random"]),
            ("clustered", vec!["--order", "clustered"]),
            (
                "clustered-1t",
                vec!["--order", "clustered", "--threads", "1"],
            ),
            (
                "clustered-eps3",
                vec![
                    "--order",
                    "clustered",
                    "--cluster-angle",
                    "3",
                    "--cluster-cells",
                    "8",
                ],
            ),
        ] {
            let mut e = extra.clone();
            e.extend(["--backend", backend]);
            let got = render(&dir, &format!("{backend}-{tag}"), &e);
            assert!(
                got.0 == base.0,
                "{backend} {tag}: PNG differs from generation order"
            );
            assert!(
                got.1 == base.1,
                "{backend} {tag}: EXR differs from generation order"
            );
        }
    }
    // No temp files left behind.
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            name.ends_with(".png") || name.ends_with(".exr"),
            "left over: {name}"
        );
    }
}

#[test]
fn exr_holds_every_layer_and_layers_sum_to_beauty() {
    let dir = tmpdir("cli_exr");
    render(&dir, "a", &[]);
    let img = clustray::image_io::read_exr(&dir.join("a.exr")).unwrap();
    for c in [
        "R",
        "G",
        "B",
        "direct.R",
        "specular.G",
        "indirect.B",
        "caustics.R",
        "albedo.G",
        "normal.X",
        "depth.Z",
    ] {
        assert!(img.channel(c).is_some(), "missing channel {c}");
    }
    for ch in ["R", "G", "B"] {
        let beauty = img.channel(ch).unwrap();
        let parts: Vec<&[f32]> = ["direct", "specular", "indirect", "caustics"]
            .iter()
            .map(|l| img.channel(&format!("{l}.{ch}")).unwrap())
            .collect();
        for i in 0..beauty.len() {
            let sum: f32 = parts.iter().map(|p| p[i]).sum();
            assert!(
                (sum - beauty[i]).abs() <= 1e-4 * beauty[i].abs().max(1.0),
                "{ch} pixel {i}"
            );
        }
    }
    if Command::new("exrheader").arg("--help").output().is_ok() {
        let out = Command::new("exrheader")
            .arg(dir.join("a.exr"))
            .output()
            .unwrap();
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("caustics.R") && text.contains("zip"),
            "{text}"
        );
    }
}

#[test]
fn bad_parameters_exit_2_with_one_line_before_work() {
    let dir = tmpdir("cli_bad");
    let out_png = dir.join("x.png").display().to_string();
    let s = scene();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--spp", "0"], "--spp"),
        (vec!["--width", "0"], "--width 0"),
        (vec!["--height", "100000"], "--height 100000"),
        (vec!["--max-depth", "100000"], "--max-depth"),
        (vec!["--cluster-angle", "0"], "--cluster-angle"),
        (vec!["--cluster-angle", "360"], "--cluster-angle"),
        (vec!["--cluster-cells", "100000"], "--cluster-cells"),
        (vec!["--backend", "optix"], "--backend"),
        (vec!["--embree-mode", "fast"], "--embree-mode"),
        (vec!["--build-quality", "best"], "--build-quality"),
        (vec!["--order", "sideways"], "sideways"),
        (vec!["--threads", "0"], "--threads"),
        (vec!["--spp", "-3"], "-3"),
        (
            vec!["--caustics", "photons", "--photons", "0"],
            "--photons 0",
        ),
        (
            vec!["--caustics", "photons", "--photon-radius", "0"],
            "--photon-radius 0",
        ),
        (
            vec!["--caustics", "photons", "--photon-radius=-1"],
            "--photon-radius -1",
        ),
        (vec!["--photons", "1000"], "--caustics photons"),
        (vec!["--caustics", "beams"], "beams"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["render", &s, "--out", &out_png];
        args.extend(extra.iter());
        let out = clustray(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains(needle),
            "{extra:?}: message {err:?} lacks {needle}"
        );
    }
    // Unwritable / missing output directory.
    for bad in ["/nonexistent-dir/x.png", "/proc/x.png"] {
        let out = clustray(&["render", &s, "--out", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains(bad), "{bad}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "nothing may be written"
    );
}

#[test]
fn missing_scene_is_named() {
    let dir = tmpdir("cli_missing");
    let out = clustray(&[
        "render",
        "/no/such/scene.obj",
        "--out",
        &dir.join("x.png").display().to_string(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(err.contains("/no/such/scene.obj"), "{err}");
}

#[test]
fn summary_gives_load_and_build_time_and_the_build_quality() {
    let dir = tmpdir("cli_quality");
    for (backend, quality, expect) in [
        ("embree", None, "high"),
        ("embree", Some("low"), "low"),
        ("bvh", Some("medium"), "medium"),
    ] {
        let png = dir.join("q.png").display().to_string();
        let stats = dir.join("q.json").display().to_string();
        let s = scene();
        let mut args = vec![
            "render",
            &s,
            "--width",
            "16",
            "--height",
            "16",
            "--spp",
            "1",
            "--backend",
            backend,
            "--out",
            &png,
            "--stats-json",
            &stats,
        ];
        if let Some(q) = quality {
            args.extend(["--build-quality", q]);
        }
        let out = clustray(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        let first = text.lines().next().unwrap();
        // The established fields first, the new ones at the end.
        assert!(first.starts_with("rendered "), "{first}");
        let (head, tail) = first.split_once("(scene load + build ").expect(first);
        assert!(head.contains(" Mrays/s "), "{first}");
        let (sum, rest) = tail.split_once(" s), traced in ").expect(first);
        let (_order, rest) = rest.split_once(" order; load ").expect(first);
        let (load, rest) = rest.split_once(" s, build ").expect(first);
        let (build, rest) = rest.split_once(" s (").expect(first);
        assert_eq!(rest, format!("{expect} quality)"), "{first}");
        let [sum, load, build]: [f64; 3] = [sum, load, build].map(|x| x.parse().expect(first));
        assert!((sum - load - build).abs() <= 0.011, "{first}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(json["build_quality"], expect, "{json}");
        let j = |k: &str| json[k].as_f64().expect(k);
        assert!((j("load_s") - load).abs() <= 0.006, "{json}");
        assert!((j("build_s") - build).abs() <= 0.006, "{json}");
        assert!(
            text.lines().any(|l| l.starts_with("total: ordering ")),
            "{text}"
        );
    }
}

#[test]
fn embree_modes_the_linked_embree_lacks_exit_2_naming_the_mode_and_the_version() {
    use clustray::backend::embree::EmbreeMode;
    // The version the loaded library reports of itself, not the one clustray was built with.
    let version = clustray::embree::Device::new().unwrap().version();
    let v = clustray(&["--version"]);
    let line = String::from_utf8_lossy(&v.stdout).into_owned();
    assert!(line.contains(&format!("Embree {version}")), "{line}");
    let dir = tmpdir("cli_embree_modes");
    let out_png = dir.join("x.png").display().to_string();
    let s = scene();
    let mut lacking = 0;
    for mode in EmbreeMode::ALL {
        let out = clustray(&[
            "render",
            &s,
            "--out",
            &out_png,
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "1",
            "--embree-mode",
            mode.as_str(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        if mode.available() {
            assert_eq!(out.status.code(), Some(0), "{mode:?}: {err}");
            continue;
        }
        lacking += 1;
        assert_eq!(out.status.code(), Some(2), "{mode:?}: {err}");
        assert!(err.contains(mode.as_str()), "{err}");
        assert!(err.contains(&format!("Embree {version}")), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    // Embree 4 has no ray streams; Embree 3 has every mode.
    let expected = if clustray::embree::EMBREE_MAJOR == 4 {
        2
    } else {
        0
    };
    assert_eq!(lacking, expected);
}

/// `--caustics photons` prints its photon passes in the summary and the JSON, and the EXR's
/// layers still add up to the beauty.
#[test]
fn photon_caustics_are_reported_and_keep_the_layers_exact() {
    let dir = tmpdir("cli_photons");
    let json = dir.join("s.json");
    let png = dir.join("p.png").display().to_string();
    let exr = dir.join("p.exr");
    let scene = common::unzip::shared_scene_dir("CornellBox").join("CornellBox-Sphere.obj");
    let out = clustray(&[
        "render",
        scene.to_str().unwrap(),
        "--width",
        "24",
        "--height",
        "24",
        "--spp",
        "2",
        "--caustics",
        "photons",
        "--photons",
        "5000",
        "--out",
        &png,
        "--exr",
        exr.to_str().unwrap(),
        "--stats-json",
        json.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.lines()
            .any(|l| l.starts_with("photons: 2 pass(es) of 5000 photons")),
        "{text}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["caustics"], "photons");
    assert_eq!(v["photons"]["per_pass"], 5000);
    assert!(v["photons"]["rays"].as_u64().unwrap() > 0);
    let img = clustray::image_io::read_exr(&exr).expect("exr");
    let ch = |name: &str| {
        img.channel(name)
            .unwrap_or_else(|| panic!("no channel {name}"))
            .to_vec()
    };
    for c in ["R", "G", "B"] {
        let beauty = ch(c);
        let layers: Vec<Vec<f32>> = ["direct", "specular", "indirect", "caustics"]
            .iter()
            .map(|l| ch(&format!("{l}.{c}")))
            .collect();
        for (i, b) in beauty.iter().enumerate() {
            let sum: f32 = layers.iter().map(|l| l[i]).sum();
            assert!(
                (sum - b).abs() <= 1e-3 * b.abs().max(1.0),
                "{c} {i}: {sum} vs {b}"
            );
        }
    }
}
