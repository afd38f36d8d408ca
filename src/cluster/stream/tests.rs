//! Tests of `stream`.

use super::*;

fn is_permutation(perm: &[u32]) -> bool {
    let mut seen = vec![false; perm.len()];
    perm.iter().all(|&p| {
        let ok = (p as usize) < seen.len() && !seen[p as usize];
        if ok {
            seen[p as usize] = true;
        }
        ok
    })
}

fn test_rays(i: usize) -> (Vec3, Vec3) {
    let f = i as f32;
    (
        Vec3::new((f * 0.37).fract(), (f * 0.71).fract(), 0.5),
        Vec3::new((f * 1.3).sin(), (f * 0.7).cos(), 0.3),
    )
}

/// Orders the indices `0..n` as rays `test_rays(i)`: the records come back as the slot
/// order's permutation.
/// The unit cube the test rays start in.
fn unit_box() -> Aabb {
    Aabb {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    }
}

fn order_indices(order: Order, params: &ClusterParams, n: usize, salt: u64) -> StreamOrder<u32> {
    let bounds = unit_box();
    let items: Vec<u32> = (0..n as u32).collect();
    let mut o = StreamOrder::new();
    o.order_all(order, params, &bounds, salt, &items, |&i| {
        test_rays(i as usize)
    });
    o
}

#[test]
fn clusters_partition_the_stream() {
    let n = 50_000;
    let params = ClusterParams::default();
    for order in Order::ALL {
        let o = order_indices(order, &params, n, 3);
        let mut next = 0u32;
        for c in o.clusters() {
            assert_eq!(c.start, next);
            assert!(c.len > 0);
            assert!(c.len <= params.max_cluster);
            next += c.len;
        }
        assert_eq!(next as usize, n);
        assert!(is_permutation(o.records()));
    }
}

#[test]
fn clustered_slots_are_sorted_by_key_and_stable() {
    let n = 30_000;
    let bounds = Aabb {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    };
    let params = ClusterParams::default();
    let kb = KeyBuilder::new(&params, &bounds, n);
    let o = order_indices(Order::Clustered, &params, n, 0);
    let src = |slot: usize| o.records()[slot] as usize;
    let key = |slot: usize| {
        let (org, dir) = test_rays(src(slot));
        kb.key(org, dir)
    };
    for s in 1..n {
        assert!((key(s - 1), src(s - 1)) < (key(s), src(s)), "slot {s}");
        assert_eq!(o.keys()[s], key(s));
    }
    // A cluster spans two keys only when it merges runs below the merge size.
    for c in o.clusters() {
        let first = key(c.start as usize);
        let last = key((c.start + c.len - 1) as usize);
        if first != last {
            let run = (c.start..c.start + c.len)
                .filter(|&s| key(s as usize) == first)
                .count();
            assert!(run < params.min_cluster as usize, "{c:?}");
        }
    }
}

#[test]
fn random_order_is_a_stable_shuffle_independent_of_the_thread_count() {
    let params = ClusterParams::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| order_indices(Order::Random, &params, 70_000, 5));
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| order_indices(Order::Random, &params, 70_000, 5));
    assert_eq!(one.records(), two.records());
    assert_eq!(one.keys(), two.keys());
    assert!(one.keys().windows(2).all(|w| w[0] <= w[1]));
    // Far from the identity.
    let in_place = one
        .records()
        .iter()
        .enumerate()
        .filter(|(i, &p)| *i == p as usize)
        .count();
    assert!(in_place < 100, "{in_place}");
}

#[test]
fn holes_in_the_born_buffer_are_skipped_in_every_order() {
    // Three regions of a 30-slot born buffer with 4, 0 and 7 live rays at their starts.
    let regions = [
        Cluster { start: 0, len: 4 },
        Cluster { start: 10, len: 0 },
        Cluster { start: 20, len: 7 },
    ];
    let born: Vec<u32> = (0..30).collect();
    let keys: Vec<u32> = (0..30u32).map(|i| (30 - i) % 5).collect();
    let mut live: Vec<u32> = (0..4).chain(20..27).collect();
    for order in Order::ALL {
        let mut o = StreamOrder::<u32>::new();
        o.order(
            order,
            &ClusterParams::default(),
            9,
            3,
            &born,
            &keys,
            &regions,
        );
        assert_eq!(o.len(), 11);
        let mut got = o.records().to_vec();
        if order == Order::Generation {
            assert_eq!(got, live);
        }
        if order == Order::Clustered {
            let ks: Vec<u32> = got.iter().map(|&b| keys[b as usize]).collect();
            assert!(ks.windows(2).all(|w| w[0] <= w[1]), "{ks:?}");
            assert_eq!(ks, o.keys());
        }
        got.sort_unstable();
        live.sort_unstable();
        assert_eq!(got, live, "{order:?}");
    }
}

