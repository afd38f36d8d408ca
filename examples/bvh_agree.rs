//! BVH agreement with Embree on a million rays, and the BVH performance measurements.
//!
//! ```text
//! cargo run --release --example bvh_agree -- agree     # ~1M rays over 4 scenes vs Embree
//! cargo run --release --example bvh_agree -- perf [N] [SCENE] [--no-threads]
//!     # build numbers, then Mrays/s on N bounce rays, Embree and BVH runs interleaved;
//!     # BVH_FALLBACK=k sets the cluster traversal's single-ray fallback threshold;
//!     # PERF_LOOP=embree|single|cluster|single-hot|embree-hot runs one variant ten times
//!     # (for a profiler; `-hot` traces the first 256 rays over and over, so the nodes and
//!     # triangles they touch stay in cache: compute cost without memory stalls)
//! ```
//! Scenes are unzipped from `../shared/scenes` into `target/bvh-scenes`. The generated scene
//! is the conference room with five bunnies in it (about 1.05M triangles).

#[path = "../tests/bvh_util/cluster_key.rs"]
mod cluster_key;

use clustray::backend::bvh::{BvhBackend, BvhMode};
use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
use clustray::backend::{Backend, StreamKind};
use clustray::bvh::{Bvh, Counters, WalkParams};
use clustray::embree::{BuildQuality, Device};
use clustray::ray::{Ray, RayHit};
use clustray::scene::{load_obj, Aabb, LoadOptions, Mesh};
use glam::Vec3;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let x = (((self.0 >> 18) ^ self.0) >> 27) as u32;
        x.rotate_right((self.0 >> 59) as u32)
    }
    fn f(&mut self) -> f32 {
        (self.next() >> 8) as f32 / (1u32 << 24) as f32
    }
    fn r(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f()
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.r(-1., 1.), self.r(-1., 1.), self.r(-1., 1.));
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
    fn cosine(&mut self, n: Vec3) -> Vec3 {
        let (t, b) = n.any_orthonormal_pair();
        let r = self.f().sqrt();
        let phi = std::f32::consts::TAU * self.f();
        let z = (1.0 - r * r).max(0.0).sqrt();
        (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
    }
}

fn scene(zip: &str, obj: &str) -> Mesh {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root
        .join("target/bvh-scenes")
        .join(zip.trim_end_matches(".zip"));
    let path: PathBuf = dir.join(obj);
    if !path.exists() {
        std::fs::create_dir_all(&dir).expect("mkdir");
        let st = Command::new("unzip")
            .args(["-o", "-q"])
            .arg(root.join("../shared/scenes").join(zip))
            .arg("-d")
            .arg(&dir)
            .status()
            .expect("running unzip");
        assert!(st.success(), "unzip {zip}");
    }
    load_obj(&path, &LoadOptions::default()).expect("load").mesh
}

fn append(dst: &mut Mesh, src: &Mesh, f: impl Fn(Vec3) -> Vec3) {
    let base = dst.positions.len() as u32;
    dst.positions
        .extend(src.positions.iter().map(|&p| f(Vec3::from(p)).to_array()));
    dst.indices.extend(
        src.indices
            .iter()
            .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
    );
    dst.material_ids.extend(src.material_ids.iter().copied());
}

/// The conference room with five bunnies standing in it.
fn million(conf: &Mesh, bunny: &Mesh) -> Mesh {
    let mut m = Mesh::default();
    append(&mut m, conf, |p| p);
    let cb = conf.bounds();
    let bb = bunny.bounds();
    let s = 0.25 * cb.extent().y / bb.extent().y;
    for k in 0..5 {
        let x = cb.min.x + cb.extent().x * (0.15 + 0.175 * k as f32);
        let off = Vec3::new(x, cb.min.y + 0.3 * cb.extent().y, cb.center().z);
        append(&mut m, bunny, |p| {
            (p - bb.center()) * s * (1.0 + 0.1 * k as f32) + off
        });
    }
    m
}

