//! Whole renders timed per order (`clustray bench --render`): what a user waits for.
//!
//! The scene is loaded and its backend built once; every order then renders the same image,
//! repetitions interleaved (A B C A B C ...), and the report gives the median render time with
//! its range, the stage split (ordering, tracing, shading, film) of the median repetition, the
//! speed-up over generation (pixel) order and whether every order gave the same image bit for
//! bit (they must).

use crate::backend::Backend;
use crate::cluster::Order;
use crate::render::{render, Control, Film, RenderSettings, RenderStats};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One order's renders.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RenderOrderResult {
    /// `generation`, `random`, `clustered` or `auto`.
    pub order: String,
    /// The order `auto` resolved to (the same as `order` otherwise).
    pub resolved: String,
    /// Render seconds (wall clock, scene load and build excluded), median over repetitions.
    pub seconds: f64,
    /// Fastest repetition.
    pub seconds_min: f64,
    /// Slowest repetition.
    pub seconds_max: f64,
    /// Ordering seconds of the median repetition.
    pub order_s: f64,
    /// Tracing seconds of the median repetition.
    pub trace_s: f64,
    /// Shading seconds of the median repetition.
    pub shade_s: f64,
    /// Film seconds of the median repetition.
    pub film_s: f64,
    /// Rays traced (camera, continuation and shadow).
    pub rays: u64,
    /// Median throughput, million rays per second.
    pub mrays_per_s: f64,
    /// Median generation-order seconds / this order's median seconds.
    pub speedup_vs_generation: f64,
    /// Ordering + shading over tracing (median repetition).
    pub order_shade_per_trace: f64,
}

/// A render benchmark report.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct RenderBenchReport {
    /// Scene file.
    pub scene: String,
    /// Triangles.
    pub triangles: usize,
    /// Backend name.
    pub backend: String,
    /// Acceleration-structure build quality (`low`, `medium`, `high`; empty when the report's
    /// maker did not say).
    #[serde(default)]
    pub build_quality: String,
    /// Worker threads.
    pub threads: usize,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Maximum depth.
    pub max_depth: u32,
    /// Repetitions per order.
    pub reps: usize,
    /// True when every order's image was bit-identical to the first order's.
    pub images_identical: bool,
    /// Per order, in the order given.
    pub results: Vec<RenderOrderResult>,
}

impl RenderBenchReport {
    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A terminal table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} ({} triangles) {}x{} {} spp depth {}, {} on {} threads, {} reps; images {}",
            self.scene,
            self.triangles,
            self.width,
            self.height,
            self.spp,
            self.max_depth,
            self.backend,
            self.threads,
            self.reps,
            if self.images_identical {
                "identical"
            } else {
                "DIFFER"
            }
        );
        let _ = writeln!(
            s,
            "order        resolved     render s (min-max)      order s  trace s  shade s   film s  Mrays/s  x gen  (ord+sh)/tr"
        );
        for r in &self.results {
            let _ = writeln!(
                s,
                "{:12} {:12} {:7.3} ({:.3}-{:.3}) {:8.3} {:8.3} {:8.3} {:8.3} {:8.2} {:6.2} {:8.2}",
                r.order,
                r.resolved,
                r.seconds,
                r.seconds_min,
                r.seconds_max,
                r.order_s,
                r.trace_s,
                r.shade_s,
                r.film_s,
                r.mrays_per_s,
                r.speedup_vs_generation,
                r.order_shade_per_trace
            );
        }
        s
    }
}

/// Bit-exact equality of two films' beauty and layers.
fn same_image(a: &Film, b: &Film) -> bool {
    let bits = |f: &Film| -> Vec<u32> {
        f.beauty
            .iter()
            .chain(f.layers.iter().flatten())
            .flat_map(|v| v.to_array())
            .map(f32::to_bits)
            .collect()
    };
    bits(a) == bits(b)
}

/// Renders `scene` once per order per repetition, interleaved, with `settings` (whose order is
/// replaced by each of `orders`). `progress` receives one line per repetition. The sequence of
/// orders rotates by one each repetition, so that no order always runs right after the same
/// other: on the 2-core EPYC VM the order that followed `random` measured 5-10% faster than the
/// same order following `generation` (BENCHMARKS.md, sixth session).
pub fn bench_renders(
    scene: &Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    orders: &[Order],
    reps: usize,
    progress: &mut dyn FnMut(&str),
) -> crate::Result<RenderBenchReport> {
    let mut runs: Vec<Vec<RenderStats>> = vec![Vec::new(); orders.len()];
    let mut first: Option<Film> = None;
    let mut identical = true;
    for rep in 0..reps.max(1) {
        for k in 0..orders.len() {
            let i = (k + rep) % orders.len();
            let order = orders[i];
            let s = RenderSettings {
                order,
                ..settings.clone()
            };
            let (film, stats) = render(scene, backend, &s, &mut Control::default())?;
            match &first {
                None => first = Some(film),
                Some(f) => identical &= same_image(f, &film),
            }
            progress(&format!(
                "rep {}: {} {:.3} s",
                rep + 1,
                order.as_str(),
                stats.seconds
            ));
            runs[i].push(stats);
        }
    }
    let median_run = |v: &[RenderStats]| -> (RenderStats, f64, f64) {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].seconds.total_cmp(&v[b].seconds));
        let med = v[idx[idx.len() / 2]].clone();
        (med, v[idx[0]].seconds, v[idx[idx.len() - 1]].seconds)
    };
    let gen = orders
        .iter()
        .position(|&o| o == Order::Generation)
        .map(|i| median_run(&runs[i]).0.seconds);
    let results = orders
        .iter()
        .zip(&runs)
        .map(|(&order, v)| {
            let (m, min, max) = median_run(v);
            let (o, t, sh) = m.stage_seconds();
            let rays = m.total_rays();
            RenderOrderResult {
                order: order.as_str().to_string(),
                resolved: m.order.as_str().to_string(),
                seconds: m.seconds,
                seconds_min: min,
                seconds_max: max,
                order_s: o,
                trace_s: t,
                shade_s: sh,
                film_s: m.film_s,
                rays,
                mrays_per_s: rays as f64 / m.seconds.max(1e-9) / 1e6,
                speedup_vs_generation: gen.map_or(0.0, |g| g / m.seconds.max(1e-9)),
                order_shade_per_trace: if t > 0.0 { (o + sh) / t } else { 0.0 },
            }
        })
        .collect();
    Ok(RenderBenchReport {
        scene: String::new(),
        triangles: scene.mesh.triangle_count(),
        backend: backend.name().to_string(),
        build_quality: String::new(), // the caller built the backend: it says
        threads: rayon::current_num_threads(),
        width: settings.width,
        height: settings.height,
        spp: settings.spp,
        max_depth: settings.max_depth,
        reps: reps.max(1),
        images_identical: identical,
        results,
    })
}
