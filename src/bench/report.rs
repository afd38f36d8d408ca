//! The benchmark's results: a serde model (the `--json` report; fields are an interface: added, never renamed)
//! and the terminal table.

use super::engines::Engine;
use super::orderings::BenchOrder;
use crate::backend::TraversalStats;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One stored stream of the workload.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StreamInfo {
    /// `bounce1`, `shadow1`, `bounce2`, `shadow2`.
    pub name: String,
    /// `closest` or `shadow`.
    pub kind: String,
    /// Rays in the stream.
    pub rays: usize,
}

/// One (backend, mode, order, threads) row.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct ComboResult {
    /// `embree` or `bvh`.
    pub backend: String,
    /// `generation`, `random` or `clustered`.
    pub order: String,
    /// `single`, `incoherent-stream`, `coherent-stream`, `packet8` (Embree) or `single`,
    /// `cluster` (BVH).
    pub mode: String,
    /// Worker threads.
    pub threads: usize,
    /// Tracing throughput, median over reps (million rays per second).
    pub mrays_per_s: f64,
    /// Slowest rep's throughput.
    pub mrays_per_s_min: f64,
    /// Fastest rep's throughput.
    pub mrays_per_s_max: f64,
    /// Ordering cost (keys + radix sort + building the ordered records), median, ns per ray.
    pub order_ns_per_ray: f64,
    /// Throughput counting ordering and tracing (medians).
    pub mrays_per_s_incl_order: f64,
    /// `mrays_per_s_incl_order` / Embree `single` random-order `mrays_per_s` (same threads).
    pub ratio_vs_embree_random: f64,
    /// `mrays_per_s` / Embree `single` random-order `mrays_per_s` (tracing alone).
    pub ratio_trace_only: f64,
    /// Ordering time / tracing time.
    pub order_share: f64,
    /// Clusters (work units) over all streams.
    pub clusters: usize,
    /// Node visits per ray (BVH counting run; a node tested for N rays counts N).
    pub nodes_per_ray: Option<f64>,
    /// Node loads per ray (a node loaded once for a whole cluster counts once).
    pub node_fetches_per_ray: Option<f64>,
    /// Ray/triangle tests per ray.
    pub tris_per_ray: Option<f64>,
    /// Instructions per ray while tracing (hardware counters; absent where unavailable).
    #[serde(default)]
    pub instructions_per_ray: Option<f64>,
    /// Cache references per ray (the kernel's generic event: last-level accesses on x86).
    #[serde(default)]
    pub cache_references_per_ray: Option<f64>,
    /// Cache misses per ray (generic event: last-level misses on x86).
    #[serde(default)]
    pub cache_misses_per_ray: Option<f64>,
    /// Last-level cache read misses per ray.
    #[serde(default)]
    pub llc_read_misses_per_ray: Option<f64>,
    /// Ray classes over all streams (BVH `entry` mode only).
    #[serde(default)]
    pub classes: Option<usize>,
    /// Mean entry subtrees cached per class (BVH `entry` mode only).
    #[serde(default)]
    pub entries_per_class: Option<f64>,
}

