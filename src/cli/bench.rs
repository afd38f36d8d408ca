//! `clustray bench`: build a scene's secondary-ray workload once and trace it with every
//! backend, mode and order; print a table or JSON, run sweeps, write PNG charts.

use super::plot;
use super::{CliError, ClusterKnobs};
use clap::Args;
use clustray::backend::BuildQuality;
use clustray::bench::orderings::{default_local_window, parse_orders};
use clustray::bench::{
    combos_for, run, BackendKind, BenchConfig, BenchOrder, BenchReport, ClusterShape, Combo,
    Engines, SweepParam, Workload, WorkloadParams,
};
use clustray::cluster::{ClusterParams, Order};
use clustray::embree::Device;
use clustray::rayfile;
use clustray::scene::{load_scene, LoadOptions, Sidecar};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `--backend`'s default: every backend of this build (the BVH needs the cargo feature `bvh`).
#[cfg(feature = "bvh")]
const DEFAULT_BACKENDS: &str = "embree,bvh";
/// `--backend`'s default: every backend of this build (the BVH needs the cargo feature `bvh`).
#[cfg(not(feature = "bvh"))]
const DEFAULT_BACKENDS: &str = "embree";

/// Arguments of `clustray bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scene file (Wavefront OBJ). May be left out with `--ladder`.
    pub scene: Option<PathBuf>,
    /// Sidecar TOML whose `[camera]` (and width/height for the aspect) replaces the scene's
    /// (default: the sidecar beside the scene, else a camera framing the bounds).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Multiply every vertex position by this after loading (conference: 0.003 for metres);
    /// the camera is taken in the scaled units.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f32,
    /// Upper bound on the stored secondary rays (the four streams together); with
    /// `--workload photons`, the photons emitted.
    #[arg(long, default_value_t = 1_000_000)]
    pub rays: usize,
    /// What rays to make from the scene: `paths` (camera paths' first two bounces and their
    /// shadow rays: streams bounce1, shadow1, bounce2, shadow2) or `photons` (the photon rays
    /// of a `--caustics photons` render's first pass, --rays photons, up to --max-depth - 1
    /// specular bounces: streams photon1, photon2...; photons leave emissive triangles and the
    /// sky).
    #[arg(long, default_value = "paths")]
    pub workload: String,
    /// Thread counts, comma-separated (default: all cores).
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Timed repetitions per combination (interleaved).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Print the report as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON report to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Sweeps to run: angle, cells (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub sweep: Vec<String>,
    /// Epsilon values of the angle sweep, degrees.
    #[arg(long, value_delimiter = ',', default_value = "2,5,10,20,45")]
    pub sweep_angles: Vec<f64>,
    /// Origin-cell counts of the cells sweep.
    #[arg(long, value_delimiter = ',', default_value = "4,8,16,32,64")]
    pub sweep_cells: Vec<f64>,
    /// Write PNG charts into this directory.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Plot speed-up vs scene size from these JSON reports (with `--plot`); runs nothing else
    /// when no scene is given.
    #[arg(long, value_delimiter = ',')]
    pub ladder: Vec<PathBuf>,
    /// Backends to compare, comma-separated: embree, bvh.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_BACKENDS)]
    pub backend: Vec<String>,
    /// Cluster shape of every backend's clustered order.
    #[command(flatten)]
    pub cluster: ClusterKnobs,
    /// Time only ORDER,BACKEND[,MODE] (e.g. `clustered,bvh,cluster`); BACKEND `none` orders
    /// but traces nothing (the cache-profiling baseline).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Skip the untimed BVH counting run.
    #[arg(long)]
    pub no_count: bool,
    /// Orderings of the main table, comma-separated, or `all`. Every ordering is a key for the
    /// same ordering engine (one bucket pass + in-bucket sort, clusters = runs of equal keys,
    /// split at --max-cluster), quantised with the same --cluster-angle/--cluster-cells:
    /// generation (spawn order); random (shuffle, the baseline); clustered (the paper: origin
    /// cell Morton, then direction cell); octant-morton (direction octant, then origin Morton:
    /// the classic coarse sort); morton (origin cell only); direction (direction cell only);
    /// hilbert (the paper's key, origin cells along a Hilbert curve); termination (origin and
    /// estimated termination point interleaved: Meister et al. 2020, On Ray Reordering
    /// Techniques for Faster GPU Ray Tracing); ray-classes (origin cell, octant, direction cell;
    /// the BVH also traces them from cached entry nodes, mode `entry`: Hendrich et al. 2019,
    /// Ray Classification for Accelerated BVH Traversal); local-sort (the paper's key sorted
    /// only within cache-sized windows of the spawn order, no global sort: Afra et al. 2016,
    /// Local Shading Coherence Extraction for SIMD-Efficient Path Tracing on CPUs).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "generation,random,clustered"
    )]
    pub order: Vec<String>,
    /// Benchmark the rays stored in FILE (clustray's ray stream format, binary or CSV: see the
    /// README) against SCENE instead of making the workload from the scene; labelled rays form
    /// one stream per label (camera, bounceN, shadowN; shadow rays are occlusion queries).
    /// --rays does not apply.
    #[arg(long)]
    pub rays_file: Option<PathBuf>,
    /// Write the workload benchmarked to FILE in the ray stream format (CSV if FILE ends in
    /// .csv, binary otherwise), with labels and prev_len, then run the benchmark as usual.
    #[arg(long)]
    pub dump_rays: Option<PathBuf>,
    /// Rays per window of the local-sort ordering [default: the per-core L2 cache's worth of
    /// 80-byte records, a power of two].
    #[arg(long)]
    pub local_window: Option<usize>,
    /// Largest cached entry cut per ray class (BVH `entry` mode), 8..=256.
    #[arg(long, default_value_t = clustray::bvh::entry::DEFAULT_ENTRY_BUDGET)]
    pub entry_budget: usize,
    /// Do not read hardware counters (perf_event_open) per row.
    #[arg(long)]
    pub no_counters: bool,
    /// Acceleration-structure build of both backends: low, medium or high (default: high
    /// whatever the size, so results compare with BENCHMARKS.md, all measured at high).
    #[arg(long)]
    pub build_quality: Option<String>,
    /// Random seed of the workload and the random order.
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Time whole renders of SCENE per order instead of the stored secondary rays (load and
    /// build once, renders interleaved; the render flags below apply).
    #[arg(long)]
    pub render: bool,
    /// Orders of `--render`, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "generation,clustered,random"
    )]
    pub orders: Vec<Order>,
    /// Image width of `--render` (default: the sidecar's, else 512).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height of `--render` (default: the sidecar's, else 512).
    #[arg(long)]
    pub height: Option<u32>,
    /// Samples per pixel of `--render`.
    #[arg(long, default_value_t = 4)]
    pub spp: u32,
    /// Maximum scattering events of `--render` and of `--workload photons`.
    #[arg(long, default_value_t = 4)]
    pub max_depth: u32,
    /// `--render`, clustered order: trace each cluster's shadow rays with it instead of
    /// ordering them into clusters of their own.
    #[arg(long)]
    pub shadows_with_parent: bool,
}

