//! BVH benchmarks: build time on the bunny; single-ray vs cluster traversal on clustered rays;
//! single-ray vs Embree on random rays. Run with `cargo bench --bench bvh_trace`.

use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
use clustray::backend::{Backend, StreamKind};
use clustray::bvh::{Bvh, Counters, WalkParams};
use clustray::embree::Device;
use clustray::ray::{Ray, RayHit};
use clustray::scene::{load_obj, LoadOptions, Mesh};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn bunny() -> Mesh {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("target/bvh-scenes/bunny");
    let obj = dir.join("bunny.obj");
    if !obj.exists() {
        std::fs::create_dir_all(&dir).expect("mkdir");
        let ok = Command::new("unzip")
            .args(["-o", "-q"])
            .arg(root.join("../shared/scenes/bunny.zip"))
            .arg("-d")
            .arg(&dir)
            .status()
            .expect("running unzip");
        assert!(ok.success(), "unzip bunny.zip failed");
    }
    load_obj(&obj, &LoadOptions::default()).expect("bunny").mesh
}

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.f() * 2. - 1., self.f() * 2. - 1., self.f() * 2. - 1.);
            if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// Clusters of 256 rays: origin near a surface point, directions in a 3-degree cone.
fn clustered(bvh: &Bvh, m: &Mesh, clusters: usize) -> Vec<RayHit> {
    let mut rng = Rng(3);
    let b = m.bounds();
    let r = b.extent().length();
    let mut out = Vec::new();
    while out.len() < clusters * 256 {
        let eye = b.center() + Vec3::new(0.0, 0.0, 1.5 * r);
        let mut rh = RayHit::new(Ray::new(
            eye,
            (b.center() + (rng.unit() * 0.3 * r) - eye).normalize(),
            0.0,
            f32::INFINITY,
            0,
        ));
        bvh.intersect1(&mut rh);
        if !rh.is_hit() {
            continue;
        }
        let mut n = rh.hit.ng().normalize();
        if n.dot(rh.ray.dir()) > 0.0 {
            n = -n;
        }
        let p = eye + rh.ray.dir() * rh.ray.tfar + n * 1e-4 * r;
        let axis = (n + rng.unit() * 0.7).normalize();
        for _ in 0..256 {
            let d = (axis + rng.unit() * 0.05).normalize();
            let o = p + rng.unit() * 0.002 * r;
            out.push(RayHit::new(Ray::new(
                o,
                d,
                0.0,
                f32::INFINITY,
                out.len() as u32,
            )));
        }
    }
    out
}

fn random(m: &Mesh, n: usize) -> Vec<RayHit> {
    let mut rng = Rng(5);
    let b = m.bounds();
    (0..n)
        .map(|i| {
            let o = b.min + (b.max - b.min) * Vec3::new(rng.f(), rng.f(), rng.f());
            RayHit::new(Ray::new(o, rng.unit(), 0.0, f32::INFINITY, i as u32))
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let m = bunny();
    let mut g = c.benchmark_group("bvh_build");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(m.triangle_count() as u64));
    g.bench_function("bunny", |b| b.iter(|| Bvh::build(&m)));
    g.finish();

    let bvh = Bvh::build(&m);
    let cl = clustered(&bvh, &m, 100);
    let rnd = random(&m, cl.len());
    let params = WalkParams::default();
    let dev = Device::new().expect("embree");
    let emb = EmbreeBackend::new(&dev, &m, EmbreeMode::Single).expect("embree");
    let mut g = c.benchmark_group("bvh_trace_bunny");
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    g.throughput(Throughput::Elements(cl.len() as u64));
    let mut w = cl.clone();
    g.bench_function("clustered/single", |b| {
        b.iter(|| {
            w.copy_from_slice(&cl);
            bvh.intersect_rays::<false>(&mut w, &mut Counters::default());
        })
    });
    g.bench_function("clustered/cluster", |b| {
        b.iter(|| {
            w.copy_from_slice(&cl);
            for ch in w.chunks_mut(256) {
                bvh.intersect_cluster::<false>(ch, &params, &mut Counters::default());
            }
        })
    });
    g.bench_function("clustered/embree1", |b| {
        b.iter(|| {
            w.copy_from_slice(&cl);
            emb.intersect(&mut w, StreamKind::Unordered);
        })
    });
    g.bench_function("random/single", |b| {
        b.iter(|| {
            w.copy_from_slice(&rnd);
            bvh.intersect_rays::<false>(&mut w, &mut Counters::default());
        })
    });
    g.bench_function("random/embree1", |b| {
        b.iter(|| {
            w.copy_from_slice(&rnd);
            emb.intersect(&mut w, StreamKind::Unordered);
        })
    });
    g.finish();
}

criterion_group!(bvh, benches);
criterion_main!(bvh);
