//! The ordering kernel on 1M synthetic secondary rays: keys + radix sort alone
//! (`Ordering::compute`), and keys + sort + building the ordered 80-byte records + inverse
//! (what the renderer pays per depth), for each order. Criterion reports time per ray.

use clustray::bench::{order_stream, RayKind, Stream};
use clustray::cluster::{ClusterParams, Order, Ordering};
use clustray::ray::Ray;
use clustray::scene::Aabb;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;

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
        name: "synthetic",
        kind: RayKind::Closest,
        rays,
    }
}

fn bench(c: &mut Criterion) {
    let s = synthetic();
    let bounds = Aabb {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    };
    let params = ClusterParams::default();
    let mut g = c.benchmark_group("order_1M");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    for order in [Order::Random, Order::Clustered] {
        g.bench_function(format!("keys+sort/{}", order.as_str()), |b| {
            b.iter(|| {
                Ordering::compute(order, &params, &bounds, N, 1, |i| {
                    (s.rays[i].org(), s.rays[i].dir())
                })
            })
        });
    }
    for order in Order::ALL {
        g.bench_function(format!("keys+sort+records/{}", order.as_str()), |b| {
            b.iter(|| order_stream(&s, order, &params, &bounds, 1))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
