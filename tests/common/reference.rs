//! Comparing a clustray image with a reference renderer's EXR, block by block.
//!
//! Tolerance: every 8x8 block's mean, per channel, within 6% (+0.005 absolute) of the
//! reference, or within four standard errors of clustray's own estimate where its noise is
//! larger than that, and the whole image's mean within 2%. clustray's image is the mean of
//! several renders with different seeds, and a block's standard error comes from their spread:
//! most blocks have 1-2% noise, so a wrong BSDF normalisation, light pdf, MIS weight or texture
//! lookup (typically 10%+ off) fails while Monte Carlo noise does not. Blocks that contain the
//! edge of a directly seen light (a reference pixel brighter than 1, partly covered by a much
//! brighter emitter) get 15%.

use clustray::backend::Backend;
use clustray::cluster::Order;
use clustray::image_io::read_exr;
use clustray::render::{render, Control, RenderSettings};
use clustray::scene::Scene;
use glam::Vec3;
use std::path::Path;

/// The eight renders (seeds 0..8, 128 spp, depth 8, clustered order) whose mean is compared
/// with a reference: `w` x `h` beauty images, row-major.
pub fn seed_runs(scene: &Scene, backend: &dyn Backend, w: u32, h: u32) -> Vec<Vec<Vec3>> {
    (0..8)
        .map(|seed| {
            let s = RenderSettings {
                width: w,
                height: h,
                spp: 128,
                max_depth: 8,
                order: Order::Clustered,
                seed,
                ..Default::default()
            };
            render(scene, backend, &s, &mut Control::default())
                .unwrap()
                .0
                .beauty_mean()
        })
        .collect()
}

/// Asserts that the mean of `runs` (one image per seed, `w` x `h`, row-major) matches the
/// reference EXR at `reference` per 8x8 block; returns the worst block's error as a fraction
/// of its bound.
pub fn assert_matches_reference(runs: &[Vec<Vec3>], w: u32, h: u32, reference: &Path) -> f32 {
    let reference = read_exr(reference).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((reference.width, reference.height), (w, h));
    let seeds = runs.len();
    assert!(seeds >= 2, "a standard error needs two renders at least");
    let mut worst = 0.0f32;
    let (mut total_ours, mut total_ref) = (0.0f64, 0.0f64);
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        let r = reference.channel(name).expect("channel");
        for by in 0..h / 8 {
            for bx in 0..w / 8 {
                let mut b = 0.0f32;
                let mut per_seed = vec![0.0f32; seeds];
                let mut light_edge = false;
                for y in by * 8..by * 8 + 8 {
                    for x in bx * 8..bx * 8 + 8 {
                        let i = (y * w + x) as usize;
                        for (m, run) in per_seed.iter_mut().zip(runs) {
                            *m += run[i][c] / 64.0;
                        }
                        b += r[i] / 64.0;
                        light_edge |= r[i] > 1.0;
                    }
                }
                let a = per_seed.iter().sum::<f32>() / seeds as f32;
                let var =
                    per_seed.iter().map(|m| (m - a) * (m - a)).sum::<f32>() / (seeds - 1) as f32;
                let se = (var / seeds as f32).sqrt();
                total_ours += a as f64;
                total_ref += b as f64;
                let tol = if light_edge { 0.15 } else { 0.06 };
                let bound = (tol * b).max(4.0 * se) + 0.005;
                worst = worst.max((a - b).abs() / bound);
                assert!(
                    (a - b).abs() <= bound,
                    "block ({bx},{by}) channel {name}: clustray {a:.4} (standard error {se:.4}) vs reference {b:.4}"
                );
            }
        }
    }
    let rel = (total_ours - total_ref).abs() / total_ref;
    assert!(rel < 0.02, "image mean differs by {:.2}%", rel * 100.0);
    eprintln!(
        "worst block error {:.0}% of its bound, mean diff {:.2}%",
        worst * 100.0,
        rel * 100.0
    );
    worst
}
