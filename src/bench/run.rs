//! Ordering and timing: every (engine, order) combination over the same stored streams,
//! repetitions interleaved, medians with min/max.

use super::counters::{self, CounterEvent, ROW_EVENTS};
use super::engines::{BackendKind, Engine, Engines};
use super::orderings::{default_local_window, order_stream_with, BenchOrder, ClassCuts};
use super::report::{BenchReport, ComboResult, StreamInfo, SweepPoint, SweepResult};
use super::workload::{RayKind, Stream, Workload};
use crate::backend::embree::EmbreeMode;
use crate::backend::{StreamKind, TraversalStats};
use crate::cluster::{ClusterParams, Order, StreamOrder};
use crate::embree::HAS_STREAMS;
use crate::ray::{Ray, RayHit};
use crate::scene::Aabb;
use rayon::prelude::*;
use std::time::Instant;

/// Which parameter a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SweepParam {
    /// Direction-cell width epsilon, degrees (`--cluster-angle`).
    Angle,
    /// Origin grid cells per axis (`--cluster-cells`).
    Cells,
}

impl SweepParam {
    /// `"angle"` or `"cells"`.
    pub fn as_str(self) -> &'static str {
        match self {
            SweepParam::Angle => "angle",
            SweepParam::Cells => "cells",
        }
    }

    /// Parses `angle` / `cells`.
    pub fn parse(s: &str) -> Option<SweepParam> {
        match s {
            "angle" => Some(SweepParam::Angle),
            "cells" => Some(SweepParam::Cells),
            _ => None,
        }
    }

    /// The default values swept.
    pub fn default_values(self) -> Vec<f64> {
        match self {
            SweepParam::Angle => vec![2.0, 5.0, 10.0, 20.0, 45.0],
            SweepParam::Cells => vec![4.0, 8.0, 16.0, 32.0, 64.0],
        }
    }
}

/// One combination to time: an order and an engine (`None` = order only, trace nothing; the
/// cache-profiling baseline).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Combo {
    /// Ray order.
    pub order: BenchOrder,
    /// Tracing path, or `None` for "order but do not trace".
    pub engine: Option<Engine>,
}

/// Everything [`run`] needs besides the scene.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Thread counts to run the main table at (each gets its own rayon pool).
    pub threads: Vec<usize>,
    /// Timed repetitions per combination.
    pub reps: usize,
    /// Clustering knobs of the clustered order for Embree (and the sweeps' base).
    pub cluster: ClusterParams,
    /// Clustering knobs of the BVH backend's clustered order (its own default shape,
    /// the same as `cluster` unless set apart); the BVH rows of every order are cut with these.
    pub bvh_cluster: ClusterParams,
    /// Backends to compare.
    pub backends: Vec<BackendKind>,
    /// Restrict the main table to these combinations (`None` = every combination).
    pub only: Option<Vec<Combo>>,
    /// Run the untimed counting pass for the BVH rows.
    pub count: bool,
    /// Sweeps to run after the main table, each with its values.
    pub sweeps: Vec<(SweepParam, Vec<f64>)>,
    /// Salt of the random order.
    pub seed: u64,
    /// Orderings of the main table when `only` is not given.
    pub orders: Vec<BenchOrder>,
    /// Rays per window of the `local-sort` ordering.
    pub local_window: usize,
    /// Largest entry cut per ray class of the BVH's `entry` mode.
    pub entry_budget: usize,
    /// Count hardware events per row where the kernel allows ([`counters`]).
    pub counters: bool,
}

impl Default for BenchConfig {
    /// One thread count (1), 5 reps, the default cluster shape for both backends, every
    /// backend of this build, the renderer's three orders, counting on, no sweeps.
    fn default() -> Self {
        BenchConfig {
            threads: vec![1],
            reps: 5,
            cluster: ClusterParams::default(),
            bvh_cluster: ClusterParams::default(),
            backends: BackendKind::available(),
            only: None,
            count: true,
            sweeps: Vec::new(),
            seed: 0,
            orders: BenchOrder::RENDERER.to_vec(),
            local_window: default_local_window(),
            entry_budget: crate::bvh::entry::DEFAULT_ENTRY_BUDGET,
            counters: true,
        }
    }
}