/// Camera rays from `eye` in random directions; each hit spawns a cosine-distributed bounce.
fn bounce_rays(bvh: &Bvh, mesh: &Mesh, eye: Vec3, n: usize, seed: u64) -> Vec<RayHit> {
    let mut rng = Rng(seed);
    let eps = 1e-5 * mesh.bounds().extent().length();
    let mut out = Vec::with_capacity(n);
    let mut tries = 0;
    while out.len() < n && tries < 50 * n {
        tries += 1;
        let d = rng.unit();
        let mut rh = RayHit::new(Ray::new(eye, d, 0.0, f32::INFINITY, 0));
        bvh.intersect1(&mut rh);
        if !rh.is_hit() {
            continue;
        }
        let Some(mut ng) = rh.hit.ng().try_normalize() else {
            continue;
        };
        if ng.dot(d) > 0.0 {
            ng = -ng;
        }
        let p = eye + d * rh.ray.tfar + ng * eps;
        let id = out.len() as u32;
        out.push(RayHit::new(Ray::new(
            p,
            rng.cosine(ng),
            0.0,
            f32::INFINITY,
            id,
        )));
    }
    out
}

fn random_rays(mesh: &Mesh, n: usize, seed: u64) -> Vec<RayHit> {
    let mut rng = Rng(seed);
    let b = mesh.bounds();
    (0..n)
        .map(|i| {
            let o = Vec3::new(
                rng.r(b.min.x, b.max.x),
                rng.r(b.min.y, b.max.y),
                rng.r(b.min.z, b.max.z),
            );
            RayHit::new(Ray::new(o, rng.unit(), 0.0, f32::INFINITY, i as u32))
        })
        .collect()
}

fn shuffle(r: &mut [RayHit], seed: u64) {
    let mut rng = Rng(seed);
    for i in (1..r.len()).rev() {
        let j = (rng.next() as usize) % (i + 1);
        r.swap(i, j);
    }
}

/// Cluster key: cube-map direction cell (`dcells`² per face), then Morton code of the origin
/// on a 2^`obits` grid over the bounds (the BVH tests' key, of the direction as it is).
fn key(rh: &RayHit, b: &Aabb, dcells: u32, obits: u32) -> u64 {
    cluster_key::cluster_key(rh.ray.dir(), rh.ray.org(), b, dcells, obits)
}

/// Sorts by key and returns cluster boundaries: runs of equal direction cell, cut where the
/// origin cell changes once the cluster holds at least `min` rays, and at `max` rays.
fn clusters(
    r: &mut [RayHit],
    b: &Aabb,
    dcells: u32,
    obits: u32,
    min: usize,
    max: usize,
) -> Vec<(usize, usize)> {
    r.par_sort_by_cached_key(|x| key(x, b, dcells, obits));
    let keys: Vec<u64> = r.iter().map(|x| key(x, b, dcells, obits)).collect();
    let dir = |k: u64| k >> (3 * obits);
    let mut out = Vec::new();
    let mut s = 0;
    for i in 1..=r.len() {
        let cut = i == r.len()
            || i - s >= max
            || dir(keys[i]) != dir(keys[s])
            || (i - s >= min && keys[i] != keys[i - 1]);
        if cut {
            out.push((s, i));
            s = i;
        }
    }
    out
}

fn agree() {
    let dev = Device::new().expect("embree");
    let conf = scene("conference.zip", "conference.obj");
    let bunny = scene("bunny.zip", "bunny.obj");
    let scenes = vec![
        (
            "cornell",
            scene("CornellBox.zip", "CornellBox-Original.obj"),
        ),
        ("bunny", bunny.clone()),
        ("conference", conf.clone()),
        ("generated-1M", million(&conf, &bunny)),
    ];
    let mut total = 0;
    for (name, m) in &scenes {
        let emb = EmbreeBackend::new(&dev, m, EmbreeMode::Single).expect("embree scene");
        let bvh = BvhBackend::new(m, BvhMode::Cluster);
        let mut rays = random_rays(m, 150_000, 1);
        let eye = m.bounds().center();
        rays.extend(bounce_rays(bvh.bvh(), m, eye, 100_000, 2));
        let mut a = rays.clone();
        let mut b = rays.clone();
        a.par_chunks_mut(1024)
            .for_each(|c| emb.intersect(c, StreamKind::Unordered));
        b.par_chunks_mut(1024)
            .for_each(|c| bvh.intersect(c, StreamKind::Unordered));
        let bb = m.bounds();
        let scale = bb.min.abs().max(bb.max.abs()).max_element();
        let (mut hitmiss, mut ties, mut far, mut hits, mut maxrel) = (0, 0, 0, 0, 0f32);
        for (x, y) in a.iter().zip(&b) {
            if x.is_hit() != y.is_hit() {
                hitmiss += 1;
                continue;
            }
            if !x.is_hit() {
                continue;
            }
            hits += 1;
            let d = (x.ray.tfar - y.ray.tfar).abs();
            if d > 1e-4 * x.ray.tfar + 1e-6 * scale {
                far += 1;
            }
            maxrel = maxrel.max(d / x.ray.tfar);
            if x.hit.prim_id != y.hit.prim_id {
                ties += 1;
            }
        }
        total += rays.len();
        println!(
            "{name}: {} tris, {} rays, {hits} hits, hit/miss mismatches {hitmiss}, t outside tolerance {far}, other prim at same t (ties) {ties}, max rel dt {maxrel:.2e}",
            m.triangle_count(),
            rays.len()
        );
    }
    println!("total rays {total}");
}

