//! `clustray bench` on several ranks: every rank loads the scene from the shared path and
//! builds the same stored streams (same scene, size and seed), then traces its share of each
//! stream, a contiguous run of it (a band of camera pixels, as tiles are for rendering), with
//! the usual combinations, repetitions and medians. The ranks start together (the set-up
//! agreement is a collective) and run the same sequence of combinations on equal shares; rank 0
//! gathers the reports and prints each rank's rows and the aggregate: all rays over the slowest
//! rank's time, the throughput of the job.

use super::{agree, print_error, rank, ranks, reported, world, AGREED};
use crate::cli::bench::BenchArgs;
use crate::cli::CliError;
use clustray::bench::{BenchReport, ComboResult, RankResults, Workload};
use mpi::traits::*;
use std::sync::atomic::Ordering;

const TAG_REPORT: i32 = 10;

/// Flags that run something other than the stored-stream benchmark are refused under mpirun.
pub fn check_args(a: &BenchArgs) -> Result<(), CliError> {
    let refuse = |flag: &str| {
        Err(CliError::usage(format!(
            "{flag} runs in one process; under mpirun, `clustray bench` shares the stored streams (and `clustray render` a frame)"
        )))
    };
    if a.render {
        return refuse("--render");
    }
    if !a.sweep.is_empty() {
        return refuse("--sweep");
    }
    if !a.ladder.is_empty() {
        return refuse("--ladder");
    }
    Ok(())
}

/// This rank's share of every stream (collective: makes the set-up agreement first).
pub fn share(mut w: Workload) -> Result<Workload, CliError> {
    agree(Ok(()))?;
    let (r, n) = (rank() as usize, ranks() as usize);
    for s in &mut w.streams {
        let len = s.rays.len();
        let (a, b) = (len * r / n, len * (r + 1) / n);
        s.rays = s.rays.drain(a..b).collect();
        for (i, ray) in s.rays.iter_mut().enumerate() {
            ray.id = i as u32;
        }
    }
    Ok(w)
}

/// Gathers every rank's report (or failure) on rank 0, which gets the aggregate (with each
/// rank's rows in `ranks`); the other ranks get `None`. Collective once the set-up agreement
/// was made: a rank that failed after it sends its error instead, and rank 0 reports it.
pub fn gather(own: Result<BenchReport, CliError>) -> Result<Option<BenchReport>, CliError> {
    if !AGREED.load(Ordering::SeqCst) {
        // Failed before the agreement: `settle` makes it.
        return own.map(Some);
    }
    if let Err(e) = &own {
        if e.message.is_empty() {
            return Err(reported(e.status)); // the agreement failed, on every rank
        }
    }
    let world = world();
    let root = world.process_at_rank(0);
    if rank() != 0 {
        let (msg, status) = match &own {
            Ok(r) => (format!("ok {}", r.to_json()), 0),
            Err(e) => (format!("error {} {}", e.status, e.message), e.status),
        };
        root.send_with_tag(msg.as_bytes(), TAG_REPORT);
        return if status == 0 {
            Ok(None)
        } else {
            Err(reported(status))
        };
    }
    let mut reports = Vec::new();
    let mut failure: Option<CliError> = None;
    match own {
        Ok(r) => reports.push(r),
        Err(e) => {
            print_error(&e);
            failure = Some(reported(e.status));
        }
    }
    for r in 1..ranks() {
        let (bytes, _) = world
            .process_at_rank(r)
            .receive_vec_with_tag::<u8>(TAG_REPORT);
        let text = String::from_utf8_lossy(&bytes);
        let parsed = match text.split_once(' ') {
            Some(("ok", json)) => BenchReport::from_json(json)
                .map_err(|e| CliError::failed(format!("rank {r}: its report: {e}"))),
            Some(("error", rest)) => {
                let (status, message) = rest.split_once(' ').unwrap_or((rest, ""));
                Err(CliError {
                    status: status.parse().unwrap_or(1),
                    message: format!("rank {r}: {message}"),
                })
            }
            _ => Err(CliError::failed(format!("rank {r}: a malformed report"))),
        };
        match parsed {
            Ok(rep) => reports.push(rep),
            Err(e) if failure.is_none() => {
                eprintln!("clustray: error: {}", e.message);
                failure = Some(reported(e.status));
            }
            Err(_) => {}
        }
    }
    if let Some(f) = failure {
        return Err(f);
    }
    aggregate(reports).map(Some).map_err(CliError::failed)
}