impl ComboResult {
    /// A row from median/min/max trace seconds and the median ordering seconds over `rays`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        engine: Engine,
        order: BenchOrder,
        threads: usize,
        rays: f64,
        trace_s: f64,
        trace_min_s: f64,
        trace_max_s: f64,
        order_s: f64,
        clusters: usize,
        stats: Option<TraversalStats>,
    ) -> ComboResult {
        let m = |s: f64| if s > 0.0 { rays / s / 1e6 } else { 0.0 };
        let per_ray = |x: u64, st: &TraversalStats| x as f64 / st.rays.max(1) as f64;
        ComboResult {
            backend: engine.backend().as_str().to_string(),
            order: order.as_str().to_string(),
            mode: engine.mode().to_string(),
            threads,
            mrays_per_s: m(trace_s),
            mrays_per_s_min: m(trace_max_s),
            mrays_per_s_max: m(trace_min_s),
            order_ns_per_ray: order_s / rays * 1e9,
            mrays_per_s_incl_order: m(trace_s + order_s),
            ratio_vs_embree_random: 0.0,
            ratio_trace_only: 0.0,
            order_share: if trace_s > 0.0 {
                order_s / trace_s
            } else {
                0.0
            },
            clusters,
            nodes_per_ray: stats.as_ref().map(|s| per_ray(s.nodes_visited, s)),
            node_fetches_per_ray: stats.as_ref().map(|s| per_ray(s.node_fetches, s)),
            tris_per_ray: stats.as_ref().map(|s| per_ray(s.triangles_tested, s)),
            instructions_per_ray: None,
            cache_references_per_ray: None,
            cache_misses_per_ray: None,
            llc_read_misses_per_ray: None,
            classes: None,
            entries_per_class: None,
        }
    }

    /// Sets the hardware counts per ray from totals (in [`super::counters::ROW_EVENTS`] order)
    /// over `rays` traced rays.
    pub fn set_counters(&mut self, totals: &[u64], rays: f64) {
        let per = |i: usize| totals.get(i).map(|&x| x as f64 / rays.max(1.0));
        self.instructions_per_ray = per(0);
        self.cache_references_per_ray = per(1);
        self.cache_misses_per_ray = per(2);
        self.llc_read_misses_per_ray = per(3);
    }

    /// True for the reference row: Embree `rtcIntersect1` loop in random order.
    pub fn is_baseline(&self) -> bool {
        self.backend == "embree" && self.mode == "single" && self.order == "random"
    }

    /// Sets the two ratios from the baseline's tracing throughput (0 when missing).
    pub fn set_baseline(&mut self, base_mrays: Option<f64>) {
        match base_mrays {
            Some(b) if b > 0.0 => {
                self.ratio_vs_embree_random = self.mrays_per_s_incl_order / b;
                self.ratio_trace_only = self.mrays_per_s / b;
            }
            _ => {
                self.ratio_vs_embree_random = 0.0;
                self.ratio_trace_only = 0.0;
            }
        }
    }
}

/// One engine at one sweep value.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SweepResult {
    /// `embree` or `bvh`.
    pub backend: String,
    /// Tracing mode.
    pub mode: String,
    /// Tracing throughput, median.
    pub mrays_per_s: f64,
    /// Throughput including ordering.
    pub mrays_per_s_incl_order: f64,
    /// As in [`ComboResult::ratio_vs_embree_random`] (baseline from the main table).
    pub ratio_vs_embree_random: f64,
}

impl From<&ComboResult> for SweepResult {
    fn from(r: &ComboResult) -> SweepResult {
        SweepResult {
            backend: r.backend.clone(),
            mode: r.mode.clone(),
            mrays_per_s: r.mrays_per_s,
            mrays_per_s_incl_order: r.mrays_per_s_incl_order,
            ratio_vs_embree_random: r.ratio_vs_embree_random,
        }
    }
}

/// One value of a sweep (clustered order).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SweepPoint {
    /// `angle` or `cells`.
    pub param: String,
    /// The swept value.
    pub value: f64,
    /// Epsilon in force, degrees.
    pub angle_deg: f64,
    /// Origin cells per axis in force (for the largest stream when derived).
    pub cells: u32,
    /// Clusters over all streams.
    pub clusters: usize,
    /// Mean rays per cluster.
    pub mean_cluster: f64,
    /// Ordering cost, ns per ray.
    pub order_ns_per_ray: f64,
    /// One entry per engine.
    pub results: Vec<SweepResult>,
}

/// A clustered order's shape as reported.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct ClusterShape {
    /// Epsilon, degrees.
    pub angle: f64,
    /// Origin cells per axis (0 = derived from the stream size).
    pub cells: u32,
    /// Largest cluster.
    pub max_cluster: u32,
}

