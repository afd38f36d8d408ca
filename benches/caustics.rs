//! Caustics by photons against caustics by path tracing, and ray orders on photon streams.
//!
//! `cargo bench --bench caustics -- [converge|orders|all] [--quick]`
//!
//! **converge**: McGuire's CornellBox-Sphere (a glass and a mirror sphere under a small
//! ceiling light) and CornellBox-Water, camera (0, 1, 3.9) looking at (0, 1, 0), vertical fov
//! 40, depth 6, 96x96. A long path-traced render is the reference of the caustics layer; then
//! path tracing and photons at growing sample counts, each timed (median of three, wall
//! clock, whole render including the photon passes) with the RMSE of its caustics layer
//! against the reference. The equal-time ratio compares each photon render's RMSE with path
//! tracing's at the same time (path tracing's RMSE falls as t^-1/2; it is interpolated on
//! log-log axes between its runs).
//!
//! **orders**: the photon passes of a render on a generated scene of 3M triangles (gen3m) whose
//! objects are half glass, in generation, random and clustered order on both backends:
//! photon-ray trace seconds and the whole photon pass, medians of three; the images'
//! bits compared across orders.

#[path = "../tests/common/unzip.rs"]
mod unzip;

use clustray::backend::bvh::BvhMode;
use clustray::backend::embree::EmbreeMode;
use clustray::backend::{build, BackendChoice, BuildQuality};
use clustray::cluster::Order;
use clustray::render::{
    render, Caustics, Control, DepthStats, Film, Layer, PhotonParams, RenderSettings, RenderStats,
};
use clustray::scene::{load_obj, CameraDesc, LoadOptions, Material, MaterialKind, Scene};
use glam::Vec3;
use std::time::Instant;

fn camera() -> CameraDesc {
    CameraDesc {
        position: Vec3::new(0.0, 1.0, 3.9),
        target: Vec3::new(0.0, 1.0, 0.0),
        up: Vec3::Y,
        fov_y_deg: 40.0,
    }
}

fn settings(size: u32, spp: u32, caustics: Caustics, seed: u32) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        spp,
        max_depth: 6,
        seed,
        camera: Some(camera()),
        caustics,
        ..RenderSettings::default()
    }
}

fn caustics_layer(f: &Film) -> Vec<f64> {
    f.layers[Layer::Caustics as usize]
        .iter()
        .map(|c| f64::from(c.x + c.y + c.z) / 3.0 / f64::from(f.spp))
        .collect()
}

/// With `CAUSTICS_PNG=DIR`: the layer as a PNG (scaled so that `scale` is white).
fn dump(values: &[f64], size: u32, scale: f64, name: &str) {
    let Ok(dir) = std::env::var("CAUSTICS_PNG") else {
        return;
    };
    let px: Vec<u8> = values
        .iter()
        .map(|v| ((v / scale).clamp(0.0, 1.0).sqrt() * 255.0) as u8)
        .collect();
    let path = std::path::Path::new(&dir).join(format!("{name}.png"));
    image::GrayImage::from_raw(size, size, px)
        .map(|i| i.save(&path))
        .expect("size")
        .expect("png");
}

fn rmse(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len() as f64).sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Renders three times; the median wall time and the first film and stats.
fn timed(
    scene: &Scene,
    backend: &dyn clustray::backend::Backend,
    s: &RenderSettings,
) -> (f64, Film, RenderStats) {
    let mut times = Vec::new();
    let mut first = None;
    for _ in 0..3 {
        let t = Instant::now();
        let (f, st) = render(scene, backend, s, &mut Control::default()).expect("render");
        times.push(t.elapsed().as_secs_f64());
        first.get_or_insert((f, st));
    }
    let (f, st) = first.expect("three renders");
    (median(times), f, st)
}