/// One stored stream ordered: its slot order and clusters (the records are gathered per cluster
/// when traced, as the renderer does).
#[derive(Clone, Debug, Default)]
pub struct OrderedStream {
    /// The order.
    pub order: StreamOrder<Ray>,
    /// The cached entry cuts of its ray classes (`ray-classes` ordering with the BVH's
    /// `entry` mode only).
    pub classes: Option<ClassCuts>,
}

/// Orders one stream with the renderer's ordering ([`StreamOrder`]: keys + radix sort + cluster
/// cutting) into `out`, whose buffers are kept between calls as the renderer keeps its own
/// between depths. With the gathering of each cluster's rays when it is traced
/// ([`trace_timed`]), this is the cost the benchmark reports as "ordering".
pub fn order_stream_into(
    stream: &Stream,
    order: Order,
    params: &ClusterParams,
    bounds: &Aabb,
    salt: u64,
    out: &mut OrderedStream,
) {
    order_stream_with(
        stream,
        order.into(),
        params,
        bounds,
        salt,
        default_local_window(),
        out,
    );
}

/// [`order_stream_into`] into a fresh buffer.
pub fn order_stream(
    stream: &Stream,
    order: Order,
    params: &ClusterParams,
    bounds: &Aabb,
    salt: u64,
) -> OrderedStream {
    let mut out = OrderedStream::default();
    order_stream_into(stream, order, params, bounds, salt, &mut out);
    out
}

/// Orders every stream of the workload into `out` (buffers reused); returns the seconds.
fn order_all(
    w: &Workload,
    order: BenchOrder,
    params: &ClusterParams,
    bounds: &Aabb,
    salt: u64,
    local_window: usize,
    out: &mut Vec<OrderedStream>,
) -> f64 {
    out.resize_with(w.streams.len(), OrderedStream::default);
    let t = Instant::now();
    for (i, (s, o)) in w.streams.iter().zip(out.iter_mut()).enumerate() {
        order_stream_with(
            s,
            order,
            params,
            bounds,
            salt ^ (i as u64) << 40,
            local_window,
            o,
        );
    }
    t.elapsed().as_secs_f64()
}

/// Builds the entry cuts of every ray class of every ordered stream (the `entry` mode's
/// cache); returns the seconds, which that mode's rows are charged as ordering.
fn build_cuts(engines: &Engines, streams: &mut [OrderedStream], budget: usize) -> f64 {
    let t = Instant::now();
    for o in streams.iter_mut() {
        o.classes = Some(ClassCuts::build(engines, &o.order, budget));
    }
    t.elapsed().as_secs_f64()
}

/// Seconds of one traced stream: the wall-clock time of its cluster tasks, split between
/// gathering each cluster's records (ordering) and tracing them in proportion to the time the
/// tasks spent on each.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TraceTimes {
    /// Gathering the records of each cluster in slot order.
    pub gather_s: f64,
    /// Tracing them.
    pub trace_s: f64,
}

/// Splits `wall` seconds in proportion to the task seconds `parts`.
pub fn split_wall<const N: usize>(wall: f64, parts: [f64; N]) -> [f64; N] {
    let total: f64 = parts.iter().sum();
    if total > 0.0 {
        parts.map(|p| wall * p / total)
    } else {
        [0.0; N]
    }
}