fn parse_only(only: &[String], backends: &[BackendKind]) -> Result<Option<Vec<Combo>>, CliError> {
    if only.is_empty() {
        return Ok(None);
    }
    let bad = || {
        CliError::usage(format!(
            "--only {}: expected ORDER,BACKEND[,MODE] (ORDER one of --order's names, BACKEND embree|bvh|none)",
            only.join(",")
        ))
    };
    if only.len() < 2 || only.len() > 3 {
        return Err(bad());
    }
    let order = BenchOrder::parse(&only[0]).map_err(|_| bad())?;
    if only[1] == "none" {
        return Ok(Some(vec![Combo {
            order,
            engine: None,
        }]));
    }
    let kind = BackendKind::parse(&only[1]).ok_or_else(bad)?;
    if !backends.contains(&kind) {
        return Err(CliError::usage(format!(
            "--only {}: backend {} is not in --backend",
            only.join(","),
            only[1]
        )));
    }
    let v: Vec<Combo> = combos_for(&[kind], &[order])
        .into_iter()
        .filter(|c| c.order == order)
        .filter(|c| only.len() < 3 || c.engine.is_some_and(|e| e.mode() == only[2]))
        .collect();
    if v.is_empty() {
        return Err(bad());
    }
    Ok(Some(v))
}

