//! A frame: the image split into passes (or pixel-order batches of tiles), each run through
//! the depth loop of [`super::wavefront`], and the samples added to their pixels in sample order.
//! Progress and cancellation are checked between depths; [`render_pixels`] renders part of an
//! image for callers that share it out.

use super::accum::PathAccum;
use super::camera::Camera;
use super::film::Film;
use super::light::Lights;
use super::sampler::seed_key;
use super::settings::{DepthStats, RenderSettings, RenderStats};
use super::tiles::TileOrder;
use super::wavefront::{grid_spans, PassState, Shared};
use crate::backend::Backend;
use crate::cluster::stream::split_by_len;
use crate::cluster::Order;
use crate::error::{Error, SettingError};
use glam::Vec3;
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// How a caller follows and stops a render.
#[derive(Default)]
pub struct Control<'a> {
    /// Called with the fraction of samples finished (0 to 1, never decreasing), from the
    /// thread that called [`render`], after every depth of every pass (in pixel order, after
    /// every batch that thread runs).
    pub progress: Option<&'a mut (dyn FnMut(f64) + Send)>,
    /// Asked after every depth of every pass (from any of the render's threads); the render
    /// stops with [`Error::Cancelled`] once it returns true. [`Control::flag`] makes one
    /// from a flag another thread sets.
    pub cancel: Option<&'a (dyn Fn() -> bool + Sync)>,
}

impl<'a> Control<'a> {
    /// A cancel test reading `flag` (set from any thread).
    pub fn flag(flag: &AtomicBool) -> impl Fn() -> bool + Sync + '_ {
        move || flag.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c())
    }

    fn report(&mut self, fraction: f64) {
        if let Some(p) = self.progress.as_mut() {
            p(fraction.clamp(0.0, 1.0));
        }
    }
}

/// Renders `scene` with `backend`.
pub fn render(
    scene: &crate::scene::Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    control: &mut Control,
) -> Result<(Film, RenderStats), Error> {
    let pixels = settings.width as usize * settings.height as usize;
    let (sums, mut stats) = render_pixels(scene, backend, settings, 0..pixels, control)?;
    let t = Instant::now();
    let film = film_from_pixel_sums(&sums, settings);
    stats.film_s += t.elapsed().as_secs_f64();
    stats.seconds += t.elapsed().as_secs_f64();
    Ok((film, stats))
}

/// What a caller that renders an image in several ranges (an MPI rank's work units) keeps
/// between [`render_pixels_in`] calls: the pass buffers, whose fresh pages are then paid for
/// once, and the photon maps (`--caustics photons`), which every range of the image reads and
/// which are traced once.
#[derive(Default)]
pub struct RangeState(PassState);

/// Renders the pixels with tile-order ordinals `pixels` (see [`TileOrder`]; all samples of
/// each) and returns their sums in that order, for callers that share an image out (nodes of a
/// cluster): the sums of every pixel are the same bits whichever range it is rendered in, so
/// pieces rendered apart and put together in ordinal order ([`film_from_pixel_sums`]) give the
/// image [`render`] gives.
///
/// In `auto` order, a large render measures its first pass in both orders and renders the rest
/// in the faster ([`super::auto`]); the pixel sums are the same bits either way.
pub fn render_pixels(
    scene: &crate::scene::Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    pixels: std::ops::Range<usize>,
    control: &mut Control,
) -> Result<(Vec<PixelSum>, RenderStats), Error> {
    let mut state = RangeState::default();
    render_pixels_in(scene, backend, settings, pixels, control, &mut state)
}

