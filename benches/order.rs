//! The ordering kernel on 1M synthetic secondary rays, for each order: ordering (moving the
//! 48-byte records into slot order) on keys computed beforehand (the renderer computes them where
//! rays are born), keys + ordering, and ordering + each cluster task copying its rays (what the
//! renderer pays per depth). Criterion reports time per ray.

use clustray::bench::Stream;
use clustray::cluster::stream::whole_regions;
use clustray::cluster::{ClusterParams, KeyBuilder, Order, StreamOrder};
use clustray::ray::Ray;
use clustray::rayfile::RayLabel;
use clustray::scene::Aabb;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use rayon::prelude::*;

const N: usize = 1 << 20;

/// Rays from surface points of a unit room towards cosine-ish random directions.
fn synthetic() -> Stream {
    let mut x: u64 = 0x9E3779B97F4A7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 40) as f32 / (1u64 << 24) as f32
    };
    let rays = (0..N as u32)
        .map(|i| {
            let o = Vec3::new(next(), next(), next());
            let d = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5);
            Ray::new(o, d, 0.0, f32::INFINITY, i)
        })
        .collect();
    Stream {
        name: "synthetic".into(),
        ..Stream::new(RayLabel::Unlabelled, rays)
    }
}

fn bench(c: &mut Criterion) {
    let s = synthetic();
    let bounds = Aabb {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    };
    let params = ClusterParams::default();
    let kb = KeyBuilder::new(&params, &bounds, N);
    let keys: Vec<u32> = s.rays.iter().map(|r| kb.key(r.org(), r.dir())).collect();
    let regions = whole_regions(N);
    let mut g = c.benchmark_group("order_1M");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    let mut o = StreamOrder::new();
    for order in Order::ALL {
        // The renderer's case: keys were computed where the rays were born; the 48-byte
        // records are moved into slot order.
        g.bench_function(format!("order/{}", order.as_str()), |b| {
            b.iter(|| o.order(order, &params, 1, kb.key_bits(), &s.rays, &keys, &regions))
        });
        g.bench_function(format!("keys+order/{}", order.as_str()), |b| {
            b.iter(|| o.order_all(order, &params, &bounds, 1, &s.rays, |r| (r.org(), r.dir())))
        });
        // Order, then every cluster copies its rays into a small buffer (as the renderer's
        // tasks build their trace records).
        g.bench_function(format!("order+tasks/{}", order.as_str()), |b| {
            b.iter(|| {
                o.order(order, &params, 1, kb.key_bits(), &s.rays, &keys, &regions);
                o.clusters()
                    .par_iter()
                    .map_init(Vec::new, |local: &mut Vec<Ray>, cl| {
                        local.clear();
                        local.extend_from_slice(o.cluster(cl));
                        local.len()
                    })
                    .sum::<usize>()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
