//! `--order auto` on large renders: measure both orders on one pass, then render the rest in
//! the faster one.
//!
//! Whether clustering pays depends on the machine as much as on the scene: on one of this
//! project's machines (480 MiB L3, AVX-512) a 3M-triangle render was 7% faster clustered, on
//! another (32 MiB L3, AVX2) the same render was 9-11% slower (BENCHMARKS.md). No static rule
//! gets both right, but every order gives the same bits, so a render with many passes can
//! afford to ask: at [`PROBE_PAIRS`] places spread over the image it renders one pass in pixel
//! order and the next clustered, and then every other pixel in the order that took less
//! wall-clock time per ray traced (clustered by a margin, [`CLUSTERED_MARGIN`]). Nothing is
//! rendered twice; the cost is the measured passes that ran in the slower order, at most
//! 4/[`PROBE_MIN_PASSES`] of the render. Renders too small to afford it use the static rule
//! ([`Order::resolve`]).

use super::frame::{render_range, Control, PixelSum};
use super::settings::{RenderSettings, RenderStats};
use super::wavefront::PassState;
use crate::backend::Backend;
use crate::cluster::Order;
use crate::error::Error;
use std::time::Instant;

/// Scenes smaller than this are never measured: clustering lost on every one of them on every
/// machine measured (Cornell box, bunny, conference room, 300k generated), so `auto` renders
/// them in pixel order.
pub const PROBE_MIN_TRIANGLES: usize = 500_000;

/// Renders of fewer passes than this use the static rule: the pass rendered twice would cost
/// more than the choice can gain.
pub const PROBE_MIN_PASSES: usize = 32;

/// What `auto` measured: wall-clock time per ray traced of the measured passes in each order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoProbe {
    /// Pixels of the measured passes, both orders together.
    pub pixels: usize,
    /// Nanoseconds per ray of the passes rendered in generation (pixel) order.
    pub generation_ns_per_ray: f64,
    /// Nanoseconds per ray of the passes rendered in clustered order.
    pub clustered_ns_per_ray: f64,
    /// The order the rest of the render used.
    pub chosen: Order,
}

/// Pixels of the pass `auto` measures for a render of `pixels` pixels at `spp` samples, in
/// passes of `per_pass` samples, of a scene of `triangles` triangles; `None` when the render
/// uses the static rule.
pub fn probe_pixels(triangles: usize, pixels: usize, spp: u32, per_pass: usize) -> Option<usize> {
    let pass_pixels = per_pass / spp.max(1) as usize;
    (triangles >= PROBE_MIN_TRIANGLES
        && pass_pixels > 0
        && pixels / pass_pixels >= PROBE_MIN_PASSES)
        .then_some(pass_pixels)
}

/// Clustered order must measure this much faster per ray to be chosen: pixel order needs less
/// memory and scales better with threads, and on a noisy machine the passes of one order can
/// measure a few percent apart by chance (renders on the same machine: 1280x720, 40 spp,
/// 3M triangles, pixel order and clustered 42.4 s / 42.7 s in one run, 45.5 s / 40.2 s in the
/// next).
pub const CLUSTERED_MARGIN: f64 = 1.05;

/// Places in the image where `auto` measures: at each, one pass in pixel order and the next
/// in clustered order, so each pair sees much the same part of the image. The places are spread
/// evenly over the render: the first passes alone (the top of the image in tile order) can be
/// sky, where paths end early and clustering pays least.
pub const PROBE_PAIRS: usize = 4;