/// The whole report (`clustray bench --json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct BenchReport {
    /// Scene path as given.
    pub scene: String,
    /// Triangles in the scene.
    pub triangles: usize,
    /// Stored secondary rays traced per combination.
    pub rays: usize,
    /// Camera rays traced to build the workload.
    pub camera_rays: usize,
    /// Whether shadow rays aim at emitters (else at a fixed sun direction).
    pub emitter_shadows: bool,
    /// The streams.
    pub streams: Vec<StreamInfo>,
    /// Timed repetitions per combination.
    pub reps: usize,
    /// Epsilon of the clustered order, degrees.
    pub cluster_angle: f64,
    /// Origin cells per axis (0 = derived from the stream size).
    pub cluster_cells: u32,
    /// Largest cluster.
    pub max_cluster: u32,
    /// The BVH backend's clustered-order shape (the fields above are Embree's); absent in
    /// reports written before per-backend shapes.
    #[serde(default)]
    pub bvh_cluster: Option<ClusterShape>,
    /// Seconds to load the scene.
    pub load_s: f64,
    /// Seconds to build the Embree scene.
    pub embree_build_s: f64,
    /// The Embree version traced with (`"3.13.5"`, `"4.3.3"`): which modes exist and what
    /// `auto` picks depend on it. Absent in reports written before Embree 4 support.
    #[serde(default)]
    pub embree_version: Option<String>,
    /// Seconds to build the BVH (absent when not built).
    pub bvh_build_s: Option<f64>,
    /// BVH bytes per triangle (nodes + triangle records).
    pub bvh_bytes_per_triangle: Option<f64>,
    /// The instruction set of the BVH's kernels (`avx512`, `avx2`, `baseline`); absent in
    /// reports written before the runtime dispatch.
    #[serde(default)]
    pub bvh_isa: Option<String>,
    /// The kernel's transparent-huge-page policy while the benchmark ran
    /// ([`crate::huge_page_policy`]: `always`, `madvise`, `never`); with `never` the BVH's
    /// arrays sit on 4 KiB pages. Absent where unknown and in reports written before it.
    #[serde(default)]
    pub huge_pages: Option<String>,
    /// Seconds to build the workload.
    pub workload_s: f64,
    /// Git commit of the build, when known (`CLUSTRAY_COMMIT` at build time or `git`).
    pub commit: Option<String>,
    /// The main table.
    pub results: Vec<ComboResult>,
    /// Sweep points.
    pub sweeps: Vec<SweepPoint>,
    /// Under mpirun: each rank's own rows (`results` then holds the aggregate); empty, and
    /// left out of the JSON, in one process.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ranks: Vec<RankResults>,
    /// The ray file benchmarked (`--rays-file`), when the rays were not made from the scene.
    #[serde(default)]
    pub rays_file: Option<String>,
    /// What the workload made from the scene is (`--workload`): `paths` (camera paths' bounce
    /// and shadow rays) or `photons` (a photon pass's rays, streams `photonN`); absent with a
    /// ray file and in reports written before photon workloads.
    #[serde(default)]
    pub workload: Option<String>,
    /// The orderings of the main table, in report order.
    #[serde(default)]
    pub orderings: Vec<String>,
    /// Rays per window of the `local-sort` ordering.
    #[serde(default)]
    pub local_window: Option<usize>,
    /// What the hardware counters counted, or why there are none ("not available on this
    /// machine (perf_event_open: ...)").
    #[serde(default)]
    pub hw_counters: Option<String>,
}

/// One rank's rows of a benchmark shared between the ranks of an MPI job.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RankResults {
    /// The rank.
    pub rank: usize,
    /// Stored rays in its share of the streams.
    pub rays: usize,
    /// Its rows, in the order of [`BenchReport::results`].
    pub results: Vec<ComboResult>,
}

impl BenchReport {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Parses a report written by [`BenchReport::to_json`].
    pub fn from_json(text: &str) -> crate::Result<BenchReport> {
        serde_json::from_str(text).map_err(|e| crate::Error::Json {
            what: "clustray bench report",
            message: e.to_string(),
        })
    }