#[test]
fn local_sorts_keep_each_window_and_sort_within_it() {
    let n = 10_000;
    let window = 1024;
    let items: Vec<u32> = (0..n as u32).collect();
    let keys: Vec<u32> = (0..n as u32).map(|i| (i * 7919) % 97).collect();
    let params = ClusterParams::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            let mut o = StreamOrder::new();
            o.order_local(window, &params, 7, &items, &keys);
            o
        });
    let mut o = StreamOrder::new();
    o.order_local(window, &params, 7, &items, &keys);
    assert_eq!(
        o.records(),
        one.records(),
        "independent of the thread count"
    );
    assert!(is_permutation(o.records()));
    for (w, chunk) in o.records().chunks(window).enumerate() {
        // Every ray stays in its window, sorted by key, ties in born order.
        assert!(chunk.iter().all(|&b| b as usize / window == w));
        let pairs: Vec<(u32, u32)> = chunk.iter().map(|&b| (keys[b as usize], b)).collect();
        assert!(pairs.windows(2).all(|p| p[0] < p[1]), "window {w}");
    }
    assert_eq!(o.keys().len(), n);
    // Clusters partition the stream, never cross a window and hold one key unless merged.
    let mut next = 0;
    for c in o.clusters() {
        assert_eq!(c.start, next);
        next += c.len;
        assert_eq!(
            c.start as usize / window,
            (c.start + c.len - 1) as usize / window
        );
    }
    assert_eq!(next as usize, n);
    assert_eq!(o.stats().rays, n);
    assert!(o.stats().distinct_keys >= 97);
}

#[test]
fn merged_clusters_respect_the_maximum() {
    // Found by the ray_order fuzz target: 9 rays along +x and 9 along -x with
    // min = max = 10 were merged into one cluster of 18.
    let params = ClusterParams {
        min_cluster: 10,
        max_cluster: 10,
        ..ClusterParams::default()
    };
    let items: Vec<u32> = (0..18).collect();
    let mut o = StreamOrder::new();
    o.order_all(Order::Clustered, &params, &Aabb::EMPTY, 0, &items, |&i| {
        (Vec3::ZERO, if i < 9 { Vec3::X } else { -Vec3::X })
    });
    assert!(
        o.clusters().iter().all(|c| c.len <= 10),
        "{:?}",
        o.clusters()
    );
    assert_eq!(o.clusters().iter().map(|c| c.len).sum::<u32>(), 18);
}

#[test]
fn nan_rays_still_give_a_permutation() {
    let items: Vec<u32> = (0..1000).collect();
    let mut o = StreamOrder::new();
    o.order_all(
        Order::Clustered,
        &ClusterParams::default(),
        &Aabb::EMPTY,
        0,
        &items,
        |&i| {
            if i % 3 == 0 {
                (Vec3::NAN, Vec3::NAN)
            } else {
                (Vec3::splat(i as f32), Vec3::new(1.0, f32::INFINITY, 0.0))
            }
        },
    );
    assert!(is_permutation(o.records()));
}

#[test]
fn reusing_an_order_gives_the_same_result_as_a_fresh_one() {
    let p = ClusterParams::default();
    let bounds = Aabb {
        min: Vec3::ZERO,
        max: Vec3::ONE,
    };
    let big: Vec<u32> = (0..40_000).collect();
    let small: Vec<u32> = (0..7_000).collect();
    let mut reused = StreamOrder::new();
    reused.order_all(Order::Clustered, &p, &bounds, 1, &big, |&i| {
        test_rays(i as usize)
    });
    reused.order_all(Order::Random, &p, &bounds, 1, &small, |&i| {
        test_rays(i as usize)
    });
    let fresh = order_indices(Order::Random, &p, 7_000, 1);
    assert_eq!(reused.records(), fresh.records());
    assert_eq!(reused.clusters(), fresh.clusters());
}

#[test]
fn a_reserved_order_orders_as_a_fresh_one_without_moving_its_slots() {
    let p = ClusterParams::default();
    let bounds = unit_box();
    let mut reserved = StreamOrder::<u32>::new();
    reserved.reserve(50_000, true);
    assert!(reserved.is_empty(), "reserving orders nothing");
    let mut slots = None;
    for (order, n) in [(Order::Clustered, 20_000), (Order::Random, 50_000)] {
        let items: Vec<u32> = (0..n).collect();
        reserved.order_all(order, &p, &bounds, 1, &items, |&i| test_rays(i as usize));
        let fresh = order_indices(order, &p, n as usize, 1);
        assert_eq!(reserved.records(), fresh.records());
        assert_eq!(reserved.keys(), fresh.keys());
        assert_eq!(reserved.clusters(), fresh.clusters());
        // The smaller stream first, then the larger: the slots stay where they were.
        let at = reserved.records().as_ptr();
        assert_eq!(*slots.get_or_insert(at), at);
    }
}