/// Runs `clustray bench`.
pub fn run_cli(a: BenchArgs) -> Result<(), CliError> {
    let mut backends = Vec::new();
    for b in &a.backend {
        let k = BackendKind::parse(b)
            .ok_or_else(|| CliError::usage(format!("--backend {b}: expected embree or bvh")))?;
        if !k.choice().available() {
            return Err(CliError::usage(format!(
                "--backend {b}: this clustray was built without the cargo feature `bvh`"
            )));
        }
        if !backends.contains(&k) {
            backends.push(k);
        }
    }
    backends.sort();
    let mut sweeps = Vec::new();
    for s in &a.sweep {
        let p = SweepParam::parse(s)
            .ok_or_else(|| CliError::usage(format!("--sweep {s}: expected angle or cells")))?;
        let values = match p {
            SweepParam::Angle => a.sweep_angles.clone(),
            SweepParam::Cells => a.sweep_cells.clone(),
        };
        for &v in &values {
            let ok = match p {
                SweepParam::Angle => v > 0.0 && v <= 90.0,
                SweepParam::Cells => (1.0..=1024.0).contains(&v),
            };
            if !ok {
                return Err(CliError::usage(format!(
                    "sweep {s} value {v} out of range (angle (0, 90], cells 1..1024)"
                )));
            }
        }
        sweeps.push((p, values));
    }
    let threads = if a.threads.is_empty() {
        vec![std::thread::available_parallelism().map_or(1, |n| n.get())]
    } else {
        a.threads.clone()
    };
    for &t in &threads {
        clustray::render::check_threads(t)
            .map_err(|e| CliError::usage(e.message_with("--threads")))?;
    }
    if a.rays == 0 || a.reps == 0 || a.reps > 1000 {
        return Err(CliError::usage(
            "--rays must be positive and --reps between 1 and 1000",
        ));
    }
    if !(a.scale.is_finite() && a.scale > 0.0) {
        return Err(CliError::usage(format!(
            "--scale {} must be positive",
            a.scale
        )));
    }
    // One default shape for both backends; the report keeps the BVH's shape apart.
    let cluster = a.cluster.over(ClusterParams::default());
    let bvh_cluster = cluster;
    cluster.validate().map_err(CliError::setting)?;
    bvh_cluster.validate().map_err(CliError::setting)?;
    let only = parse_only(&a.only, &backends)?;
    let orders = parse_orders(&a.order).map_err(|e| CliError::usage(format!("--order: {e}")))?;
    if orders.is_empty() {
        return Err(CliError::usage("--order: no ordering given"));
    }
    if a.local_window == Some(0) {
        return Err(CliError::usage("--local-window must be positive"));
    }
    if !(clustray::bvh::ARITY..=clustray::bvh::entry::MAX_ENTRY_BUDGET).contains(&a.entry_budget) {
        return Err(CliError::usage(format!(
            "--entry-budget {} must be between {} and {}",
            a.entry_budget,
            clustray::bvh::ARITY,
            clustray::bvh::entry::MAX_ENTRY_BUDGET
        )));
    }
    if a.render && (a.rays_file.is_some() || a.dump_rays.is_some()) {
        return Err(CliError::usage(
            "--rays-file and --dump-rays apply to the stored-ray benchmark, not --render",
        ));
    }
    let photons = match a.workload.as_str() {
        "paths" => false,
        "photons" => true,
        w => {
            return Err(CliError::usage(format!(
                "--workload {w}: expected paths or photons"
            )))
        }
    };
    if photons && (a.render || a.rays_file.is_some()) {
        return Err(CliError::usage(
            "--workload photons makes the stored-ray benchmark's rays from the scene: not with --render or --rays-file",
        ));
    }
    if photons && u32::try_from(a.rays).is_err() {
        return Err(CliError::usage(format!(
            "--rays {}: at most {} photons",
            a.rays,
            u32::MAX
        )));
    }
    if photons && !(1..=255).contains(&a.max_depth) {
        return Err(CliError::usage(format!(
            "--max-depth {}: must be between 1 and 255",
            a.max_depth
        )));
    }
    super::render::parse_build_quality(a.build_quality.as_deref())?;
    if !a.ladder.is_empty() && a.plot.is_none() {
        return Err(CliError::usage("--ladder needs --plot DIR"));
    }

    let mut ladder = Vec::new();
    for p in &a.ladder {
        let text = std::fs::read_to_string(p)
            .map_err(|e| CliError::failed(format!("{}: {e}", p.display())))?;
        ladder.push(
            BenchReport::from_json(&text)
                .map_err(|e| CliError::failed(format!("{}: {e}", p.display())))?,
        );
    }
    if !ladder.is_empty() {
        if let Some(dir) = &a.plot {
            let f = plot::plot_ladder(&ladder, dir).map_err(CliError::failed)?;
            eprintln!("wrote {}", f.display());
        }
    }
    let Some(scene_path) = a.scene.clone() else {
        if ladder.is_empty() {
            return Err(CliError::usage(
                "a SCENE is required (or --ladder with --plot)",
            ));
        }
        return Ok(());
    };
    if !scene_path.is_file() {
        return Err(CliError::usage(format!(
            "{}: scene file not found",
            scene_path.display()
        )));
    }

    if a.render {
        return bench_render(&a, &scene_path, &threads, &backends, cluster, bvh_cluster);
    }
    let cfg = BenchConfig {
        threads,
        reps: a.reps,
        cluster,
        bvh_cluster,
        backends: backends.clone(),
        only,
        count: !a.no_count,
        sweeps,
        seed: a.seed as u64,
        orders,
        local_window: a.local_window.unwrap_or_else(default_local_window),
        entry_budget: a.entry_budget,
        counters: !a.no_counters,
    };
    let Some(report) = super::distribute::bench_report(bench_scene(&a, &scene_path, &cfg))? else {
        return Ok(()); // another rank of the MPI job reports
    };
    if a.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.table());
    }
    if let Some(o) = &a.out {
        write_atomic(o, report.to_json().as_bytes())?;
    }
    if let Some(dir) = &a.plot {
        for f in plot::plot_report(&report, dir).map_err(CliError::failed)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    clustray::image_io::write_bytes_atomic(path, bytes).map_err(|e| CliError::failed(e.to_string()))
}