/// [`render_pixels`] reusing `state` from earlier ranges of the same image (same scene and
/// settings; another scene or settings only makes it rebuild what it holds).
pub fn render_pixels_in(
    scene: &crate::scene::Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    pixels: std::ops::Range<usize>,
    control: &mut Control,
    state: &mut RangeState,
) -> Result<(Vec<PixelSum>, RenderStats), Error> {
    settings.validate()?;
    if settings.order == Order::Auto && pixels.start <= pixels.end {
        let per_pass = settings.paths_per_pass()?;
        let probe = super::auto::probe_pixels(
            scene.mesh.triangle_count(),
            pixels.len(),
            settings.spp,
            per_pass,
        );
        if let Some(probe) = probe {
            return super::auto::render_probed(
                scene,
                backend,
                settings,
                pixels,
                probe,
                control,
                &mut state.0,
            );
        }
    }
    render_range(scene, backend, settings, pixels, control, &mut state.0)
}

/// [`render_pixels`] with `auto` resolved by the static rule ([`Order::resolve`]); passes
/// (not pixel-order batches) reuse the buffers of `st`, which a caller rendering several
/// ranges keeps, so only its first range pays for their pages.
pub(super) fn render_range(
    scene: &crate::scene::Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    pixels: std::ops::Range<usize>,
    control: &mut Control,
    st: &mut PassState,
) -> Result<(Vec<PixelSum>, RenderStats), Error> {
    settings.validate()?;
    let all = settings.width as usize * settings.height as usize;
    if pixels.start > pixels.end || pixels.end > all {
        return Err(Error::Setting(SettingError::new(
            "pixels",
            format!("{}..{}", pixels.start, pixels.end),
            format!("must lie within the {all} pixels of the image"),
        )));
    }
    let start = Instant::now();
    let resolved = RenderSettings {
        order: settings.order.resolve(
            scene.mesh.triangle_count(),
            settings
                .paths_per_pass()?
                .min(pixels.len() * settings.spp as usize),
        ),
        ..settings.clone()
    };
    let s = &resolved;
    let per_pass = s.paths_per_pass()?;
    let desc = s.camera.unwrap_or(scene.camera);
    desc.check()?;
    let lights = Lights::new(scene, s.sky.as_ref().unwrap_or(&scene.sky));
    if s.texture_filter == super::TextureFilter::Trilinear {
        scene.prepare_mips(); // built at load; here for scenes made otherwise
    }
    let camera = Camera::new(&desc, s.width, s.height);
    let tiles = TileOrder::new(s.width, s.height);
    let spp = s.spp as u64;
    // Samples `base..end` of the render (global sample numbers seed the random numbers).
    let base = pixels.start as u64 * spp;
    let end = pixels.end as u64 * spp;
    let items = end - base;
    // Passes hold whole pixels when a pixel's samples fit in one.
    let per_pass = per_pass.max(1) as u64;
    let per_pass = if per_pass >= spp {
        per_pass / spp * spp
    } else {
        per_pass
    };
    let passes = items.div_ceil(per_pass) as usize;
    let mut stats = RenderStats {
        passes,
        order: s.order,
        ..Default::default()
    };
    let mut sums = vec![PixelSum::default(); pixels.len()];
    let bounds = scene.mesh.bounds();
    let camera_unit = camera_unit(spp, per_pass);
    let mut shared = Shared {
        camera_unit,
        scene,
        lights: &lights,
        backend,
        settings: s,
        camera: &camera,
        bounds: &bounds,
        tiles,
        seed_key: seed_key(s.seed),
        photons: None,
    };
    // Photon maps first (cached in `st` for the other ranges of the same render).
    let mut cache = st.photons.take();
    if let super::Caustics::Photons(params) = &s.caustics {
        shared.photon_maps(params, &mut cache, st, per_pass as usize)?;
    }
    if let Some((_, maps)) = cache.as_ref() {
        if matches!(s.caustics, super::Caustics::Photons(_)) {
            stats.photons = Some(maps.stats.clone());
            shared.photons = Some(maps);
        }
    }
    let mut film_s = 0.0;
    if s.order == Order::Generation && per_pass >= spp {
        // Pixel order: batches of whole pixels, each running its depth loop in one task while
        // its rays and samples stay in cache, all batches in one parallel loop (no thread waits
        // for another's batch). Cancellation is checked after every depth of every batch;
        // progress is reported by the calling thread after each batch it runs.
        // Batches lie on one grid of the whole image's samples, whatever the range, so a
        // range's camera rays go to the backend in the same streams as in a whole render
        // (Embree's coherent streams can break a tie between two triangles differently when a
        // ray travels with other rays).
        let spans: Vec<(u64, u64)> = grid_spans(base, end, camera_unit).collect();
        let batches = spans.len();
        stats.passes = batches;
        let pool = std::sync::Mutex::new(Vec::<PassState>::new());
        let cancel = control.cancel;
        let lens: Vec<usize> = spans
            .iter()
            .map(|&(first, last)| ((last - first) / spp) as usize)
            .collect();
        let parts = split_by_len(&mut sums, lens.iter().copied());
        let done = std::sync::atomic::AtomicU64::new(0);
        let caller = std::thread::current().id();
        let progress = std::sync::Mutex::new(control.progress.take());
        let results: Vec<Result<Vec<DepthStats>, Error>> = (0..batches)
            .into_par_iter()
            .zip(parts)
            .map(|(b, px)| {
                // Once cancelled, the batches not started yet do nothing.
                if cancel.is_some_and(|c| c()) {
                    return Err(Error::Cancelled);
                }
                let (first, last) = spans[b];
                let mut st = pool
                    .lock()
                    .ok()
                    .and_then(|mut p| p.pop())
                    .unwrap_or_default();
                let mut depths = Vec::new();
                let r = shared.run_pass(&mut st, first, last, true, &mut |d, ds, _| {
                    if depths.len() <= d {
                        depths.resize(d + 1, DepthStats::default());
                    }
                    depths[d] = ds.clone();
                    if cancel.is_some_and(|c| c()) {
                        Err(Error::Cancelled)
                    } else {
                        Ok(())
                    }
                });
                add_pass_to_film(px, &st.accum, first, last, spp);
                if let Ok(mut p) = pool.lock() {
                    p.push(st);
                }
                let n = done.fetch_add(last - first, std::sync::atomic::Ordering::Relaxed)
                    + (last - first);
                if std::thread::current().id() == caller {
                    if let Ok(mut p) = progress.try_lock() {
                        if let Some(f) = p.as_mut() {
                            f((n as f64 / items as f64).min(1.0));
                        }
                    }
                }
                r.map(|_| depths)
            })
            .collect();
        control.progress = progress.into_inner().ok().flatten();
        for r in results {
            for (d, ds) in r?.iter().enumerate() {
                stats.add_depth(d, ds);
            }
        }
        control.report(1.0);
        // Stage times were summed over the batches' tasks: per thread, as for passes.
        let th = rayon::current_num_threads().max(1) as f64;
        for d in &mut stats.depths {
            d.order_s /= th;
            d.trace_s /= th;
            d.shade_s /= th;
        }
    } else {
        for pass in 0..passes {
            let first = base + pass as u64 * per_pass;
            let last = (first + per_pass).min(end);
            let n = last - first;
            shared.run_pass(st, first, last, false, &mut |d, ds, live| {
                stats.add_depth(d, ds);
                control.report((first - base + n - live as u64) as f64 / items as f64);
                if control.cancelled() {
                    Err(Error::Cancelled)
                } else {
                    Ok(())
                }
            })?;
            let t = Instant::now();
            let q0 = ((first - base) / spp) as usize;
            let q1 = ((last - 1 - base) / spp) as usize;
            add_pass_to_film(&mut sums[q0..=q1], &st.accum, first, last, spp);
            film_s += t.elapsed().as_secs_f64();
        }
    }
    stats.film_s = film_s;
    stats.seconds = start.elapsed().as_secs_f64();
    st.photons = cache;
    Ok((sums, stats))
}

