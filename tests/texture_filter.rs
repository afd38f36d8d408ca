//! MIP-mapped texture lookups against what they must give: a floor seen at grazing angles
//! with a checker of one-texel squares has, far away, many texels under every pixel, and the
//! pixel's true colour is the checker's mean (linear 0.5, the mean of sRGB black and white).
//! Trilinear filtering (the default) gives that mean with little spread from sample to sample;
//! full-resolution bilinear lookups alias: each sample reads near-black or near-white.

mod common;

use clustray::backend::bvh::BvhMode;
use clustray::backend::embree::EmbreeMode;
use clustray::backend::{build, BackendChoice, BuildQuality};
use clustray::cluster::Order;
use clustray::render::{render, Control, RenderSettings, TextureFilter};
use clustray::scene::Scene;

/// `scenes/grazing-checker.obj`: a floor seen from 1 unit above, nearly edge-on, whose checker
/// texels are 1/64 unit wide.
fn grazing_floor() -> Scene {
    common::load(&common::root().join("scenes/grazing-checker.obj"))
}

/// The albedo AOV of the pixels whose first hit is farther than 10 units (each covers
/// about a hundred texels or more), from `backend` and `filter` at 1 sample per pixel.
fn far_albedo(scene: &Scene, choice: BackendChoice, filter: TextureFilter) -> Vec<f32> {
    let backend = build(scene, choice, BuildQuality::High)
        .expect("backend")
        .backend;
    let settings = RenderSettings {
        width: 64,
        height: 48,
        spp: 1,
        max_depth: 1,
        order: Order::Generation,
        texture_filter: filter,
        ..RenderSettings::default()
    };
    let (film, _) =
        render(scene, backend.as_ref(), &settings, &mut Control::default()).expect("render");
    let depth = film.depth_mean();
    let far: Vec<f32> = film
        .albedo_mean()
        .iter()
        .zip(&depth)
        .filter(|(_, &d)| d > 10.0)
        .map(|(a, _)| a.x)
        .collect();
    assert!(far.len() > 200, "{} far pixels", far.len());
    far
}

fn mean_std(v: &[f32]) -> (f32, f32) {
    let n = v.len() as f32;
    let mean = v.iter().sum::<f32>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n;
    (mean, var.sqrt())
}

#[test]
fn trilinear_lookups_give_the_far_checker_its_mean_and_bilinear_ones_alias() {
    let scene = grazing_floor();
    for choice in [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ] {
        let (tri_mean, tri_std) = mean_std(&far_albedo(&scene, choice, TextureFilter::Trilinear));
        let (bi_mean, bi_std) = mean_std(&far_albedo(&scene, choice, TextureFilter::Bilinear));
        eprintln!(
            "{}: trilinear {tri_mean:.4} +- {tri_std:.4}, bilinear {bi_mean:.4} +- {bi_std:.4}",
            choice.name()
        );
        assert!((tri_mean - 0.5).abs() < 0.02, "trilinear mean {tri_mean}");
        assert!(tri_std < 0.03, "trilinear spread {tri_std}");
        assert!(
            bi_std > 0.1,
            "bilinear spread {bi_std}: no aliasing to remove?"
        );
    }
}

/// Filtered lookups at every depth depend on the hit point only: the textured Cornell box (its
/// checker floor filtered at every path vertex, depth 3) gives the same bits in every order on
/// both backends, and not the bits of full-resolution lookups (so MIP levels above 0 are read).
#[test]
fn filtered_lookups_give_the_same_bits_in_every_order() {
    let scene = common::load(&common::root().join("scenes/cornell-textured.obj"));
    let bits = |film: &clustray::render::Film| -> Vec<u32> {
        film.beauty_mean()
            .iter()
            .flat_map(|c| c.to_array())
            .map(f32::to_bits)
            .collect()
    };
    for (name, be) in common::alpha_backends(&scene) {
        let run = |order: Order, filter: TextureFilter| {
            let settings = RenderSettings {
                width: 32,
                height: 32,
                spp: 4,
                max_depth: 3,
                order,
                texture_filter: filter,
                ..RenderSettings::default()
            };
            let (film, _) =
                render(&scene, be.as_ref(), &settings, &mut Control::default()).expect("render");
            bits(&film)
        };
        let base = run(Order::Generation, TextureFilter::Trilinear);
        for order in [Order::Clustered, Order::Random] {
            assert!(
                run(order, TextureFilter::Trilinear) == base,
                "{name}: {order:?} differs from generation order"
            );
        }
        assert!(
            run(Order::Generation, TextureFilter::Bilinear) != base,
            "{name}: trilinear gives bilinear's bits: no MIP level above 0 was read"
        );
    }
}
