//! Caustics by photons (`--caustics photons`): the photon streams go through the same ordered,
//! clustered trace as camera paths, every order gives the same bits on each backend, the
//! layers still add up to the beauty, and the photon estimate agrees with path tracing's
//! caustics (an independent estimator of the same light) where both have converged.

mod common;

use clustray::backend::bvh::BvhMode;
use clustray::backend::embree::EmbreeMode;
use clustray::backend::{build, BackendChoice, BuildQuality};
use clustray::cluster::Order;
use clustray::render::{render, Caustics, Control, Film, Layer, PhotonParams, RenderSettings};
use clustray::scene::{CameraDesc, Scene};
use common::unzip::shared_scene_dir;
use glam::Vec3;

fn sphere_box() -> Scene {
    common::load(&shared_scene_dir("CornellBox").join("CornellBox-Sphere.obj"))
}

fn settings(size: u32, spp: u32, caustics: Caustics) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        spp,
        max_depth: 6,
        camera: Some(CameraDesc {
            position: Vec3::new(0.0, 1.0, 3.9),
            target: Vec3::new(0.0, 1.0, 0.0),
            up: Vec3::Y,
            fov_y_deg: 40.0,
        }),
        caustics,
        ..RenderSettings::default()
    }
}

fn photons(per_pass: u32) -> Caustics {
    Caustics::Photons(PhotonParams {
        per_pass: Some(per_pass),
        radius: None,
    })
}

fn run(scene: &Scene, choice: BackendChoice, s: &RenderSettings) -> Film {
    let built = build(scene, choice, BuildQuality::High).expect("backend");
    render(scene, built.backend.as_ref(), s, &mut Control::default())
        .expect("render")
        .0
}

fn bits(f: &Film) -> Vec<u32> {
    let mut v: Vec<u32> = f
        .beauty
        .iter()
        .chain(f.layers.iter().flatten())
        .flat_map(|c| c.to_array())
        .map(f32::to_bits)
        .collect();
    v.extend(f.depth.iter().map(|d| d.to_bits()));
    v
}

fn layer_mean(f: &Film, l: Layer) -> f64 {
    let px = &f.layers[l as usize];
    px.iter()
        .map(|c| f64::from(c.x + c.y + c.z) / 3.0)
        .sum::<f64>()
        / px.len() as f64
        / f64::from(f.spp)
}

#[test]
fn every_order_gives_the_same_bits_with_photons_on_both_backends() {
    let scene = sphere_box();
    for choice in [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ] {
        let films: Vec<Film> = [Order::Generation, Order::Random, Order::Clustered]
            .into_iter()
            .map(|order| {
                let s = RenderSettings {
                    order,
                    ..settings(24, 4, photons(8192))
                };
                run(&scene, choice, &s)
            })
            .collect();
        assert!(
            layer_mean(&films[0], Layer::Caustics) > 0.0,
            "{}: no caustics",
            choice.name()
        );
        for f in &films[1..] {
            assert!(
                bits(f) == bits(&films[0]),
                "{}: orders differ",
                choice.name()
            );
        }
    }
}

#[test]
fn layers_add_up_to_the_beauty_with_photons() {
    let scene = sphere_box();
    let f = run(
        &scene,
        BackendChoice::Embree(EmbreeMode::Auto),
        &settings(24, 4, photons(8192)),
    );
    for i in 0..f.beauty.len() {
        let sum: Vec3 = (0..4).map(|l| f.layers[l][i]).sum();
        let b = f.beauty[i];
        assert!(
            (sum - b).abs().max_element() <= 1e-5 * b.abs().max_element().max(1.0),
            "pixel {i}: layers {sum} vs beauty {b}"
        );
    }
}

/// The photon map and path tracing estimate the same caustic light: the images' mean caustic
/// radiance agrees (the photon radius blurs it, which moves light about but keeps its total
/// where the caustic lies well inside a surface), and the rest of the image is the same
/// estimator in both modes. Path tracing is the slow side here: it needs many samples for its
/// caustics to converge.
#[test]
fn photon_caustics_agree_with_path_traced_caustics() {
    let scene = sphere_box();
    let choice = BackendChoice::Embree(EmbreeMode::Auto);
    let paths = run(&scene, choice, &settings(32, 1024, Caustics::Paths));
    // Three seeds: the photon estimate of a 32x32 image at 64 samples still varies by about
    // 10% from seed to seed (which pixels' gather points meet the small caustic).
    let ph: Vec<Film> = (1..=3)
        .map(|seed| {
            let s = RenderSettings {
                seed,
                ..settings(32, 64, photons(32768))
            };
            run(&scene, choice, &s)
        })
        .collect();
    let a = layer_mean(&paths, Layer::Caustics);
    let b = ph
        .iter()
        .map(|f| layer_mean(f, Layer::Caustics))
        .sum::<f64>()
        / 3.0;
    assert!(a > 0.0 && b > 0.0, "{a} {b}");
    assert!(
        (b / a - 1.0).abs() < 0.1,
        "caustics: paths {a}, photons {b}"
    );
    // Direct light is path traced in both modes: it agrees too (a check of the comparison).
    let (da, db) = (
        layer_mean(&paths, Layer::Direct),
        ph.iter().map(|f| layer_mean(f, Layer::Direct)).sum::<f64>() / 3.0,
    );
    assert!((db / da - 1.0).abs() < 0.05, "direct: {da} vs {db}");
}