    /// The readable terminal table.
    pub fn table(&self) -> String {
        let cells = |c: u32| {
            if c == 0 {
                "auto".to_string()
            } else {
                c.to_string()
            }
        };
        let mut s = String::new();
        let _ = writeln!(
            s,
            "scene {} ({} triangles): {} rays ({}), {} reps, epsilon {} deg, cells {}, max {}{}",
            self.scene,
            self.triangles,
            self.rays,
            self.streams
                .iter()
                .map(|x| format!("{} {}", x.name, x.rays))
                .collect::<Vec<_>>()
                .join(", "),
            self.reps,
            self.cluster_angle,
            cells(self.cluster_cells),
            self.max_cluster,
            match self.bvh_cluster {
                Some(b) => format!(
                    " (bvh: epsilon {} deg, cells {}, max {})",
                    b.angle,
                    cells(b.cells),
                    b.max_cluster
                ),
                None => String::new(),
            }
        );
        let _ = writeln!(
            s,
            "build: embree {:.2} s{}{}; workload {:.2} s; {}",
            self.embree_build_s,
            self.embree_version
                .as_deref()
                .map(|v| format!(" (Embree {v})"))
                .unwrap_or_default(),
            self.bvh_build_s
                .map(|b| format!(
                    ", bvh {:.2} s ({:.1} B/tri, {})",
                    b,
                    self.bvh_bytes_per_triangle.unwrap_or(0.0),
                    self.bvh_isa.as_deref().unwrap_or("isa unknown")
                ))
                .unwrap_or_default(),
            self.workload_s,
            if self.emitter_shadows {
                "shadow rays to emitters"
            } else if self.workload.as_deref() == Some("photons") {
                "no shadow rays (photon workload)"
            } else {
                "shadow rays to the sun direction"
            }
        );
        if let Some(f) = &self.rays_file {
            let _ = writeln!(s, "rays from {f}");
        }
        if self.workload.as_deref() == Some("photons") {
            let _ = writeln!(
                s,
                "workload: photons (the rays of a render's first photon pass, by depth)"
            );
        }
        if let Some(h) = &self.hw_counters {
            let _ = writeln!(s, "hardware counters: {h}");
        }
        if let Some(p) = &self.huge_pages {
            let why = match p.as_str() {
                "never" => ": the BVH's arrays stay on 4 KiB pages (slower on big scenes)",
                _ => "",
            };
            let _ = writeln!(s, "transparent huge pages: {p}{why}");
        }
        let hw = self
            .results
            .iter()
            .any(|r| r.instructions_per_ray.is_some());
        let _ = writeln!(
            s,
            "{:<7} {:<18} {:<13} {:>3} {:>8} {:>17} {:>8} {:>8} {:>6} {:>6} {:>7} {:>7} {:>6}{}",
            "backend",
            "mode",
            "order",
            "thr",
            "Mrays/s",
            "(min-max)",
            "ord ns",
            "incl ord",
            "ratio",
            "ord %",
            "nodes",
            "fetches",
            "tris",
            if hw {
                format!(" {:>8} {:>9} {:>9}", "instr", "cache-ref", "LLC-miss")
            } else {
                String::new()
            }
        );
        let opt = |x: Option<f64>| x.map(|v| format!("{v:.1}")).unwrap_or_else(|| "-".into());
        for r in &self.results {
            let _ = writeln!(
                s,
                "{:<7} {:<18} {:<13} {:>3} {:>8.2} {:>17} {:>8.1} {:>8.2} {:>6.2} {:>6.1} {:>7} {:>7} {:>6}{}",
                r.backend,
                r.mode,
                r.order,
                r.threads,
                r.mrays_per_s,
                format!("({:.2}-{:.2})", r.mrays_per_s_min, r.mrays_per_s_max),
                r.order_ns_per_ray,
                r.mrays_per_s_incl_order,
                r.ratio_vs_embree_random,
                r.order_share * 100.0,
                opt(r.nodes_per_ray),
                opt(r.node_fetches_per_ray),
                opt(r.tris_per_ray),
                if hw {
                    format!(
                        " {:>8} {:>9} {:>9}",
                        opt(r.instructions_per_ray),
                        opt(r.cache_references_per_ray),
                        opt(r.llc_read_misses_per_ray)
                    )
                } else {
                    String::new()
                }
            );
        }
        if !self.ranks.is_empty() {
            let _ = writeln!(
                s,
                "\n{} ranks; the rows above are aggregates (all rays / the slowest rank's time); per rank, Mrays/s (incl. ordering):",
                self.ranks.len()
            );
            for (i, r) in self.results.iter().enumerate() {
                let per: Vec<String> = self
                    .ranks
                    .iter()
                    .map(|k| {
                        k.results.get(i).map_or("-".into(), |c| {
                            format!("{:.2} ({:.2})", c.mrays_per_s, c.mrays_per_s_incl_order)
                        })
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    "{:<7} {:<18} {:<10} {:>3}  {}",
                    r.backend,
                    r.mode,
                    r.order,
                    r.threads,
                    per.join("  ")
                );
            }
        }
        let mut last = String::new();
        for p in &self.sweeps {
            if p.param != last {
                let _ = writeln!(
                    s,
                    "\nsweep {}: value  clusters  mean size  ord ns/ray  | ratio vs embree random (incl. order) per engine",
                    p.param
                );
                last = p.param.clone();
            }
            let _ = writeln!(
                s,
                "  {:>12} {:>9} {:>10.1} {:>11.1}  | {}",
                p.value,
                p.clusters,
                p.mean_cluster,
                p.order_ns_per_ray,
                p.results
                    .iter()
                    .map(|r| format!(
                        "{}/{} {:.2} Mrays/s x{:.2}",
                        r.backend, r.mode, r.mrays_per_s, r.ratio_vs_embree_random
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        s
    }
}
