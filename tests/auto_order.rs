//! `--order auto` on a render large enough to measure (a scene of 500K triangles, 36 passes):
//! the summary says what it measured and chose, `--stats-json` carries the same, and the image
//! is the one pixel order gives, bit for bit.

#[path = "cli_support/mod.rs"]
mod cli_support;

use cli_support::{clustray, tmpdir};

#[test]
fn auto_measures_a_large_render_and_keeps_the_pixel_order_image() {
    let dir = tmpdir("auto_order");
    let obj = dir.join("big.obj");
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.obj");
    let out = clustray(&[
        "gen-scene",
        "--triangles",
        "500000",
        "--mesh",
        base,
        "--out",
        &obj.display().to_string(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let render = |order: &str| {
        let png = dir.join(format!("{order}.png"));
        let json = dir.join(format!("{order}.json"));
        let out = clustray(&[
            "render",
            &obj.display().to_string(),
            "--width",
            "96",
            "--height",
            "48",
            "--spp",
            "4",
            "--max-depth",
            "2",
            // 128 pixels a pass: 36 passes.
            "--max-paths",
            "512",
            "--threads",
            "2",
            "--order",
            order,
            "--out",
            &png.display().to_string(),
            "--stats-json",
            &json.display().to_string(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).expect("stats written")).expect("JSON");
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            std::fs::read(&png).expect("image written"),
            json,
        )
    };
    let (summary, auto_png, auto_json) = render("auto");
    let (_, generation_png, generation_json) = render("generation");
    let line = summary
        .lines()
        .find(|l| l.starts_with("auto: measured "))
        .unwrap_or_else(|| panic!("no auto line in\n{summary}"));
    let probe = &auto_json["auto_probe"];
    let chosen = probe["chosen"].as_str().expect("chosen order");
    assert!(["generation", "clustered"].contains(&chosen), "{probe}");
    assert!(
        line.ends_with(&format!("rendered the rest {chosen}")),
        "{line}"
    );
    assert_eq!(auto_json["resolved_order"], chosen);
    // Four pairs of passes of 128 pixels.
    assert_eq!(probe["pixels"], 1024);
    assert!(probe["generation_ns_per_ray"].as_f64().unwrap() > 0.0);
    assert!(probe["clustered_ns_per_ray"].as_f64().unwrap() > 0.0);
    assert!(generation_json["auto_probe"].is_null());
    // Every pixel once: the rays of the pixel-order render.
    assert_eq!(auto_json["rays"], generation_json["rays"]);
    assert!(auto_png == generation_png, "auto changed the image");
    let _ = std::fs::remove_dir_all(&dir);
}