fn mrays(n: usize, secs: f64) -> f64 {
    n as f64 / secs / 1e6
}

/// Timed repetitions per measurement.
const REPS: usize = 3;

fn median<const N: usize>(mut x: [f64; N]) -> f64 {
    x.sort_by(f64::total_cmp);
    x[N / 2]
}

fn time<F: FnMut()>(mut f: F) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64()
}

/// Times `f` `REPS` times for each of the closures, interleaved (one run of each per
/// repetition, after one warm-up round), and returns the medians: the ratios then compare
/// runs made under the same machine load.
fn interleaved<const K: usize>(fs: &mut [&mut dyn FnMut(); K]) -> [f64; K] {
    for f in fs.iter_mut() {
        f();
    }
    let mut t = [[0f64; K]; REPS];
    for row in t.iter_mut() {
        for (x, f) in row.iter_mut().zip(fs.iter_mut()) {
            *x = time(&mut **f);
        }
    }
    std::array::from_fn(|k| median(t.map(|row| row[k])))
}

/// Traces `r` (copied into `w` first) on `be`: in chunks of 4096 when `cl` is empty, else
/// cluster by cluster; on all threads when `par`.
fn trace(
    be: &dyn Backend,
    w: &mut [RayHit],
    r: &[RayHit],
    cl: &[(usize, usize)],
    kind: StreamKind,
    par: bool,
) {
    w.copy_from_slice(r);
    match (cl.is_empty(), par) {
        (true, false) => w.chunks_mut(4096).for_each(|c| be.intersect(c, kind)),
        (true, true) => w.par_chunks_mut(4096).for_each(|c| be.intersect(c, kind)),
        (false, false) => {
            for &(s, e) in cl {
                be.intersect(&mut w[s..e], kind);
            }
        }
        (false, true) => {
            // Cluster ranges are disjoint and ordered: split the slice along them.
            let mut parts = Vec::with_capacity(cl.len());
            let mut rest: &mut [RayHit] = w;
            let mut at = 0;
            for &(s, e) in cl {
                let (_, r1) = std::mem::take(&mut rest).split_at_mut(s - at);
                let (c, r2) = r1.split_at_mut(e - s);
                parts.push(c);
                rest = r2;
                at = e;
            }
            parts.into_par_iter().for_each(|c| be.intersect(c, kind));
        }
    }
}

