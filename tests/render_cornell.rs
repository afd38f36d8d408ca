//! The wavefront renderer on the bundled Cornell box.

mod common;

use clustray::backend::embree::EmbreeMode;
use clustray::cluster::Order;
use clustray::render::{render, Control, Layer, RenderSettings};
use glam::Vec3;

fn settings(order: Order) -> RenderSettings {
    RenderSettings {
        width: 48,
        height: 48,
        spp: 4,
        max_depth: 4,
        order,
        ..Default::default()
    }
}

fn mean(px: &[Vec3], x0: u32, x1: u32, y0: u32, y1: u32, w: u32) -> Vec3 {
    let mut s = Vec3::ZERO;
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            s += px[(y * w + x) as usize];
            n += 1;
        }
    }
    s / n as f32
}

#[test]
fn cornell_box_is_recognisable() {
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let s = RenderSettings {
        spp: 16,
        ..settings(Order::Clustered)
    };
    let (film, _) = render(&scene, &be, &s, &mut Control::default()).unwrap();
    let img = film.beauty_mean();
    let w = s.width;
    // Light: top centre.
    let light = mean(&img, 22, 26, 6, 7, w);
    // Left wall (red) and right wall (green), at mid height.
    let left = mean(&img, 1, 4, 20, 28, w);
    let right = mean(&img, 44, 47, 20, 28, w);
    assert!(light.min_element() > 1.0, "light {light}");
    assert!(
        left.x > 2.0 * left.y && left.x > 2.0 * left.z,
        "left wall {left}"
    );
    assert!(
        right.y > 1.5 * right.x && right.y > 1.5 * right.z,
        "right wall {right}"
    );
    let total_direct: f32 = film
        .layer_mean(Layer::Direct)
        .iter()
        .map(|v| v.element_sum())
        .sum();
    let total_indirect: f32 = film
        .layer_mean(Layer::Indirect)
        .iter()
        .map(|v| v.element_sum())
        .sum();
    assert!(total_direct > 0.0 && total_indirect > 0.0);
}

#[test]
fn orders_give_bit_identical_images() {
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let films: Vec<_> = Order::ALL
        .iter()
        .map(|&o| {
            render(&scene, &be, &settings(o), &mut Control::default())
                .unwrap()
                .0
        })
        .collect();
    for f in &films[1..] {
        assert!(f.beauty == films[0].beauty, "beauty differs between orders");
        assert!(f.layers == films[0].layers);
        assert!(f.albedo == films[0].albedo && f.normal == films[0].normal);
        assert!(f.depth == films[0].depth);
    }
}

#[test]
fn thread_counts_and_pass_splits_give_identical_images() {
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let run = |threads: usize, max_paths: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let s = RenderSettings {
            max_paths,
            ..settings(Order::Clustered)
        };
        pool.install(|| render(&scene, &be, &s, &mut Control::default()).unwrap().0)
    };
    let a = run(1, 1 << 20);
    let b = run(2, 1 << 20);
    let c = run(2, 1000); // several passes
    assert!(a.beauty == b.beauty);
    assert!(a.beauty == c.beauty);
}

#[test]
fn embree_modes_agree() {
    let scene = common::cornell();
    let base = {
        let be = common::embree(&scene, EmbreeMode::Single);
        render(
            &scene,
            &be,
            &settings(Order::Clustered),
            &mut Control::default(),
        )
        .unwrap()
        .0
    };
    // Every mode the linked Embree has (Embree 3: streams; both: packets of 4/8/16 with and
    // without the coherent hint, and auto).
    let modes = EmbreeMode::available_modes();
    assert!(modes.len() >= 8, "{modes:?}");
    for mode in modes.into_iter().filter(|m| *m != EmbreeMode::Single) {
        let be = common::embree(&scene, mode);
        let f = render(
            &scene,
            &be,
            &settings(Order::Clustered),
            &mut Control::default(),
        )
        .unwrap()
        .0;
        assert!(f.beauty == base.beauty, "{mode:?}");
    }
}