/// Renders `pixels` in `auto` order, measuring on [`PROBE_PAIRS`] pairs of passes of `probe`
/// pixels (see the module documentation). Progress runs once from 0 to 1; the stats hold all
/// the passes.
pub(super) fn render_probed(
    scene: &crate::scene::Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    pixels: std::ops::Range<usize>,
    probe: usize,
    control: &mut Control,
    state: &mut PassState,
) -> Result<(Vec<PixelSum>, RenderStats), Error> {
    let start = Instant::now();
    let total = pixels.len().max(1) as f64;
    // One pass state for every part, as one clustered render has: its pages (and photon
    // maps) are paid for once, not once per measured pass.
    let mut sums = vec![PixelSum::default(); pixels.len()];
    let mut stats = RenderStats::default();
    let mut done = 0usize;
    let mut part = |range: std::ops::Range<usize>, order, stats: &mut RenderStats| {
        let share = range.len() as f64 / total;
        let offset = done as f64 / total;
        let cancel = control.cancel;
        let outer = &mut control.progress;
        let mut progress = |f: f64| {
            if let Some(p) = outer.as_mut() {
                p(offset + f * share);
            }
        };
        let mut sub = Control {
            progress: Some(&mut progress),
            cancel,
        };
        let with = RenderSettings {
            order,
            ..settings.clone()
        };
        let (s, st) = render_range(scene, backend, &with, range.clone(), &mut sub, state)?;
        let at = range.start - pixels.start;
        sums[at..at + s.len()].copy_from_slice(&s);
        done += range.len();
        stats.absorb(&st);
        Ok::<RenderStats, Error>(st)
    };
    // Where the pairs start: evenly spread, whole passes apart.
    let passes = pixels.len() / probe;
    let pairs: Vec<usize> = (0..PROBE_PAIRS)
        .map(|j| pixels.start + j * passes / PROBE_PAIRS * probe)
        .collect();
    // Seconds and rays of the measured passes in each order: [generation, clustered].
    let mut seconds = [0.0f64; 2];
    let mut rays = [0u64; 2];
    for &p in &pairs {
        for (k, order) in [Order::Generation, Order::Clustered]
            .into_iter()
            .enumerate()
        {
            let first = p + k * probe;
            let st = part(first..first + probe, order, &mut stats)?;
            seconds[k] += st.seconds;
            rays[k] += st.total_rays();
        }
    }
    // The two passes of a pair see neighbouring pixels, not the same rays: compare time per
    // ray traced.
    let per_ray = |i: usize| seconds[i] / rays[i].max(1) as f64;
    let chosen = if per_ray(1) * CLUSTERED_MARGIN < per_ray(0) {
        Order::Clustered
    } else {
        Order::Generation
    };
    // The pixels between the pairs, in the order chosen.
    let mut from = pixels.start;
    for p in pairs.iter().copied().chain([pixels.end]) {
        if p > from {
            part(from..p, chosen, &mut stats)?;
        }
        from = (p + 2 * probe).min(pixels.end);
    }
    stats.order = chosen;
    stats.auto_probe = Some(AutoProbe {
        pixels: 2 * PROBE_PAIRS * probe,
        generation_ns_per_ray: per_ray(0) * 1e9,
        clustered_ns_per_ray: per_ray(1) * 1e9,
        chosen,
    });
    stats.seconds = start.elapsed().as_secs_f64();
    Ok((sums, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::embree::EmbreeMode;
    use crate::backend::{build, BackendChoice, BuildQuality};
    use crate::scene::{load_obj, LoadOptions};

    /// The measured render gives the bits of a pixel-order render, says what it measured,
    /// counts every pass it ran and reports progress once from 0 to 1.
    #[test]
    fn a_measured_render_gives_the_pixel_order_image() {
        let obj = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.obj");
        let scene = load_obj(&obj, &LoadOptions::default()).expect("the bundled Cornell box loads");
        let built = build(
            &scene,
            BackendChoice::Embree(EmbreeMode::Auto),
            BuildQuality::High,
        )
        .expect("embree builds");
        let settings = RenderSettings {
            width: 32,
            height: 32,
            spp: 2,
            max_depth: 3,
            max_paths: 64,
            order: Order::Auto,
            ..Default::default()
        };
        let pixels = 32 * 32;
        assert_eq!(probe_pixels(PROBE_MIN_TRIANGLES, pixels, 2, 64), Some(32));
        let mut seen = Vec::new();
        let mut record = |f: f64| seen.push(f);
        let mut control = Control {
            progress: Some(&mut record),
            cancel: None,
        };
        let (sums, stats) = render_probed(
            &scene,
            &*built.backend,
            &settings,
            0..pixels,
            32,
            &mut control,
            &mut PassState::default(),
        )
        .expect("measured render");
        let reference = RenderSettings {
            order: Order::Generation,
            ..settings.clone()
        };
        let (want, plain) = render_range(
            &scene,
            &*built.backend,
            &reference,
            0..pixels,
            &mut Control::default(),
            &mut PassState::default(),
        )
        .expect("pixel-order render");
        assert!(sums == want, "the measured render changed the image");
        let p = stats.auto_probe.expect("the probe is reported");
        assert_eq!(p.pixels, 2 * PROBE_PAIRS * 32);
        assert!(p.generation_ns_per_ray > 0.0 && p.clustered_ns_per_ray > 0.0);
        assert_eq!(stats.order, p.chosen);
        assert!(matches!(p.chosen, Order::Generation | Order::Clustered));
        // Every pixel rendered once: the rays of a pixel-order render.
        assert_eq!(stats.total_rays(), plain.total_rays());
        assert!(seen.windows(2).all(|w| w[0] <= w[1]), "progress went back");
        assert_eq!(seen.last().copied(), Some(1.0));
        assert!(seen.first().is_some_and(|&f| f < 0.1));
    }

    #[test]
    fn only_large_scenes_with_many_passes_are_measured() {
        let pass = 1 << 20;
        // 1080p at 64 spp: 132 passes of 1M samples.
        assert_eq!(
            probe_pixels(3_000_000, 1920 * 1080, 64, pass),
            Some(pass / 64)
        );
        assert_eq!(probe_pixels(400_000, 1920 * 1080, 64, pass), None);
        // 512x512 at 4 spp: one pass.
        assert_eq!(probe_pixels(3_000_000, 512 * 512, 4, pass), None);
        // Passes smaller than a pixel's samples.
        assert_eq!(probe_pixels(3_000_000, 1920 * 1080, 64, 32), None);
    }
}