#[test]
fn bad_photon_knobs_are_refused_with_their_names() {
    let scene = sphere_box();
    let built = build(
        &scene,
        BackendChoice::Embree(EmbreeMode::Auto),
        BuildQuality::High,
    )
    .expect("backend");
    for (p, name) in [
        (
            PhotonParams {
                per_pass: Some(0),
                radius: None,
            },
            "photons",
        ),
        (
            PhotonParams {
                per_pass: None,
                radius: Some(0.0),
            },
            "photon_radius",
        ),
        (
            PhotonParams {
                per_pass: None,
                radius: Some(-0.5),
            },
            "photon_radius",
        ),
    ] {
        let s = settings(8, 1, Caustics::Photons(p));
        let e = render(&scene, built.backend.as_ref(), &s, &mut Control::default())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains(name), "{name}: {e}");
    }
}

/// The caustic layer's mean under `sky` (plus the ceiling light): path traced at 1024 spp,
/// path traced without the sky, and with photons (mean of three seeds, 64 spp).
fn sky_caustics(sky: &clustray::sky::Sky) -> (f64, f64, f64) {
    let scene = sphere_box();
    let choice = BackendChoice::Embree(EmbreeMode::Auto);
    let lit = |s: RenderSettings| RenderSettings {
        sky: Some(sky.clone()),
        ..s
    };
    let paths = run(&scene, choice, &lit(settings(32, 1024, Caustics::Paths)));
    let unlit = run(&scene, choice, &settings(32, 256, Caustics::Paths));
    let ph = (1..=3)
        .map(|seed| {
            let s = RenderSettings {
                seed,
                ..lit(settings(32, 64, photons(32768)))
            };
            layer_mean(&run(&scene, choice, &s), Layer::Caustics)
        })
        .sum::<f64>()
        / 3.0;
    let (a, a0) = (
        layer_mean(&paths, Layer::Caustics),
        layer_mean(&unlit, Layer::Caustics),
    );
    eprintln!("caustics: paths {a} (no sky {a0}), photons {ph}");
    (a, a0, ph)
}

/// Photons leave the sky too: a sun of 10 degrees shines through the Cornell box's open
/// front onto the glass sphere, and the caustic layer with photons (from the ceiling light
/// and the sun, through the scene's disc) agrees with path tracing's, which finds the sun's
/// disc through the glass. Without the sky's photons the sun's caustic would be missing
/// (the path tracer leaves it out under `--caustics photons`): the check that the sun's share
/// is large makes that failure visible.
#[test]
fn sky_photons_agree_with_path_traced_caustics_of_a_sun() {
    use clustray::sky::{Background, Sky, Sun};
    let sun = Sun::new(Vec3::new(0.25, 0.45, 1.0), Vec3::splat(6.0), 10.0).expect("sun");
    let sky = Sky::new(Background::Constant(Vec3::ZERO), Some(sun));
    let (a, a0, b) = sky_caustics(&sky);
    assert!(
        a > 1.5 * a0,
        "the sun adds little caustic light: {a} vs {a0}"
    );
    assert!(
        (b / a - 1.0).abs() < 0.1,
        "caustics: paths {a}, photons {b}"
    );
    // Photons from outside the bounds (the sky's disc) keep every order's bits the same.
    let scene = sphere_box();
    let films: Vec<Film> = [Order::Generation, Order::Random, Order::Clustered]
        .into_iter()
        .map(|order| {
            let s = RenderSettings {
                order,
                sky: Some(sky.clone()),
                ..settings(16, 2, photons(8192))
            };
            run(&scene, BackendChoice::Bvh(BvhMode::Cluster), &s)
        })
        .collect();
    assert!(bits(&films[1]) == bits(&films[0]) && bits(&films[2]) == bits(&films[0]));
}

/// The background's photons: a constant sky seen through the open front, its caustics
/// through the glass sphere agree between photons and path tracing.
#[test]
fn sky_photons_agree_with_path_traced_caustics_of_a_constant_sky() {
    let sky = clustray::sky::Sky::constant(Vec3::splat(2.0));
    let (a, a0, b) = sky_caustics(&sky);
    assert!(
        a > 1.5 * a0,
        "the sky adds little caustic light: {a} vs {a0}"
    );
    assert!(
        (b / a - 1.0).abs() < 0.1,
        "caustics: paths {a}, photons {b}"
    );
}