#[test]
fn layers_sum_to_beauty() {
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let (film, _) = render(
        &scene,
        &be,
        &settings(Order::Clustered),
        &mut Control::default(),
    )
    .unwrap();
    for i in 0..film.pixels() {
        let sum: Vec3 = (0..4).map(|l| film.layers[l][i]).sum();
        let b = film.beauty[i];
        assert!(
            (sum - b).abs().max_element() <= 1e-4 * b.max_element().max(1.0),
            "pixel {i}"
        );
    }
}

#[test]
fn bvh_backend_agrees_with_embree_per_pixel() {
    // Same random numbers on both backends: paths differ only where a hit differs in its last
    // bits (shared edges), so almost every pixel agrees to float rounding.
    use clustray::backend::bvh::{BvhBackend, BvhMode};
    let scene = common::cornell();
    let s = RenderSettings {
        spp: 8,
        ..settings(Order::Clustered)
    };
    let e = render(
        &scene,
        &common::embree(&scene, EmbreeMode::Auto),
        &s,
        &mut Control::default(),
    )
    .unwrap()
    .0
    .beauty_mean();
    for mode in [BvhMode::Single, BvhMode::Cluster] {
        let b = render(
            &scene,
            &BvhBackend::new(&scene.mesh, mode),
            &s,
            &mut Control::default(),
        )
        .unwrap()
        .0
        .beauty_mean();
        let mut rel: Vec<f32> = e
            .iter()
            .zip(&b)
            .map(|(x, y)| (*x - *y).abs().max_element() / x.max_element().max(1.0))
            .collect();
        rel.sort_by(f32::total_cmp);
        eprintln!(
            "{mode:?}: relative difference quantiles 50% {:.1e} 90% {:.1e} 97% {:.1e} 99% {:.1e} max {:.1e}",
            rel[rel.len() / 2],
            rel[rel.len() * 9 / 10],
            rel[rel.len() * 97 / 100],
            rel[rel.len() * 99 / 100],
            rel[rel.len() - 1]
        );
        // Stated tolerance: 90% of pixels equal to float rounding (1e-6 relative); every pixel
        // within 5% (a few of its 8 paths diverged at an edge); image means within 1%.
        assert!(
            rel[rel.len() * 9 / 10] <= 1e-6,
            "{mode:?}: 90% quantile {}",
            rel[rel.len() * 9 / 10]
        );
        assert!(
            rel[rel.len() - 1] <= 0.05,
            "{mode:?}: max {}",
            rel[rel.len() - 1]
        );
        let (se, sb): (f32, f32) = (
            e.iter().map(|v| v.element_sum()).sum(),
            b.iter().map(|v| v.element_sum()).sum(),
        );
        assert!(
            (se - sb).abs() / se < 0.01,
            "{mode:?}: image means {se} vs {sb}"
        );
    }
}

#[test]
fn pixel_ranges_rendered_apart_give_the_same_image() {
    use clustray::render::{film_from_pixel_sums, render_pixels, PixelSum};
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    for order in [Order::Generation, Order::Clustered] {
        let s = RenderSettings {
            width: 37,
            height: 29,
            ..settings(order)
        };
        let (whole, _) = render(&scene, &be, &s, &mut Control::default()).unwrap();
        // Three uneven pieces, the middle one rendered first, put together in order.
        let n = 37 * 29;
        let cuts = [0, 250, 251, 700, n];
        let mut pieces: Vec<Vec<PixelSum>> = vec![Vec::new(); 4];
        for i in [2, 0, 3, 1] {
            pieces[i] = render_pixels(
                &scene,
                &be,
                &s,
                cuts[i]..cuts[i + 1],
                &mut Control::default(),
            )
            .unwrap()
            .0;
            // Every sum survives the float round trip used to send it between processes.
            for p in &pieces[i] {
                assert_eq!(PixelSum::from_floats(&p.to_floats()), *p);
            }
        }
        let sums: Vec<PixelSum> = pieces.concat();
        let film = film_from_pixel_sums(&sums, &s);
        let bits = |f: &clustray::render::Film| -> Vec<u32> {
            f.beauty
                .iter()
                .chain(f.layers.iter().flatten())
                .chain(&f.albedo)
                .chain(&f.normal)
                .flat_map(|v| v.to_array())
                .chain(f.depth.iter().copied())
                .map(f32::to_bits)
                .collect()
        };
        assert!(
            bits(&film) == bits(&whole),
            "{order:?}: pieces differ from the whole"
        );
    }
    let s = settings(Order::Generation);
    assert!(render_pixels(&scene, &be, &s, 10..48 * 48 + 1, &mut Control::default()).is_err());
}