/// Build numbers, then Mrays/s of Embree and the BVH on the scenes whose name contains
/// `only` (all if empty), one thread and (when `threads`) all threads, then counters.
fn perf(n: usize, only: &str, threads: bool) {
    // Cluster tuning from the environment, for experiments.
    let mut params = WalkParams::default();
    if let Some(f) = std::env::var("BVH_FALLBACK")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        params.fallback = f;
    }
    println!("cluster params {params:?}");
    let dev = Device::new().expect("embree");
    let conf = scene("conference.zip", "conference.obj");
    let bunny = scene("bunny.zip", "bunny.obj");
    let big = million(&conf, &bunny);
    for (name, m, inside) in [
        ("bunny", &bunny, false),
        ("conference", &conf, true),
        ("generated-1M", &big, true),
    ] {
        if !name.contains(only) {
            continue;
        }
        let _warm = Bvh::build(m); // first build warms the pool and the allocator
        let bvh = Bvh::build(m);
        let s = *bvh.stats();
        let t1 = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let st = t1.install(|| Bvh::build(m).stats().build_time);
        println!(
            "{name}: {} tris, build {:.1} ms ({} threads), {:.1} ms (1 thread), {} nodes, {} leaves, {:.1} node B/tri, {:.1} B/tri total, SAH {:.2}, depth {}",
            s.triangles,
            s.build_time.as_secs_f64() * 1e3,
            rayon::current_num_threads(),
            st.as_secs_f64() * 1e3,
            s.nodes,
            s.leaves,
            s.node_bytes_per_triangle,
            s.bytes_per_triangle,
            s.sah_cost,
            s.max_depth
        );
        let b = m.bounds();
        let eye = if inside {
            b.center()
        } else {
            b.center() + Vec3::new(0.0, 0.0, 1.5 * b.extent().length())
        };
        let mut rays = bounce_rays(&bvh, m, eye, n, 7);
        shuffle(&mut rays, 8);
        // EMBREE_QUALITY=medium: Embree without its spatial splits (a diagnostic of tree
        // quality; every reported number uses high, as the renderer does).
        let quality = match std::env::var("EMBREE_QUALITY").as_deref() {
            Ok("medium") => BuildQuality::Medium,
            Ok("low") => BuildQuality::Low,
            _ => BuildQuality::High,
        };
        println!("  embree build quality {quality:?}");
        let emb =
            EmbreeBackend::with_quality(&dev, m, EmbreeMode::Single, quality).expect("embree");
        let be_single = BvhBackend::from_bvh(bvh.clone(), BvhMode::Single);
        let be_cluster =
            BvhBackend::from_bvh(bvh.clone(), BvhMode::Cluster).with_walk_params(params);
        let mut sorted = rays.clone();
        // BVH_CLUSTER=dcells,obits,min,max overrides the cluster shape, for experiments.
        let shape: Vec<usize> = std::env::var("BVH_CLUSTER")
            .ok()
            .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
            .filter(|v: &Vec<usize>| v.len() == 4)
            .unwrap_or_else(|| vec![8, 5, 128, 1024]);
        let cl = clusters(
            &mut sorted,
            &b,
            shape[0] as u32,
            shape[1] as u32,
            shape[2],
            shape[3],
        );
        let avg = sorted.len() as f64 / cl.len() as f64;
        let nr = rays.len();
        let mut w = rays.clone();
        let un = StreamKind::Unordered;
        let t1 = |w: &mut Vec<RayHit>, be: &dyn Backend, r: &[RayHit], cl: &[(usize, usize)]| {
            let kind = if cl.is_empty() {
                un
            } else {
                StreamKind::Cluster
            };
            trace(be, w, r, cl, kind, false)
        };
        // PERF_LOOP=embree|single|cluster: run only that variant, repeatedly, for a profiler.
        if let Ok(v) = std::env::var("PERF_LOOP") {
            let t = Instant::now();
            for _ in 0..10 {
                match v.as_str() {
                    "embree" => t1(&mut w, &emb, &rays, &[]),
                    "single" => t1(&mut w, &be_single, &rays, &[]),
                    // The first 256 rays again and again: the data they touch stays cached.
                    "single-hot" | "embree-hot" => {
                        let be: &dyn Backend = if v == "embree-hot" { &emb } else { &be_single };
                        for _ in 0..nr / 256 {
                            t1(&mut w[..256].to_vec(), be, &rays[..256], &[]);
                        }
                    }
                    _ => t1(&mut w, &be_cluster, &sorted, &cl),
                }
            }
            println!(
                "  {v}: {:.2} Mrays/s",
                mrays(10 * nr, t.elapsed().as_secs_f64())
            );
            return;
        }
        let w = std::cell::RefCell::new(&mut w);
        let [e_rand, s_rand, e_sort, s_sort, c_sort] = interleaved(&mut [
            &mut || t1(&mut w.borrow_mut(), &emb, &rays, &[]),
            &mut || t1(&mut w.borrow_mut(), &be_single, &rays, &[]),
            &mut || t1(&mut w.borrow_mut(), &emb, &sorted, &[]),
            &mut || t1(&mut w.borrow_mut(), &be_single, &sorted, &[]),
            &mut || t1(&mut w.borrow_mut(), &be_cluster, &sorted, &cl),
        ]);
        println!(
            "  1 thread, {nr} bounce rays, interleaved, median of {REPS}: embree random {:.2} Mrays/s | bvh single random {:.2} ({:.2}x) | embree sorted {:.2} | bvh single sorted {:.2} | bvh cluster sorted {:.2} ({:.2}x embree random), {} clusters avg {avg:.0} rays",
            mrays(nr, e_rand),
            mrays(nr, s_rand),
            e_rand / s_rand,
            mrays(nr, e_sort),
            mrays(nr, s_sort),
            mrays(nr, c_sort),
            e_rand / c_sort,
            cl.len()
        );
        if threads {
            let tp =
                |w: &mut Vec<RayHit>, be: &dyn Backend, r: &[RayHit], cl: &[(usize, usize)]| {
                    let kind = if cl.is_empty() {
                        un
                    } else {
                        StreamKind::Cluster
                    };
                    trace(be, w, r, cl, kind, true)
                };
            let [pe, ps, pc] = interleaved(&mut [
                &mut || tp(&mut w.borrow_mut(), &emb, &rays, &[]),
                &mut || tp(&mut w.borrow_mut(), &be_single, &rays, &[]),
                &mut || tp(&mut w.borrow_mut(), &be_cluster, &sorted, &cl),
            ]);
            println!(
                "  {} threads, interleaved, median of {REPS}: embree random {:.2} | bvh single random {:.2} ({:.2}x) | bvh cluster sorted {:.2} ({:.2}x)",
                rayon::current_num_threads(),
                mrays(nr, pe),
                mrays(nr, ps),
                pe / ps,
                mrays(nr, pc),
                pe / pc
            );
        }
        // Counters.
        let mut cs = Counters::default();
        let mut w = rays.clone();
        bvh.intersect_rays::<true>(&mut w, &mut cs);
        let mut ws = sorted.clone();
        let mut cc = Counters::default();
        for &(s, e) in &cl {
            bvh.intersect_cluster::<true>(&mut ws[s..e], &params, &mut cc);
        }
        let pr = |c: &Counters| {
            format!(
                "fetches/ray {:.2}, visits/ray {:.2}, tris/ray {:.2}",
                c.node_fetches as f64 / c.rays as f64,
                c.nodes_visited as f64 / c.rays as f64,
                c.triangles_tested as f64 / c.rays as f64
            )
        };
        println!("  counters: single {} | cluster {}", pr(&cs), pr(&cc));
    }
}