/// The job's report from the ranks' reports (rank order): each row's throughput is all rays
/// over the slowest rank's time; per-ray costs are averaged over the rays.
fn aggregate(reports: Vec<BenchReport>) -> Result<BenchReport, String> {
    let first = reports.first().ok_or("no reports")?;
    let rows = first.results.len();
    for (k, r) in reports.iter().enumerate() {
        let same = r.results.len() == rows
            && r.results.iter().zip(&first.results).all(|(a, b)| {
                (&a.backend, &a.order, &a.mode, a.threads)
                    == (&b.backend, &b.order, &b.mode, b.threads)
            });
        if !same {
            return Err(format!("rank {k} ran other combinations than rank 0"));
        }
    }
    let total: f64 = reports.iter().map(|r| r.rays as f64).sum();
    // Seconds rank k took for `rays` at `mrays` Mrays/s.
    let secs = |rays: usize, mrays: f64| {
        if mrays > 0.0 {
            rays as f64 / (mrays * 1e6)
        } else {
            0.0
        }
    };
    let slowest = |f: &dyn Fn(&ComboResult) -> f64, i: usize| {
        reports
            .iter()
            .map(|r| secs(r.rays, f(&r.results[i])))
            .fold(0.0f64, f64::max)
    };
    let mrays = |s: f64| if s > 0.0 { total / s / 1e6 } else { 0.0 };
    let weighted = |f: &dyn Fn(&ComboResult) -> f64, i: usize| {
        reports
            .iter()
            .map(|r| f(&r.results[i]) * r.rays as f64)
            .sum::<f64>()
            / total.max(1.0)
    };
    let weighted_opt = |f: &dyn Fn(&ComboResult) -> Option<f64>, i: usize| {
        let all: Option<Vec<f64>> = reports.iter().map(|r| f(&r.results[i])).collect();
        all.map(|v| {
            v.iter()
                .zip(&reports)
                .map(|(x, r)| x * r.rays as f64)
                .sum::<f64>()
                / total.max(1.0)
        })
    };
    let mut out = first.clone();
    out.rays = total as usize;
    out.camera_rays = reports.iter().map(|r| r.camera_rays).max().unwrap_or(0);
    for s in &mut out.streams {
        s.rays = reports
            .iter()
            .filter_map(|r| r.streams.iter().find(|x| x.name == s.name))
            .map(|x| x.rays)
            .sum();
    }
    for (i, row) in out.results.iter_mut().enumerate() {
        let trace = slowest(&|c| c.mrays_per_s, i);
        row.mrays_per_s = mrays(trace);
        row.mrays_per_s_min = mrays(slowest(&|c| c.mrays_per_s_min, i));
        row.mrays_per_s_max = mrays(slowest(&|c| c.mrays_per_s_max, i));
        let incl = slowest(&|c| c.mrays_per_s_incl_order, i);
        row.mrays_per_s_incl_order = mrays(incl);
        row.order_ns_per_ray = weighted(&|c| c.order_ns_per_ray, i);
        row.order_share = if trace > 0.0 {
            (incl - trace).max(0.0) / trace
        } else {
            0.0
        };
        row.clusters = reports.iter().map(|r| r.results[i].clusters).sum();
        row.nodes_per_ray = weighted_opt(&|c| c.nodes_per_ray, i);
        row.node_fetches_per_ray = weighted_opt(&|c| c.node_fetches_per_ray, i);
        row.tris_per_ray = weighted_opt(&|c| c.tris_per_ray, i);
        row.instructions_per_ray = weighted_opt(&|c| c.instructions_per_ray, i);
        row.cache_references_per_ray = weighted_opt(&|c| c.cache_references_per_ray, i);
        row.cache_misses_per_ray = weighted_opt(&|c| c.cache_misses_per_ray, i);
        row.llc_read_misses_per_ray = weighted_opt(&|c| c.llc_read_misses_per_ray, i);
        let classes: Option<Vec<usize>> = reports.iter().map(|r| r.results[i].classes).collect();
        row.classes = classes.map(|v| v.iter().sum());
        row.entries_per_class = weighted_opt(&|c| c.entries_per_class, i);
    }
    // Ratios against the aggregate baseline row of the same thread count.
    let rows_now = out.results.clone();
    for row in &mut out.results {
        let base = rows_now
            .iter()
            .find(|b| b.is_baseline() && b.threads == row.threads)
            .map(|b| b.mrays_per_s);
        row.set_baseline(base);
    }
    out.ranks = reports
        .into_iter()
        .enumerate()
        .map(|(rank, r)| RankResults {
            rank,
            rays: r.rays,
            results: r.results,
        })
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(mode: &str, order: &str, mrays: f64) -> ComboResult {
        ComboResult {
            backend: "embree".into(),
            order: order.into(),
            mode: mode.into(),
            threads: 1,
            mrays_per_s: mrays,
            mrays_per_s_min: mrays / 2.0,
            mrays_per_s_max: mrays * 2.0,
            order_ns_per_ray: 10.0,
            mrays_per_s_incl_order: mrays / 2.0,
            ratio_vs_embree_random: 0.0,
            ratio_trace_only: 0.0,
            order_share: 1.0,
            clusters: 5,
            ..ComboResult::default()
        }
    }

    #[test]
    fn aggregate_is_all_rays_over_the_slowest_rank() {
        let rep = |rays: usize, m: f64| BenchReport {
            rays,
            results: vec![
                row("single", "random", m),
                row("single", "clustered", 2.0 * m),
            ],
            ..BenchReport::default()
        };
        // Rank 0: 1M rays at 2 Mrays/s (0.5 s); rank 1: 1M rays at 1 Mrays/s (1 s).
        let agg = aggregate(vec![rep(1_000_000, 2.0), rep(1_000_000, 1.0)]).expect("agg");
        assert_eq!(agg.rays, 2_000_000);
        assert!((agg.results[0].mrays_per_s - 2.0).abs() < 1e-9);
        assert!((agg.results[1].mrays_per_s - 4.0).abs() < 1e-9);
        // Slowest rank with its slowest rep: 1M rays at 0.5 Mrays/s = 2 s -> 1 Mrays/s.
        assert!((agg.results[0].mrays_per_s_min - 1.0).abs() < 1e-9);
        assert_eq!(agg.results[0].clusters, 10);
        assert!((agg.results[1].ratio_trace_only - 2.0).abs() < 1e-9);
        assert_eq!(agg.ranks.len(), 2);
        assert!((agg.ranks[1].results[0].mrays_per_s - 1.0).abs() < 1e-9);
        // Ranks that ran different combinations cannot be added up.
        let mut other = rep(10, 1.0);
        other.results.pop();
        assert!(aggregate(vec![rep(10, 1.0), other]).is_err());
    }
}