/// The commit measured: `$CLUSTRAY_COMMIT` if set (a binary built from a clean copy of a
/// commit), else `git describe --always --dirty` of the working directory.
fn git_commit() -> Option<String> {
    if let Ok(c) = std::env::var("CLUSTRAY_COMMIT") {
        return Some(c);
    }
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn bench_scene(a: &BenchArgs, path: &Path, cfg: &BenchConfig) -> Result<BenchReport, CliError> {
    let say = |s: &str| {
        if !a.quiet {
            eprintln!("bench: {s}");
        }
    };
    let t = Instant::now();
    let (scene, aspect) = load_bench_scene(a, path)?;
    let load_s = t.elapsed().as_secs_f64();
    say(&format!(
        "loaded {} ({} triangles) in {load_s:.2} s",
        path.display(),
        scene.mesh.triangle_count()
    ));
    let device = Device::new().map_err(|e| CliError::failed(e.to_string()))?;
    let quality = super::render::parse_build_quality(a.build_quality.as_deref())?
        .unwrap_or(BuildQuality::High);
    let engines = Engines::build_with_quality(
        &device,
        &scene.mesh,
        cfg.backends.contains(&BackendKind::Bvh),
        quality,
    )
    .map_err(CliError::from_lib)?;
    say(&format!(
        "built ({} quality) embree in {:.2} s{}",
        quality.as_str(),
        engines.embree_build_s,
        engines
            .bvh_build_s
            .map(|s| format!(", bvh in {s:.2} s"))
            .unwrap_or_default()
    ));
    let t = Instant::now();
    let workload = match &a.rays_file {
        Some(f) => {
            let file = rayfile::read(f).map_err(|e| CliError::from_lib(e.into()))?;
            let w = Workload::from_ray_file(&file);
            say(&format!(
                "workload: {} rays from {} ({})",
                w.total_rays(),
                f.display(),
                w.stream_counts()
            ));
            if w.total_rays() == 0 {
                return Err(CliError::failed(format!("{}: holds no rays", f.display())));
            }
            w
        }
        None if a.workload == "photons" => {
            let w = Workload::photons(&scene, engines.embree(), a.rays as u32, a.max_depth, a.seed);
            say(&format!(
                "workload: {} photon rays from {} photons in {:.2} s ({})",
                w.total_rays(),
                a.rays,
                t.elapsed().as_secs_f64(),
                w.stream_counts()
            ));
            if w.total_rays() == 0 {
                return Err(CliError::failed(format!(
                    "{}: no photons: the scene has no emissive triangle and a black sky (photons leave emissive triangles and the sky)",
                    path.display()
                )));
            }
            w
        }
        None => {
            let w = Workload::build(
                &scene,
                engines.embree(),
                &WorkloadParams {
                    max_rays: a.rays,
                    aspect,
                    seed: a.seed,
                },
            );
            say(&format!(
                "workload: {} rays from {} camera rays ({}x{}) in {:.2} s",
                w.total_rays(),
                w.camera_rays,
                w.width,
                w.height,
                t.elapsed().as_secs_f64()
            ));
            w
        }
    };
    let workload_s = t.elapsed().as_secs_f64();
    if let Some(out) = &a.dump_rays {
        let (rays, columns) = workload.to_stored_rays();
        rayfile::write(out, &rays, columns, rayfile::Format::for_path(out))
            .map_err(CliError::from_lib)?;
        say(&format!("wrote {} rays to {}", rays.len(), out.display()));
    }
    if workload.total_rays() == 0 {
        return Err(CliError::failed(format!(
            "{}: the camera sees nothing, so there are no secondary rays (give --camera)",
            path.display()
        )));
    }
    // Under mpirun: this rank's share of every stream.
    let workload = super::distribute::bench_streams(workload)?;
    let mut report = BenchReport {
        scene: path.display().to_string(),
        triangles: scene.mesh.triangle_count(),
        camera_rays: workload.camera_rays,
        emitter_shadows: workload.emitter_shadows,
        reps: cfg.reps,
        cluster_angle: cfg.cluster.angle_deg as f64,
        cluster_cells: cfg.cluster.cells,
        max_cluster: cfg.cluster.max_cluster,
        bvh_cluster: Some(ClusterShape {
            angle: cfg.bvh_cluster.angle_deg as f64,
            cells: cfg.bvh_cluster.cells,
            max_cluster: cfg.bvh_cluster.max_cluster,
        }),
        load_s,
        embree_build_s: engines.embree_build_s,
        embree_version: Some(clustray::embree::EMBREE_VERSION.to_string()),
        bvh_build_s: engines.bvh_build_s,
        bvh_bytes_per_triangle: engines.bvh_bytes_per_triangle,
        bvh_isa: engines.bvh_isa.map(|i| i.name().to_string()),
        workload_s,
        commit: git_commit(),
        rays_file: a.rays_file.as_ref().map(|f| f.display().to_string()),
        workload: a.rays_file.is_none().then(|| a.workload.clone()),
        ..BenchReport::default()
    };
    let bounds = scene.mesh.bounds();
    run(&engines, &workload, &bounds, cfg, &mut report, &mut |s| {
        say(s)
    })
    .map_err(CliError::from_lib)?;
    Ok(report)
}

/// `clustray bench --render`: whole renders per order, per backend and thread count.
fn bench_render(
    a: &BenchArgs,
    path: &Path,
    threads: &[usize],
    backends: &[BackendKind],
    cluster: ClusterParams,
    bvh_cluster: ClusterParams,
) -> Result<(), CliError> {
    use clustray::backend::Factory;
    use clustray::render::RenderSettings;
    let say = |s: &str| {
        if !a.quiet {
            eprintln!("bench: {s}");
        }
    };
    let sidecar = Sidecar::load(&Sidecar::path_for(path))
        .map_err(|e| CliError::failed(e.to_string()))?
        .unwrap_or_default();
    let base = RenderSettings {
        width: a.width.or(sidecar.width).unwrap_or(512),
        height: a.height.or(sidecar.height).unwrap_or(512),
        spp: a.spp,
        max_depth: a.max_depth,
        seed: a.seed,
        shadow_clusters: !a.shadows_with_parent,
        ..RenderSettings::default()
    };
    base.validate().map_err(CliError::setting)?;
    let (scene, _) = load_bench_scene(a, path)?;
    // `--build-quality`, else high, as the stored-ray benchmark.
    let quality = super::render::parse_build_quality(a.build_quality.as_deref())?
        .unwrap_or(BuildQuality::High);
    let mut reports = Vec::new();
    for &kind in backends {
        // The Embree device starts outside the timed build, as it always has.
        let factory = Factory::new(kind.choice()).map_err(CliError::from_lib)?;
        let t = Instant::now();
        // With the scene's alpha cut-outs: the renders timed are the ones `clustray render`
        // makes.
        let backend = factory
            .build(&scene, quality)
            .map_err(CliError::from_lib)?
            .backend;
        let shape = match kind {
            BackendKind::Embree => cluster,
            BackendKind::Bvh => bvh_cluster,
        };
        say(&format!(
            "built {} in {:.2} s",
            kind.as_str(),
            t.elapsed().as_secs_f64()
        ));
        for &th in threads {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(th)
                .build()
                .map_err(|e| CliError::failed(format!("cannot start {th} threads: {e}")))?;
            let settings = RenderSettings {
                cluster: shape,
                ..base.clone()
            };
            let mut r = pool
                .install(|| {
                    clustray::bench::render::bench_renders(
                        &scene,
                        backend.as_ref(),
                        &settings,
                        &a.orders,
                        a.reps,
                        &mut |s| say(s),
                    )
                })
                .map_err(CliError::from_lib)?;
            r.scene = path.display().to_string();
            r.build_quality = quality.as_str().to_string();
            if !a.json {
                print!("{}", r.table());
            }
            reports.push(r);
        }
    }
    let json = serde_json::to_string_pretty(&reports).unwrap_or_default();
    if a.json {
        println!("{json}");
    }
    if let Some(o) = &a.out {
        write_atomic(o, json.as_bytes())?;
    }
    Ok(())
}

/// Loads the scene of a benchmark, with `--scale` applied and `--camera`'s camera; returns it
/// with the image aspect ratio of the sidecar used.
fn load_bench_scene(a: &BenchArgs, path: &Path) -> Result<(clustray::scene::Scene, f32), CliError> {
    let mut scene =
        load_scene(path, &LoadOptions::default()).map_err(|e| CliError::failed(e.to_string()))?;
    for w in &scene.warnings {
        if !a.quiet {
            eprintln!("clustray: warning: {w}");
        }
    }
    let mut aspect = 1.0f32;
    let sidecar = match &a.camera {
        Some(c) => Some(
            Sidecar::load(c)
                .map_err(|e| CliError::failed(e.to_string()))?
                .ok_or_else(|| CliError::usage(format!("--camera {}: not found", c.display())))?,
        ),
        None => {
            Sidecar::load(&Sidecar::path_for(path)).map_err(|e| CliError::failed(e.to_string()))?
        }
    };
    if a.scale != 1.0 {
        for p in &mut scene.mesh.positions {
            *p = p.map(|x| x * a.scale);
        }
        scene.camera.position *= a.scale;
        scene.camera.target *= a.scale;
    }
    if let Some(sc) = &sidecar {
        if let (Some(w), Some(h)) = (sc.width, sc.height) {
            aspect = w as f32 / h as f32;
        }
        if let (Some(c), Some(_)) = (&sc.camera, &a.camera) {
            if let Some(p) = c.position {
                scene.camera.position = Vec3::from(p);
            }
            if let Some(t) = c.target {
                scene.camera.target = Vec3::from(t);
            }
            if let Some(u) = c.up {
                scene.camera.up = Vec3::from(u);
            }
            if let Some(f) = c.fov {
                scene.camera.fov_y_deg = f;
            }
        }
    }
    Ok((scene, aspect))
}