/// Only the BVH's single-ray traversal of the bounce rays of the conference room, `reps`
/// times: a target for a profiler.
fn prof(n: usize, reps: usize, cluster: bool) {
    let conf = scene("conference.zip", "conference.obj");
    let bvh = Bvh::build(&conf);
    let mut rays = bounce_rays(&bvh, &conf, conf.bounds().center(), n, 7);
    shuffle(&mut rays, 8);
    let cl = if cluster {
        clusters(&mut rays, &conf.bounds(), 8, 5, 128, 1024)
    } else {
        Vec::new()
    };
    let be = BvhBackend::from_bvh(bvh, BvhMode::Cluster);
    let mut w = rays.clone();
    let kind = if cluster {
        StreamKind::Cluster
    } else {
        StreamKind::Unordered
    };
    let t = time(|| {
        for _ in 0..reps {
            trace(&be, &mut w, &rays, &cl, kind, false);
        }
    });
    println!("{:.2} Mrays/s", mrays(n * reps, t));
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("agree") => agree(),
        Some("perf") => perf(
            args.get(2)
                .and_then(|s| s.parse().ok())
                .unwrap_or(1_000_000),
            args.get(3)
                .map(String::as_str)
                .filter(|s| !s.starts_with("--"))
                .unwrap_or(""),
            !args.iter().any(|a| a == "--no-threads"),
        ),
        Some("prof") => prof(
            args.get(2).and_then(|s| s.parse().ok()).unwrap_or(500_000),
            args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5),
            args.iter().any(|a| a == "--cluster"),
        ),
        _ => eprintln!(
            "usage: bvh_agree agree | perf [N] [SCENE] [--no-threads] | prof [N] [REPS] [--cluster]"
        ),
    }
}
