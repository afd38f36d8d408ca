//! `clustray render`: load a scene, render it with the wavefront integrator, write PNG/EXR.

use super::scene_flags::{describe_sky, CameraFlags, SceneFlags};
use super::{CliError, ClusterKnobs};
use clap::Args;
use clustray::backend::bvh::BvhMode;
use clustray::backend::embree::EmbreeMode;
use clustray::backend::{BackendChoice, BuildQuality, Built};
use clustray::cluster::{ClusterParams, Order};
use clustray::image_io::PngLook;
use clustray::render::{Control, RenderSettings, RenderStats};
use clustray::scene::{load_scene, LoadOptions, Sidecar};
use clustray::sky::SkySpec;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `clustray render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Scene file (Wavefront OBJ; its MTL and an optional `.toml` sidecar beside it).
    pub scene: PathBuf,
    /// Image width in pixels (default: the sidecar's, else 512).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels (default: the sidecar's, else 512).
    #[arg(long)]
    pub height: Option<u32>,
    /// Samples per pixel.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// Maximum scattering events per path (0 = emitters only, 1 = direct light only).
    #[arg(long, default_value_t = 8)]
    pub max_depth: u32,
    /// Ray order of every depth: auto (clustered where it pays, else generation),
    /// generation, random or clustered.
    #[arg(long, default_value = "auto")]
    pub order: Order,
    /// Cluster shape (of the chosen backend's default).
    #[command(flatten)]
    pub cluster: ClusterKnobs,
    /// Tracing backend: embree or bvh (clustray's own BVH).
    #[arg(long, default_value = "embree")]
    pub backend: String,
    /// How the BVH backend traces a cluster: cluster (one walk for all rays) or single.
    #[arg(long, default_value = "cluster")]
    pub bvh_mode: String,
    /// How Embree is given each cluster: auto, single, packet4/8/16, coherent-packet4/8/16, and
    /// on Embree 3 coherent-stream and incoherent-stream.
    #[arg(long, default_value = "auto")]
    pub embree_mode: String,
    /// Acceleration-structure build: low, medium or high (default: high up to 1M triangles,
    /// medium above).
    #[arg(long)]
    pub build_quality: Option<String>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Most paths in flight per pass (bounds memory, about 0.5 KiB each).
    #[arg(long, default_value_t = 1 << 20)]
    pub max_paths: usize,
    /// Output PNG (sRGB beauty).
    #[arg(long, default_value = "out.png")]
    pub out: PathBuf,
    /// Also write a multi-layer OpenEXR (beauty, the four light layers, albedo, normal, depth).
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Camera, sky and PNG-look flags.
    #[command(flatten)]
    pub scene_flags: SceneFlags,
    /// Clustered order: trace each cluster's shadow rays with it, right after shading,
    /// instead of ordering them into clusters of their own.
    #[arg(long)]
    pub shadows_with_parent: bool,
    /// Texture filtering: trilinear (MIP-mapped, by the pixel footprint where a ray hits) or
    /// bilinear (the full-resolution texels only, as without MIP-maps).
    #[arg(long, default_value = "trilinear", value_name = "FILTER")]
    pub texture_filter: clustray::render::TextureFilter,
    /// How the caustics layer is estimated: paths (the path tracer alone) or photons (a
    /// progressive photon map per sample of a pixel, traced from the emissive triangles and
    /// the sky through the same ordered ray streams; the other layers stay path traced).
    #[arg(long, default_value = "paths", value_name = "MODE")]
    pub caustics: clustray::render::Caustics,
    /// With --caustics photons: photons emitted per photon pass (one pass per sample of a
    /// pixel; default one per four pixels, at least 4096).
    #[arg(long, value_name = "N")]
    pub photons: Option<u32>,
    /// With --caustics photons: the first photon pass's lookup radius in scene units (it
    /// shrinks pass by pass; default 1/64 of the scene's bounding box diagonal).
    #[arg(long, value_name = "R")]
    pub photon_radius: Option<f32>,
    /// Write the render's timings and counts as JSON to this file (render, load, build,
    /// ordering, tracing, shading seconds, rays, peak memory).
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// Skip bad OBJ/MTL lines and faces with a warning instead of failing (default: strict).
    #[arg(long)]
    pub lenient: bool,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Sharing the frame between the ranks of an MPI job.
    #[cfg(feature = "mpi")]
    #[command(flatten)]
    pub mpi: super::mpi::render::MpiArgs,
}

/// An output path must be in an existing, writable directory; checked before rendering.
fn check_output(path: &Path, flag: &str) -> Result<(), CliError> {
    if !super::distribute::is_root() {
        return Ok(()); // only rank 0 of an MPI job writes files
    }
    clustray::image_io::check_output_path(path).map_err(|e| CliError::usage(format!("{flag}: {e}")))
}

/// The caustics mode of `--caustics`, with `--photons` and `--photon-radius` (refused with
/// `paths`, where they would do nothing).
fn caustics_of(a: &RenderArgs) -> Result<clustray::render::Caustics, CliError> {
    use clustray::render::{Caustics, PhotonParams};
    match a.caustics {
        Caustics::Paths if a.photons.is_some() || a.photon_radius.is_some() => Err(
            CliError::usage("--photons and --photon-radius need --caustics photons".to_string()),
        ),
        Caustics::Paths => Ok(Caustics::Paths),
        Caustics::Photons(_) => Ok(Caustics::Photons(PhotonParams {
            per_pass: a.photons,
            radius: a.photon_radius,
        })),
    }
}

/// Runs `clustray render`.
pub fn run(a: RenderArgs) -> Result<(), CliError> {
    let backend = backend_choice(&a)?;
    if let Some(t) = a.threads {
        clustray::render::check_threads(t)
            .map_err(|e| CliError::usage(e.message_with("--threads")))?;
    }
    let build_quality = parse_build_quality(a.build_quality.as_deref())?;
    // Fill size from the sidecar when not given, then validate everything before working.
    let sidecar = Sidecar::load(&Sidecar::path_for(&a.scene))
        .map_err(|e| CliError::failed(e.to_string()))?
        .unwrap_or_default();
    let settings = RenderSettings {
        width: a.width.or(sidecar.width).unwrap_or(512),
        height: a.height.or(sidecar.height).unwrap_or(512),
        spp: a.spp,
        max_depth: a.max_depth,
        order: a.order,
        // Each backend's own default shape; the knobs given replace its values.
        cluster: a.cluster.over(ClusterParams::default()),
        seed: a.seed,
        max_paths: a.max_paths,
        shadow_clusters: !a.shadows_with_parent,
        texture_filter: a.texture_filter,
        caustics: caustics_of(&a)?,
        ..RenderSettings::default()
    };
    settings.validate().map_err(CliError::setting)?;
    settings.paths_per_pass().map_err(CliError::from_lib)?;
    check_output(&a.out, "--out")?;
    if let Some(j) = &a.stats_json {
        check_output(j, "--stats-json")?;
    }
    if let Some(exr) = &a.exr {
        check_output(exr, "--exr")?;
    }
    if !a.scene.is_file() {
        return Err(CliError::usage(format!(
            "{}: scene file not found",
            a.scene.display()
        )));
    }
    let camera = a.scene_flags.camera()?;
    let png_look = a.scene_flags.look()?;
    let sky = a
        .scene_flags
        .sky_spec(sidecar.sky_spec(&Sidecar::path_for(&a.scene)))?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| CliError::failed(format!("cannot start worker threads: {e}")))?;
    let job = Job {
        settings,
        camera,
        png_look,
        sky,
        backend,
        build_quality,
    };
    pool.install(|| render_with(&a, &job))
}

/// Everything checked and merged before any work.
struct Job {
    settings: RenderSettings,
    camera: CameraFlags,
    png_look: PngLook,
    sky: SkySpec,
    /// `--backend` with its `--embree-mode` or `--bvh-mode`.
    backend: BackendChoice,
    /// `None`: chosen by the scene's size once it is loaded.
    build_quality: Option<BuildQuality>,
}

/// Parses `--build-quality` (`None`: chosen by scene size once it is loaded).
pub(crate) fn parse_build_quality(s: Option<&str>) -> Result<Option<BuildQuality>, CliError> {
    s.map(|q| {
        BuildQuality::parse(q).ok_or_else(|| {
            CliError::usage(format!("--build-quality {q}: expected low, medium or high"))
        })
    })
    .transpose()
}

/// The backend `--backend` names, in the mode `--embree-mode` or `--bvh-mode` gives (both
/// checked whichever backend is named); a usage error naming the flag otherwise, and for the
/// BVH in a build without the cargo feature `bvh`.
pub(crate) fn backend_choice(a: &RenderArgs) -> Result<BackendChoice, CliError> {
    let embree_mode = EmbreeMode::parse(&a.embree_mode).ok_or_else(|| {
        CliError::usage(format!(
            "--embree-mode {}: expected one of {} (Embree {})",
            a.embree_mode,
            EmbreeMode::available_list(),
            clustray::embree::EMBREE_VERSION
        ))
    })?;
    embree_mode.check().map_err(CliError::setting)?;
    let bvh_mode = BvhMode::parse(&a.bvh_mode).ok_or_else(|| {
        CliError::usage(format!(
            "--bvh-mode {}: expected single or cluster",
            a.bvh_mode
        ))
    })?;
    let choice = match a.backend.as_str() {
        "embree" => BackendChoice::Embree(embree_mode),
        "bvh" => BackendChoice::Bvh(bvh_mode),
        other => {
            return Err(CliError::usage(format!(
                "--backend {other}: expected embree or bvh"
            )))
        }
    };
    if !choice.available() {
        return Err(CliError::usage(format!(
            "--backend {}: this clustray was built without the cargo feature `bvh`",
            a.backend
        )));
    }
    Ok(choice)
}

fn render_with(a: &RenderArgs, job: &Job) -> Result<(), CliError> {
    let settings = &job.settings;
    let t_load = Instant::now();
    // The sky first: a bad environment map is reported before a long scene load.
    let sky = job
        .sky
        .build()
        .map_err(|e| CliError::failed(e.to_string()))?;
    let mut scene = load_scene(
        &a.scene,
        &LoadOptions {
            lenient: a.lenient,
            sky: Some(sky),
            camera: a.scene_flags.camera.clone(),
            ..LoadOptions::default()
        },
    )
    .map_err(|e| CliError::failed(e.to_string()))?;
    scene.camera = job.camera.apply(scene.camera)?;
    for w in scene
        .warnings
        .iter()
        .filter(|_| super::distribute::is_root())
    {
        eprintln!("clustray: warning: {w}");
    }
    let read_s = t_load.elapsed().as_secs_f64();
    let quality = job
        .build_quality
        .unwrap_or(BuildQuality::for_triangles(scene.mesh.triangle_count()));
    let t_build = Instant::now();
    let Built { backend, bvh_isa } =
        clustray::backend::build(&scene, job.backend, quality).map_err(CliError::from_lib)?;
    let build_s = t_build.elapsed().as_secs_f64();
    if scene.emissive_triangles().is_empty()
        && scene.punctual_lights.is_empty()
        && scene.sky.is_black()
        && super::distribute::is_root()
    {
        eprintln!(
            "clustray: warning: {}: no emitter and a black sky: the image will be black",
            a.scene.display()
        );
    }

    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {percent}%",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_length(1000);
    let mut progress = |f: f64| bar.set_position((f * 1000.0) as u64);
    let frame = super::distribute::Frame {
        args: a,
        scene: &scene,
        sky: &job.sky,
        backend: backend.as_ref(),
        settings,
    };
    let Some((film, stats)) = super::distribute::render_frame(
        frame,
        &mut Control {
            progress: Some(&mut progress),
            cancel: None,
        },
    )?
    else {
        return Ok(()); // another rank of the MPI job writes the outputs
    };
    bar.finish_and_clear();

    super::output::write_outputs(&film, &a.out, a.exr.as_deref(), job.png_look)?;
    if !a.quiet {
        print_summary(a, &scene, settings, &stats, (read_s, build_s, quality));
    }
    if let Some(path) = &a.stats_json {
        let json = stats_json(
            a,
            &scene,
            settings,
            &stats,
            (read_s, build_s, quality),
            bvh_isa,
        );
        clustray::image_io::write_bytes_atomic(path, json.as_bytes())
            .map_err(|e| CliError::failed(e.to_string()))?;
    }
    Ok(())
}

/// The `--stats-json` report.
fn stats_json(
    a: &RenderArgs,
    scene: &clustray::scene::Scene,
    s: &RenderSettings,
    stats: &RenderStats,
    (load_s, build_s, quality): (f64, f64, BuildQuality),
    bvh_isa: Option<clustray::bvh::Isa>,
) -> String {
    let (o, t, sh) = stats.stage_seconds();
    let depths: Vec<serde_json::Value> = stats
        .depths
        .iter()
        .map(|d| {
            serde_json::json!({
                "rays": d.rays,
                "shadow_rays": d.shadow_rays,
                "clusters": d.clusters,
                "max_cluster": d.max_cluster,
                "largest_bucket": d.largest_bucket,
                "buckets_used": d.buckets_used,
                "ordering_s": d.order_s,
                "tracing_s": d.trace_s,
                "shading_s": d.shade_s,
            })
        })
        .collect();
    let photons = stats.photons.as_ref().map(|p| {
        let (po, pt, ps) = clustray::render::DepthStats::stage_sums(&p.depths);
        serde_json::json!({
            "passes": p.passes,
            "per_pass": p.per_pass,
            "rays": p.rays(),
            "stored": p.deposits,
            "bytes": p.bytes,
            "radius_first": p.radius.0,
            "radius_last": p.radius.1,
            "ordering_s": po,
            "tracing_s": pt,
            "shading_s": ps,
            "grid_s": p.build_s,
            "seconds": p.seconds,
        })
    });
    let v = serde_json::json!({
        "scene": a.scene.display().to_string(),
        "triangles": scene.mesh.triangle_count(),
        "placed_triangles": scene.mesh.placed_triangle_count(),
        "instances": scene.mesh.instancing.instances.len(),
        "width": s.width,
        "height": s.height,
        "spp": s.spp,
        "max_depth": s.max_depth,
        "order": s.order.as_str(),
        "resolved_order": stats.order.as_str(),
        "backend": a.backend,
        "embree_version": (a.backend == "embree").then_some(clustray::embree::EMBREE_VERSION),
        "embree_mode": (a.backend == "embree").then_some(a.embree_mode.as_str()),
        "bvh_isa": bvh_isa.map(|i| i.name()),
        "threads": rayon::current_num_threads(),
        "cluster_angle": s.cluster.angle_deg,
        "cluster_cells": s.cluster.cells,
        "max_cluster": s.cluster.max_cluster,
        "render_s": stats.seconds,
        "load_s": load_s,
        "build_s": build_s,
        "build_quality": quality.as_str(),
        "ordering_s": o,
        "tracing_s": t,
        "shading_s": sh,
        "film_s": stats.film_s,
        "rays": stats.total_rays(),
        "passes": stats.passes,
        "mrays_per_s": stats.total_rays() as f64 / stats.seconds.max(1e-9) / 1e6,
        "max_rss_bytes": peak_rss(),
        "huge_pages": clustray::huge_page_policy(),
        "depths": depths,
        "caustics": s.caustics.as_str(),
        "photons": photons,
        "auto_probe": stats.auto_probe.map(|p| serde_json::json!({
            "pixels": p.pixels,
            "generation_ns_per_ray": p.generation_ns_per_ray,
            "clustered_ns_per_ray": p.clustered_ns_per_ray,
            "chosen": p.chosen.as_str(),
        })),
    });
    serde_json::to_string_pretty(&v).unwrap_or_default()
}

/// The process's peak resident set size (`VmHWM` in `/proc/self/status`), in bytes.
pub fn peak_rss() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// `println!` that ignores a closed stdout (e.g. piped into `head`) instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// The summary's `embree:` line when the backend is Embree: which generation traced, and how
/// each kind of stream was submitted (`embree: 4.3.3, mode auto: camera rays coherent-packet8,
/// clusters packet8, unordered single`).
fn embree_note(a: &RenderArgs, instanced: bool) -> Option<String> {
    use clustray::backend::StreamKind;
    let mode = EmbreeMode::parse(&a.embree_mode).filter(|_| a.backend == "embree")?;
    let by_kind = |k| mode.resolve_on(k, instanced).as_str();
    Some(format!(
        "embree: {}, mode {}: camera rays {}, clusters {}, unordered {}",
        clustray::embree::EMBREE_VERSION,
        mode.as_str(),
        by_kind(StreamKind::Primary),
        by_kind(StreamKind::Cluster),
        by_kind(StreamKind::Unordered)
    ))
}