#[test]
fn the_key_sort_is_told_the_key_bits_of_the_builder_that_made_the_keys() {
    // With the origin grid derived from the ray count (`cells` 0), each depth's keys have as
    // many bits as that depth's ray count needs. Declared with more bits (the pass's count),
    // the sort's first digit would be the keys' top bits shifted down: a few buckets hold
    // almost every ray, and one worker sorts them alone.
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let s = RenderSettings {
        width: 128,
        height: 128,
        spp: 8,
        max_depth: 10,
        order: Order::Clustered,
        cluster: clustray::cluster::ClusterParams {
            cells: 0,
            ..Default::default()
        },
        ..Default::default()
    };
    let (_, stats) = render(&scene, &be, &s, &mut Control::default()).unwrap();
    let mut checked = 0;
    for (d, ds) in stats.depths.iter().enumerate().skip(1) {
        eprintln!(
            "depth {d}: {} rays, largest bucket {}, buckets used {}",
            ds.rays, ds.largest_bucket, ds.buckets_used
        );
        if ds.rays >= 2000 {
            // Misdeclared by three bits (one grid level), the first digit could take at most
            // 2^5 = 32 values.
            assert!(
                ds.buckets_used >= 64,
                "depth {d}: {} buckets used",
                ds.buckets_used
            );
            let share = ds.largest_bucket as f64 / ds.rays as f64;
            assert!(
                share <= 0.1,
                "depth {d}: {share:.3} of the rays in one bucket"
            );
            checked += 1;
        }
    }
    assert!(checked >= 4, "{checked} depths checked");
}

/// A backend that traces each stream with rayon inside (as a user's backend may): while it
/// waits, its thread runs other cluster tasks of the same render.
struct ParallelInside(clustray::backend::embree::EmbreeBackend);

impl clustray::backend::Backend for ParallelInside {
    fn name(&self) -> &'static str {
        "parallel-inside"
    }

    fn intersect(&self, rays: &mut [clustray::ray::RayHit], kind: clustray::backend::StreamKind) {
        use rayon::prelude::*;
        // Halves traced by different workers: the caller waits for the half stolen from it.
        let (a, b) = rays.split_at_mut(rays.len() / 2);
        rayon::join(
            || a.par_chunks_mut(1).for_each(|c| self.0.intersect(c, kind)),
            || b.par_chunks_mut(1).for_each(|c| self.0.intersect(c, kind)),
        );
    }

    fn occluded(&self, rays: &mut [clustray::ray::Ray], kind: clustray::backend::StreamKind) {
        use rayon::prelude::*;
        let (a, b) = rays.split_at_mut(rays.len() / 2);
        rayon::join(
            || a.par_chunks_mut(1).for_each(|c| self.0.occluded(c, kind)),
            || b.par_chunks_mut(1).for_each(|c| self.0.occluded(c, kind)),
        );
    }
}

#[test]
fn a_backend_using_rayon_inside_its_trace_renders_the_same_image() {
    let scene = common::cornell();
    let plain = common::embree(&scene, EmbreeMode::Single);
    let inside = ParallelInside(common::embree(&scene, EmbreeMode::Single));
    // More workers than cores, so that workers wait inside the backend's own parallel loop.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    for order in [Order::Clustered, Order::Generation] {
        let s = RenderSettings {
            width: 96,
            height: 96,
            ..settings(order)
        };
        let want = render(&scene, &plain, &s, &mut Control::default())
            .unwrap()
            .0;
        // Whether a worker runs another task while it waits is up to the scheduler: several
        // renders make it all but certain (a nested borrow of the scratch panicked 1 in 3
        // renders before `with_scratch`).
        for _ in 0..4 {
            let got = pool.install(|| render(&scene, &inside, &s, &mut Control::default()));
            assert!(got.unwrap().0.beauty == want.beauty, "{order:?}");
        }
    }
}