/// Paths of one pixel-order batch: its rays, samples and sums stay within L2.
const BATCH_PATHS: usize = 4096;

/// Samples per camera-ray stream, in every order: a pixel-order batch (whole pixels), at most a
/// pass. Streams start at multiples of it in the render's sample numbers.
fn camera_unit(spp: u64, per_pass: u64) -> u64 {
    ((BATCH_PATHS as u64 / spp).max(1) * spp)
        .min(per_pass)
        .max(1)
}

/// One pixel's sums over its samples, kept in tile order during the render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelSum {
    /// Sum of the beauty.
    pub beauty: Vec3,
    /// Sums of the four light layers, indexed by [`super::Layer`].
    pub layers: [Vec3; 4],
    /// Sum of the first-hit albedo.
    pub albedo: Vec3,
    /// Sum of the first-hit shading normal.
    pub normal: Vec3,
    /// Sum of the first-hit distance.
    pub depth: f32,
}

impl PixelSum {
    /// Floats in [`PixelSum::to_floats`].
    pub const FLOATS: usize = 22;

    /// The sums as floats in a fixed order (beauty, the four layers, albedo, normal, depth),
    /// for sending them between processes.
    pub fn to_floats(&self) -> [f32; Self::FLOATS] {
        let mut f = [0.0; Self::FLOATS];
        let vs = [
            self.beauty,
            self.layers[0],
            self.layers[1],
            self.layers[2],
            self.layers[3],
            self.albedo,
            self.normal,
        ];
        for (i, v) in vs.iter().enumerate() {
            f[3 * i..3 * i + 3].copy_from_slice(&v.to_array());
        }
        f[21] = self.depth;
        f
    }