fn print_summary(
    a: &RenderArgs,
    scene: &clustray::scene::Scene,
    s: &RenderSettings,
    stats: &RenderStats,
    (load_s, build_s, quality): (f64, f64, BuildQuality),
) {
    let rays = stats.total_rays();
    outln!(
        "rendered {} ({} triangles) {}x{} at {} spp, order {}, backend {}: {:.2} s, {} rays, {:.2} Mrays/s (scene load + build {:.2} s), traced in {} order; load {:.2} s, build {:.2} s ({} quality)",
        a.scene.display(),
        scene.mesh.triangle_count(),
        s.width,
        s.height,
        s.spp,
        s.order.as_str(),
        a.backend,
        stats.seconds,
        rays,
        rays as f64 / stats.seconds / 1e6,
        load_s + build_s,
        stats.order.as_str(),
        load_s,
        build_s,
        quality.as_str(),
    );
    outln!("sky: {}", describe_sky(&scene.sky));
    let inst = &scene.mesh.instancing;
    if !inst.is_empty() {
        outln!(
            "instancing: {} instance(s) of {} prototype(s), {} placed triangles ({} stored)",
            inst.instances.len(),
            inst.prototypes.len(),
            scene.mesh.placed_triangle_count(),
            scene.mesh.triangle_count()
        );
    }
    if let Some(note) = embree_note(a, !scene.mesh.instancing.is_empty()) {
        outln!("{note}");
    }
    outln!("depth       rays     shadow   clusters  mean  max   order ms  trace ms  shade ms");
    for (d, ds) in stats.depths.iter().enumerate() {
        outln!(
            "{d:5} {:10} {:10} {:10} {:5.0} {:4} {:10.1} {:9.1} {:9.1}",
            ds.rays,
            ds.shadow_rays,
            ds.clusters,
            if ds.clusters > 0 {
                ds.rays as f64 / ds.clusters as f64
            } else {
                0.0
            },
            ds.max_cluster,
            ds.order_s * 1e3,
            ds.trace_s * 1e3,
            ds.shade_s * 1e3
        );
    }
    let (o, t, sh) = stats.stage_seconds();
    outln!(
        "total: ordering {:.1} ms, tracing {:.1} ms, shading {:.1} ms; {} pass(es)",
        o * 1e3,
        t * 1e3,
        sh * 1e3,
        stats.passes
    );
    if let Some(p) = &stats.photons {
        let (po, pt, ps) = clustray::render::DepthStats::stage_sums(&p.depths);
        outln!(
            "photons: {} pass(es) of {} photons, {} photon rays, {} stored ({:.1} MB), radius {:.4} -> {:.4}; {:.2} s (ordering {:.1} ms, tracing {:.1} ms, shading {:.1} ms, grids {:.1} ms)",
            p.passes,
            p.per_pass,
            p.rays(),
            p.deposits,
            p.bytes as f64 / 1e6,
            p.radius.0,
            p.radius.1,
            p.seconds,
            po * 1e3,
            pt * 1e3,
            ps * 1e3,
            p.build_s * 1e3
        );
    }
    if let Some(p) = &stats.auto_probe {
        outln!(
            "auto: measured {} pixels in pairs of passes spread over the image, generation order {:.1} ns/ray, clustered {:.1} ns/ray; rendered the rest {}",
            p.pixels,
            p.generation_ns_per_ray,
            p.clustered_ns_per_ray,
            p.chosen.as_str()
        );
    }
    outln!("wrote {}", a.out.display());
    if let Some(e) = &a.exr {
        outln!("wrote {}", e.display());
    }
}
