//! `clustray bench` end to end on the Cornell box with tiny sizes: the JSON report parses and
//! has the report's documented fields; bad parameters exit with status 2.

#[path = "cli_support/mod.rs"]
mod cli_support;

use cli_support::{command as clustray, stdout_json};

const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.obj");

#[test]
fn bench_json_has_the_required_fields() {
    let out = clustray()
        .args([
            "bench",
            SCENE,
            "--rays",
            "6000",
            "--reps",
            "2",
            "--threads",
            "1",
            "--json",
            "-q",
            "--sweep",
            "angle",
            "--sweep-angles",
            "10,45",
        ])
        .output()
        .unwrap();
    let v = stdout_json(&out);
    assert!(v["scene"].as_str().unwrap().ends_with("cornell-box.obj"));
    assert!(v["triangles"].as_u64().unwrap() > 10);
    let rays = v["rays"].as_u64().unwrap();
    assert!(rays > 0 && rays <= 6000, "{rays}");
    let results = v["results"].as_array().unwrap();
    // Embree: its modes (Embree 3: single, incoherent and coherent stream, packets of eight;
    // Embree 4: single and packets of 4/8/16 with either hint) x 3 orders; BVH: 2 modes x 3.
    let embree_modes = if clustray::embree::HAS_STREAMS { 4 } else { 7 };
    assert_eq!(
        clustray::bench::Engine::all_of(clustray::bench::BackendKind::Embree).len(),
        embree_modes
    );
    assert_eq!(results.len(), 3 * embree_modes + 3 * 2);
    let mut baseline = 0;
    for r in results {
        let backend = r["backend"].as_str().unwrap();
        assert!(backend == "embree" || backend == "bvh");
        let order = r["order"].as_str().unwrap();
        assert!(["generation", "random", "clustered"].contains(&order));
        assert!(r["mode"].is_string());
        assert_eq!(r["threads"].as_u64(), Some(1));
        for k in [
            "mrays_per_s",
            "order_ns_per_ray",
            "mrays_per_s_incl_order",
            "ratio_vs_embree_random",
        ] {
            let x = r[k].as_f64().unwrap_or_else(|| panic!("{k} is a number"));
            assert!(x.is_finite() && x > 0.0, "{k} = {x}");
        }
        assert!(r["mrays_per_s_incl_order"].as_f64() <= r["mrays_per_s"].as_f64());
        match backend {
            "bvh" => assert!(r["nodes_per_ray"].as_f64().unwrap() > 0.0),
            _ => assert!(r["nodes_per_ray"].is_null()),
        }
        if backend == "embree" && r["mode"] == "single" && order == "random" {
            baseline += 1;
            let ratio = r["ratio_vs_embree_random"].as_f64().unwrap();
            let expect =
                r["mrays_per_s_incl_order"].as_f64().unwrap() / r["mrays_per_s"].as_f64().unwrap();
            assert!((ratio - expect).abs() < 1e-9);
        }
    }
    assert_eq!(baseline, 1);
    let sweeps = v["sweeps"].as_array().unwrap();
    assert_eq!(sweeps.len(), 2);
    assert!(sweeps[0]["clusters"].as_u64().unwrap() >= sweeps[1]["clusters"].as_u64().unwrap());
}

/// `clustray bench` of the Cornell box on 3000 rays, one repetition, quiet, with `extra`.
fn small_bench(extra: &[&str]) -> std::process::Output {
    clustray()
        .args(["bench", SCENE, "--rays", "3000", "--reps", "1", "-q"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn only_and_table_output() {
    let out = small_bench(&["--threads", "1", "--only", "clustered,bvh,cluster"]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("Mrays/s"), "{table}");
    assert_eq!(table.lines().filter(|l| l.starts_with("bvh")).count(), 1);
    // The cache-profiling baseline: order but trace nothing.
    let v = stdout_json(&small_bench(&["--only", "random,none", "--json"]));
    assert!(v["results"].as_array().unwrap().is_empty());
}

#[test]
fn bad_parameters_exit_2() {
    for args in [
        vec!["bench", SCENE, "--backend", "optix"],
        vec!["bench", SCENE, "--sweep", "depth"],
        vec!["bench", SCENE, "--threads", "0"],
        vec!["bench", SCENE, "--cluster-angle", "0"],
        vec!["bench", SCENE, "--only", "sorted,embree"],
        vec!["bench", "/nonexistent/scene.obj"],
        vec!["gen-scene", "--triangles", "10", "--out", "x.obj"],
    ] {
        let out = clustray().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn bench_render_reports_the_build_quality_it_was_given_and_identical_images() {
    for (flag, want) in [(None, "high"), (Some("low"), "low")] {
        let mut args = vec![
            "bench",
            SCENE,
            "--render",
            "--width",
            "16",
            "--height",
            "16",
            "--spp",
            "1",
            "--reps",
            "1",
            "--threads",
            "1",
            "--json",
            "-q",
        ];
        if let Some(q) = flag {
            args.extend(["--build-quality", q]);
        }
        let out = clustray().args(&args).output().unwrap();
        let v = stdout_json(&out);
        let reports = v
            .as_array()
            .expect("one report per backend and thread count");
        assert!(!reports.is_empty());
        for r in reports {
            assert_eq!(r["build_quality"], want, "{flag:?}: {r}");
            assert_eq!(r["images_identical"], true, "{r}");
        }
    }
}