    /// The inverse of [`PixelSum::to_floats`].
    pub fn from_floats(f: &[f32; Self::FLOATS]) -> PixelSum {
        let v = |i: usize| Vec3::new(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
        PixelSum {
            beauty: v(0),
            layers: [v(1), v(2), v(3), v(4)],
            albedo: v(5),
            normal: v(6),
            depth: f[21],
        }
    }
}

/// Adds the samples `first..last` of a pass to their pixels (`sums` holds the pass's pixels,
/// from the first one's), each pixel's in sample order.
fn add_pass_to_film(sums: &mut [PixelSum], accum: &PathAccum, first: u64, last: u64, spp: u64) {
    let q0 = (first / spp) as usize;
    sums.par_iter_mut()
        .with_min_len(256)
        .enumerate()
        .for_each(|(i, px)| {
            let q = (q0 + i) as u64;
            for item in (q * spp).max(first)..((q + 1) * spp).min(last) {
                let a = accum.take((item - first) as u32);
                px.beauty += a.beauty;
                for l in 0..4 {
                    px.layers[l] += a.layers[l];
                }
                px.albedo += a.albedo;
                px.normal += a.normal;
                px.depth += a.depth;
            }
        });
}

/// The film of a render with `settings` from the sums of all its pixels in tile order
/// ([`render_pixels`] over `0..width * height`, or its pieces put together in order). Missing
/// pixels stay black.
pub fn film_from_pixel_sums(sums: &[PixelSum], settings: &RenderSettings) -> Film {
    let (width, height, spp) = (settings.width, settings.height, settings.spp);
    let tiles = TileOrder::new(width, height);
    let mut image = vec![PixelSum::default(); tiles.pixels()];
    for (q, s) in sums.iter().enumerate().take(tiles.pixels()) {
        image[tiles.row_major(q)] = *s;
    }
    let mut film = Film::new(width, height);
    for (i, p) in image.iter().enumerate() {
        film.beauty[i] = p.beauty;
        for l in 0..4 {
            film.layers[l][i] = p.layers[l];
        }
        film.albedo[i] = p.albedo;
        film.normal[i] = p.normal;
        film.depth[i] = p.depth;
    }
    film.spp = spp;
    film
}