/// Traces one ordered stream with `engine` as the renderer does: clusters in parallel, each
/// task gathering its cluster's rays into a small buffer and tracing it.
pub fn trace_timed(
    engines: &Engines,
    engine: Engine,
    stream: &Stream,
    ordered: &OrderedStream,
) -> TraceTimes {
    let order = &ordered.order;
    let wall = Instant::now();
    if let (Engine::BvhEntry, Some(classes), Some(bvh)) = (engine, &ordered.classes, engines.bvh())
    {
        let (g, t) = trace_classes(stream.kind, order, classes, |cut, rays| match rays {
            Records::Closest(v) => bvh.intersect_from_cut(cut, v),
            Records::Shadow(v) => bvh.occluded_from_cut(cut, v),
        });
        let [gather_s, trace_s] = split_wall(wall.elapsed().as_secs_f64(), [g, t]);
        return TraceTimes { gather_s, trace_s };
    }
    let (g, t) = match stream.kind {
        RayKind::Closest => order
            .clusters()
            .par_iter()
            .map_init(Vec::new, |local: &mut Vec<RayHit>, c| {
                let t0 = Instant::now();
                local.clear();
                local.extend(order.cluster(c).iter().map(|&r| RayHit::new(r)));
                let t1 = Instant::now();
                engines.intersect(engine, local);
                ((t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64())
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1)),
        RayKind::Shadow => order
            .clusters()
            .par_iter()
            .map_init(Vec::new, |local: &mut Vec<Ray>, c| {
                let t0 = Instant::now();
                local.clear();
                local.extend_from_slice(order.cluster(c));
                let t1 = Instant::now();
                engines.occluded(engine, local);
                ((t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64())
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1)),
    };
    let [gather_s, trace_s] = split_wall(wall.elapsed().as_secs_f64(), [g, t]);
    TraceTimes { gather_s, trace_s }
}

/// One task's records, as `trace_classes` hands them to the tracer.
enum Records<'a> {
    Closest(&'a mut [RayHit]),
    Shadow(&'a mut [Ray]),
}

/// The `entry` mode: clusters in parallel, each cut into its classes' pieces, each piece
/// gathered and traced from its class's cut. Returns the task seconds (gathering, tracing).
fn trace_classes<F>(
    kind: RayKind,
    order: &StreamOrder<Ray>,
    classes: &ClassCuts,
    trace: F,
) -> (f64, f64)
where
    F: Fn(&crate::bvh::entry::EntryCut, Records<'_>) + Sync,
{
    order
        .clusters()
        .par_iter()
        .map_init(
            || (Vec::<RayHit>::new(), Vec::<Ray>::new()),
            |(hits, rays), c| {
                let (mut g, mut t) = (0.0, 0.0);
                for (start, len, cut) in classes.pieces(c.start, c.len) {
                    let src = &order.records()[start as usize..(start + len) as usize];
                    let t0 = Instant::now();
                    let recs = match kind {
                        RayKind::Closest => {
                            hits.clear();
                            hits.extend(src.iter().map(|&r| RayHit::new(r)));
                            Records::Closest(hits)
                        }
                        RayKind::Shadow => {
                            rays.clear();
                            rays.extend_from_slice(src);
                            Records::Shadow(rays)
                        }
                    };
                    let t1 = Instant::now();
                    trace(cut, recs);
                    g += (t1 - t0).as_secs_f64();
                    t += t1.elapsed().as_secs_f64();
                }
                (g, t)
            },
        )
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// [`trace_timed`] over every stream of the workload, summed.
pub fn trace_all(
    engines: &Engines,
    engine: Engine,
    w: &Workload,
    streams: &[OrderedStream],
) -> TraceTimes {
    w.streams
        .iter()
        .zip(streams)
        .map(|(s, o)| trace_timed(engines, engine, s, o))
        .fold(TraceTimes::default(), |a, b| TraceTimes {
            gather_s: a.gather_s + b.gather_s,
            trace_s: a.trace_s + b.trace_s,
        })
}

/// The untimed counting pass of a BVH engine over ordered streams.
fn count(
    engines: &Engines,
    engine: Engine,
    w: &Workload,
    streams: &[OrderedStream],
) -> Option<TraversalStats> {
    let c = engines.counting(engine)?;
    for (s, o) in w.streams.iter().zip(streams) {
        let order = &o.order;
        if let (Engine::BvhEntry, Some(classes)) = (engine, &o.classes) {
            let b = c.backend();
            trace_classes(s.kind, order, classes, |cut, rays| match rays {
                Records::Closest(v) => b.intersect_from_cut(cut, v),
                Records::Shadow(v) => b.occluded_from_cut(cut, v),
            });
            continue;
        }
        match s.kind {
            RayKind::Closest => order.clusters().par_iter().for_each(|cl| {
                let mut v: Vec<RayHit> =
                    order.cluster(cl).iter().map(|&r| RayHit::new(r)).collect();
                c.intersect(&mut v);
            }),
            RayKind::Shadow => order.clusters().par_iter().for_each(|cl| {
                let mut v: Vec<Ray> = order.cluster(cl).to_vec();
                c.occluded(&mut v);
            }),
        }
    }
    Some(c.stats())
}

/// Median, min and max of a non-empty sample (0s for an empty one).
pub fn median_min_max(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let med = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    (med, s[0], s[n - 1])
}

/// Every combination of the configured backends with the renderer's three orders, in report
/// order.
pub fn all_combos(backends: &[BackendKind]) -> Vec<Combo> {
    combos_for(backends, &BenchOrder::RENDERER)
}

/// Every combination of the configured backends with `orders`, in report order; the
/// `ray-classes` ordering also gets the BVH's `entry` mode.
pub fn combos_for(backends: &[BackendKind], orders: &[BenchOrder]) -> Vec<Combo> {
    let mut v = Vec::new();
    for &b in backends {
        for e in Engine::all_of(b) {
            for &order in orders {
                v.push(Combo {
                    order,
                    engine: Some(e),
                });
            }
        }
        if b == BackendKind::Bvh && orders.contains(&BenchOrder::RayClasses) {
            v.push(Combo {
                order: BenchOrder::RayClasses,
                engine: Some(Engine::BvhEntry),
            });
        }
    }
    v
}

fn pool(threads: usize) -> crate::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| crate::Error::Threads {
            threads,
            message: e.to_string(),
        })
}

/// Runs the benchmark over `workload` and fills `report.results` and `report.sweeps`.
/// `progress` receives one line per finished stage.
pub fn run(
    engines: &Engines,
    workload: &Workload,
    bounds: &Aabb,
    cfg: &BenchConfig,
    report: &mut BenchReport,
    progress: &mut dyn FnMut(&str),
) -> crate::Result<()> {
    let total = workload.total_rays().max(1) as f64;
    report.streams = workload
        .streams
        .iter()
        .map(|s| StreamInfo {
            name: s.name.to_string(),
            kind: s.kind.as_str().to_string(),
            rays: s.rays.len(),
        })
        .collect();
    report.rays = workload.total_rays();
    let mut combos: Vec<Combo> = cfg
        .only
        .clone()
        .unwrap_or_else(|| combos_for(&cfg.backends, &cfg.orders));
    combos.retain(|c| c.engine.is_none_or(|e| engines.has(e)));
    // Each backend orders with its own cluster shape: one ordering per (order, shape) used.
    let shape = |c: &Combo| match c.engine {
        Some(e) if e.backend() == BackendKind::Bvh => cfg.bvh_cluster,
        _ => cfg.cluster,
    };
    let mut orders: Vec<(BenchOrder, ClusterParams)> = Vec::new();
    for o in BenchOrder::ALL {
        for c in combos.iter().filter(|c| c.order == o) {
            if !orders.contains(&(o, shape(c))) {
                orders.push((o, shape(c)));
            }
        }
    }
    let order_of = |c: &Combo| {
        orders
            .iter()
            .position(|&(o, p)| o == c.order && p == shape(c))
            .unwrap_or(0)
    };
    let reps = cfg.reps.max(1);
    // The `entry` mode needs its orderings' class cuts.
    let wants_cuts: Vec<bool> = (0..orders.len())
        .map(|oi| {
            combos
                .iter()
                .any(|c| c.engine == Some(Engine::BvhEntry) && order_of(c) == oi)
        })
        .collect();
    let mut counters_note: Option<String> = (!cfg.counters).then(|| "off (--no-counters)".into());

    for &threads in &cfg.threads {
        let pool = pool(threads)?;
        let results = pool.install(|| -> Vec<ComboResult> {
            let mut ordered: Vec<Vec<OrderedStream>> = vec![Vec::new(); orders.len()];
            let mut order_t: Vec<Vec<f64>> = vec![Vec::new(); orders.len()];
            let mut cut_t: Vec<Vec<f64>> = vec![Vec::new(); orders.len()];
            let mut trace_t: Vec<Vec<f64>> = vec![Vec::new(); combos.len()];
            let mut gather_t: Vec<Vec<f64>> = vec![Vec::new(); combos.len()];
            let mut events: Vec<Option<Vec<u64>>> =
                vec![Some(vec![0; ROW_EVENTS.len()]); combos.len()];
            let mut counting = counters_note.is_none();
            for _rep in 0..reps {
                for (oi, (order, params)) in orders.iter().enumerate() {
                    let s = order_all(
                        workload,
                        *order,
                        params,
                        bounds,
                        cfg.seed,
                        cfg.local_window,
                        &mut ordered[oi],
                    );
                    order_t[oi].push(s);
                    if wants_cuts[oi] {
                        cut_t[oi].push(build_cuts(engines, &mut ordered[oi], cfg.entry_budget));
                    }
                }
                for (ci, c) in combos.iter().enumerate() {
                    let Some(engine) = c.engine else { continue };
                    let oi = order_of(c);
                    let t = if counting {
                        let (t, n) = counters::measure(&ROW_EVENTS, || {
                            trace_all(engines, engine, workload, &ordered[oi])
                        });
                        match n {
                            Ok(n) => {
                                if let Some(acc) = &mut events[ci] {
                                    acc.iter_mut().zip(n).for_each(|(a, x)| *a += x);
                                }
                            }
                            Err(e) => {
                                counters_note =
                                    Some(format!("not available on this machine ({e})"));
                                counting = false;
                            }
                        }
                        t
                    } else {
                        trace_all(engines, engine, workload, &ordered[oi])
                    };
                    trace_t[ci].push(t.trace_s);
                    gather_t[ci].push(t.gather_s);
                }
            }
            if !counting {
                events.iter_mut().for_each(|e| *e = None);
            }
            combos
                .iter()
                .enumerate()
                .filter_map(|(ci, c)| {
                    let engine = c.engine?;
                    let oi = order_of(c);
                    let streams = &ordered[oi];
                    let (tmed, tmin, tmax) = median_min_max(&trace_t[ci]);
                    let cuts = if engine == Engine::BvhEntry {
                        median_min_max(&cut_t[oi]).0
                    } else {
                        0.0
                    };
                    let omed =
                        median_min_max(&order_t[oi]).0 + cuts + median_min_max(&gather_t[ci]).0;
                    let stats = if cfg.count {
                        count(engines, engine, workload, streams)
                    } else {
                        None
                    };
                    let clusters: usize = streams.iter().map(|s| s.order.clusters().len()).sum();
                    let mut r = ComboResult::new(
                        engine, c.order, threads, total, tmed, tmin, tmax, omed, clusters, stats,
                    );
                    if let Some(n) = &events[ci] {
                        r.set_counters(n, total * reps as f64);
                    }
                    if engine == Engine::BvhEntry {
                        let classes: Vec<&ClassCuts> =
                            streams.iter().filter_map(|s| s.classes.as_ref()).collect();
                        let n: usize = classes.iter().map(|c| c.len()).sum();
                        r.classes = Some(n);
                        r.entries_per_class = Some(
                            classes
                                .iter()
                                .map(|c| c.mean_entries() * c.len() as f64)
                                .sum::<f64>()
                                / n.max(1) as f64,
                        );
                    }
                    Some(r)
                })
                .collect()
        });
        let mut results = results;
        set_ratios(&mut results);
        progress(&format!(
            "{} threads: {} combinations x {} reps done",
            threads,
            results.len(),
            reps
        ));
        report.results.extend(results);
    }
    report.hw_counters = Some(counters_note.unwrap_or_else(|| {
        format!(
            "perf_event_open: {} (user space, every worker thread, tracing only)",
            ROW_EVENTS.map(CounterEvent::name).join(", ")
        )
    }));
    report.huge_pages = crate::huge_page_policy();
    report.local_window = Some(cfg.local_window);
    report.orderings =
        orders
            .iter()
            .map(|(o, _)| o.as_str().to_string())
            .fold(Vec::new(), |mut v, o| {
                if !v.contains(&o) {
                    v.push(o);
                }
                v
            });

    for (param, values) in &cfg.sweeps {
        let threads = cfg.threads.iter().copied().max().unwrap_or(1);
        let baseline = report
            .results
            .iter()
            .find(|r| r.threads == threads && r.is_baseline())
            .map(|r| r.mrays_per_s);
        let pool = pool(threads)?;
        let points = pool.install(|| {
            sweep(
                engines, workload, bounds, cfg, *param, values, threads, baseline,
            )
        });
        progress(&format!(
            "sweep {}: {} values done",
            param.as_str(),
            points.len()
        ));
        report.sweeps.extend(points);
    }
    Ok(())
}

/// Fills `ratio_vs_embree_random` from the Embree `single`/random row of the same threads.
fn set_ratios(results: &mut [ComboResult]) {
    let base = results
        .iter()
        .find(|r| r.is_baseline())
        .map(|r| r.mrays_per_s);
    for r in results.iter_mut() {
        r.set_baseline(base);
    }
}

/// The engines a sweep times (clustered order): the fastest cluster-capable paths.
fn sweep_engines(engines: &Engines) -> Vec<Engine> {
    [
        Engine::Embree(EmbreeMode::Single),
        // Embree 3's coherent stream; on Embree 4 the packet mode `auto` gives clusters.
        Engine::Embree(if HAS_STREAMS {
            EmbreeMode::CoherentStream
        } else {
            EmbreeMode::Auto.resolve(StreamKind::Cluster)
        }),
        Engine::Bvh { cluster: false },
        Engine::Bvh { cluster: true },
    ]
    .into_iter()
    .filter(|e| engines.has(*e))
    .collect()
}

#[allow(clippy::too_many_arguments)]
fn sweep(
    engines: &Engines,
    workload: &Workload,
    bounds: &Aabb,
    cfg: &BenchConfig,
    param: SweepParam,
    values: &[f64],
    threads: usize,
    baseline: Option<f64>,
) -> Vec<SweepPoint> {
    let total = workload.total_rays().max(1) as f64;
    let eng = sweep_engines(engines);
    let params: Vec<ClusterParams> = values
        .iter()
        .map(|&v| {
            let mut p = cfg.cluster;
            match param {
                SweepParam::Angle => p.angle_deg = v as f32,
                SweepParam::Cells => p.cells = v.round().max(1.0) as u32,
            }
            p
        })
        .collect();
    let reps = cfg.reps.max(1);
    let mut ordered: Vec<Vec<OrderedStream>> = vec![Vec::new(); params.len()];
    let mut order_t = vec![Vec::new(); params.len()];
    let mut trace_t = vec![vec![Vec::new(); eng.len()]; params.len()];
    let mut gather_t = vec![vec![Vec::new(); eng.len()]; params.len()];
    for _rep in 0..reps {
        for (pi, p) in params.iter().enumerate() {
            let s = order_all(
                workload,
                BenchOrder::Clustered,
                p,
                bounds,
                cfg.seed,
                cfg.local_window,
                &mut ordered[pi],
            );
            order_t[pi].push(s);
            for (ei, &e) in eng.iter().enumerate() {
                let t = trace_all(engines, e, workload, &ordered[pi]);
                trace_t[pi][ei].push(t.trace_s);
                gather_t[pi][ei].push(t.gather_s);
            }
        }
    }
    params
        .iter()
        .enumerate()
        .map(|(pi, p)| {
            let streams = &ordered[pi];
            let clusters: usize = streams.iter().map(|s| s.order.clusters().len()).sum();
            let (osort, _, _) = median_min_max(&order_t[pi]);
            let mut omed = osort;
            let results = eng
                .iter()
                .enumerate()
                .map(|(ei, &e)| {
                    let (tmed, tmin, tmax) = median_min_max(&trace_t[pi][ei]);
                    let omed_e = osort + median_min_max(&gather_t[pi][ei]).0;
                    omed = omed.max(omed_e);
                    let mut r = ComboResult::new(
                        e,
                        BenchOrder::Clustered,
                        threads,
                        total,
                        tmed,
                        tmin,
                        tmax,
                        omed_e,
                        clusters,
                        None,
                    );
                    r.set_baseline(baseline);
                    SweepResult::from(&r)
                })
                .collect();
            SweepPoint {
                param: param.as_str().to_string(),
                value: values[pi],
                angle_deg: p.angle_deg as f64,
                cells: p.origin_cells_for(
                    workload
                        .streams
                        .iter()
                        .map(|s| s.rays.len())
                        .max()
                        .unwrap_or(0),
                ),
                clusters,
                mean_cluster: total / clusters.max(1) as f64,
                order_ns_per_ray: omed / total * 1e9,
                results,
            }
        })
        .collect()
}