fn converge(quick: bool) {
    let size = if quick { 48 } else { 96 };
    let ref_spp = if quick { 2048 } else { 16384 };
    let dir = unzip::shared_scene_dir("CornellBox");
    for name in ["CornellBox-Sphere.obj", "CornellBox-Water.obj"] {
        let scene = load_obj(&dir.join(name), &LoadOptions::default()).expect("scene");
        let built = build(
            &scene,
            BackendChoice::Embree(EmbreeMode::Auto),
            BuildQuality::High,
        )
        .expect("backend");
        let b = built.backend.as_ref();
        let t = Instant::now();
        let (reference, _) = render(
            &scene,
            b,
            &settings(size, ref_spp, Caustics::Paths, 7),
            &mut Control::default(),
        )
        .expect("reference");
        let reference = caustics_layer(&reference);
        let mean = reference.iter().sum::<f64>() / reference.len() as f64;
        let peak = 20.0 * mean;
        dump(&reference, size, peak, &format!("{name}-reference"));
        println!(
            "{name} {size}x{size}, depth 6: reference = paths at {ref_spp} spp ({:.1} s), mean caustic radiance {mean:.5}",
            t.elapsed().as_secs_f64()
        );
        println!("mode     spp   photons/pass   seconds   caustics RMSE (rel. to mean)   paths' RMSE at equal time   ratio");
        let mut path_runs: Vec<(f64, f64)> = Vec::new();
        for spp in [16u32, 64, 256, 1024] {
            let (sec, f, _) = timed(&scene, b, &settings(size, spp, Caustics::Paths, 1));
            let e = rmse(&caustics_layer(&f), &reference);
            dump(
                &caustics_layer(&f),
                size,
                peak,
                &format!("{name}-paths-{spp}"),
            );
            println!(
                "paths   {spp:5}   {:>12}   {sec:7.3}   {e:.6} ({:.3})",
                "-",
                e / mean
            );
            path_runs.push((sec, e));
        }
        // Path tracing's error at time t: from the run nearest in time, as e ~ t^-1/2.
        let paths_at = |t: f64| {
            let (t0, e0) = path_runs
                .iter()
                .copied()
                .min_by(|a, b| {
                    (a.0.ln() - t.ln())
                        .abs()
                        .total_cmp(&(b.0.ln() - t.ln()).abs())
                })
                .unwrap_or((1.0, 0.0));
            e0 * (t0 / t).sqrt()
        };
        let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f32>().ok());
        let radius = env("CAUSTICS_RADIUS");
        let per_pass = env("CAUSTICS_PER_PASS").map_or(16384, |v| v as u32);
        for spp in [4u32, 16, 64, 256] {
            let c = Caustics::Photons(PhotonParams {
                per_pass: Some(per_pass),
                radius,
            });
            let (sec, f, st) = timed(&scene, b, &settings(size, spp, c, 1));
            let e = rmse(&caustics_layer(&f), &reference);
            dump(
                &caustics_layer(&f),
                size,
                peak,
                &format!("{name}-photons-{spp}"),
            );
            let p = paths_at(sec);
            let ph = st.photons.unwrap_or_default();
            println!(
                "photons {spp:5}   {per_pass:12}   {sec:7.3}   {e:.6} ({:.3})   {p:.6}   {:.2}x   (photon passes {:.3} s, radius {:.4} -> {:.4})",
                e / mean,
                e / p,
                ph.seconds,
                ph.radius.0,
                ph.radius.1
            );
        }
        println!();
    }
}

/// The generated room (gen3m: 3M triangles) with every other object's material turned to glass.
fn glass_mix(triangles: usize) -> Scene {
    use clustray::scene::generate::{generate, write_scene, GenParams};
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("caustics-bench");
    std::fs::create_dir_all(&dir).expect("bench folder");
    let obj = dir.join(format!("gen{triangles}.obj"));
    if !obj.exists() {
        let g = generate(&GenParams {
            triangles,
            seed: 1,
            base: None,
        })
        .expect("generate");
        write_scene(&g, &obj).expect("write");
    }
    let mut scene = load_obj(&obj, &LoadOptions::default()).expect("load");
    let glass: Vec<usize> = scene
        .materials
        .iter()
        .enumerate()
        .filter(|(_, m)| m.name.starts_with("obj"))
        .map(|(i, _)| i)
        .step_by(2)
        .collect();
    for i in glass {
        let name = scene.materials[i].name.clone();
        scene.materials[i] = Material {
            kind: MaterialKind::Dielectric,
            ior: 1.5,
            transmission: Vec3::ONE,
            ..Material::diffuse(&name, Vec3::ZERO)
        };
    }
    scene
}

fn orders(quick: bool) {
    let triangles = if quick { 100_000 } else { 3_000_000 };
    let scene = glass_mix(triangles);
    let (size, spp, per_pass) = if quick {
        (64, 2, 65_536)
    } else {
        (256, 4, 1 << 20)
    };
    println!(
        "generated room, {triangles} triangles, every other object glass; {size}x{size} {spp} spp depth 6, {per_pass} photons per pass"
    );
    println!("backend  order        photon rays   photon trace s   photon passes s   ns/photon ray (trace)   image bits");
    for choice in [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ] {
        let built = build(&scene, choice, BuildQuality::for_triangles(triangles)).expect("backend");
        let mut first_bits: Option<Vec<u32>> = None;
        for order in [Order::Generation, Order::Random, Order::Clustered] {
            let c = Caustics::Photons(PhotonParams {
                per_pass: Some(per_pass),
                radius: None,
            });
            let s = RenderSettings {
                order,
                camera: None,
                ..settings(size, spp, c, 1)
            };
            let mut trace = Vec::new();
            let mut whole = Vec::new();
            let mut rays = 0;
            let mut bits = Vec::new();
            for _ in 0..3 {
                let (f, st) = render(&scene, built.backend.as_ref(), &s, &mut Control::default())
                    .expect("render");
                let ph = st.photons.unwrap_or_default();
                let (_, t, _) = DepthStats::stage_sums(&ph.depths);
                trace.push(t);
                whole.push(ph.seconds);
                rays = ph.rays();
                bits = f
                    .beauty
                    .iter()
                    .flat_map(|c| c.to_array())
                    .map(f32::to_bits)
                    .collect();
            }
            let same = match &first_bits {
                None => {
                    first_bits = Some(bits);
                    "reference"
                }
                Some(b) if *b == bits => "identical",
                Some(_) => "DIFFERENT",
            };
            let t = median(trace);
            println!(
                "{:7}  {:11}  {rays:11}   {t:14.3}   {:15.3}   {:21.1}   {same}",
                choice.name(),
                order.as_str(),
                median(whole),
                t * 1e9 / rays.max(1) as f64 * rayon::current_num_threads() as f64
            );
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let what = args
        .iter()
        .find(|a| matches!(a.as_str(), "converge" | "orders" | "all"))
        .map(String::as_str)
        .unwrap_or("all");
    if matches!(what, "converge" | "all") {
        converge(quick);
    }
    if matches!(what, "orders" | "all") {
        orders(quick);
    }
}
