//! Property tests of the BVH build.

#[path = "bvh_util.rs"]
mod util;

use clustray::bvh::{Bvh, ARITY, EMPTY_CHILD, LEAF_BIT};
use clustray::ray::{Ray, RayHit};
use clustray::scene::{Aabb, Mesh};
use glam::Vec3;
use util::*;

fn contains(outer: &Aabb, inner: &Aabb) -> bool {
    outer.min.cmple(inner.min).all() && outer.max.cmpge(inner.max).all()
}

/// Checks the structural properties and returns how often each mesh triangle occurs in a leaf.
fn check(bvh: &Bvh, mesh: &Mesh) -> Vec<u32> {
    let nodes = bvh.nodes();
    let tris = bvh.triangles();
    let mut seen = vec![0u32; mesh.triangle_count()];
    let mut node_seen = vec![0u32; nodes.len()];
    let mut stack = vec![(0usize, None::<Aabb>)];
    while let Some((ni, parent)) = stack.pop() {
        node_seen[ni] += 1;
        let n = &nodes[ni];
        for i in 0..ARITY {
            let c = n.child[i];
            if c == EMPTY_CHILD {
                assert_eq!(n.count[i], 0);
                continue;
            }
            let cb = n.child_box(i);
            assert!(!cb.is_empty(), "non-empty slot with an empty box");
            if let Some(p) = parent {
                assert!(contains(&p, &cb), "child box {cb:?} outside parent {p:?}");
            }
            if c & LEAF_BIT != 0 {
                let first = (c & !LEAF_BIT) as usize;
                let cnt = n.count[i] as usize;
                assert!((1..=16).contains(&cnt), "leaf size {cnt}");
                for t in &tris[first..first + cnt] {
                    seen[t.prim as usize] += 1;
                    let [a, b, cc] = mesh.triangle(t.prim as usize);
                    assert_eq!(
                        [a.to_array(), b.to_array(), cc.to_array()],
                        [t.v0, t.v1, t.v2]
                    );
                    for p in [a, b, cc] {
                        assert!(cb.min.cmple(p).all() && cb.max.cmpge(p).all());
                    }
                }
            } else {
                assert!(
                    (c as usize) < nodes.len() && c as usize > ni,
                    "pre-order child"
                );
                stack.push((c as usize, Some(cb)));
            }
        }
    }
    assert!(
        node_seen.iter().all(|&k| k == 1),
        "every node reached exactly once"
    );
    let s = bvh.stats();
    assert!(
        s.sah_cost.is_finite() && s.sah_cost >= 0.0,
        "sah {}",
        s.sah_cost
    );
    assert_eq!(s.nodes, nodes.len());
    assert_eq!(s.triangles, mesh.triangle_count());
    assert!(s.bytes_per_triangle.is_finite());
    seen
}

fn valid(mesh: &Mesh, t: usize) -> bool {
    mesh.indices[t].iter().all(|&i| {
        mesh.positions
            .get(i as usize)
            .is_some_and(|p| p.iter().all(|c| c.is_finite() && c.abs() <= 1.844e18))
    })
}

fn check_all(mesh: &Mesh) -> Bvh {
    let bvh = Bvh::build(mesh);
    let seen = check(&bvh, mesh);
    let mut invalid = 0;
    for (t, &k) in seen.iter().enumerate() {
        if valid(mesh, t) {
            assert_eq!(k, 1, "valid triangle {t} in {k} leaves");
        } else {
            assert_eq!(k, 0, "invalid triangle {t} in a leaf");
            invalid += 1;
        }
    }
    assert_eq!(bvh.stats().invalid_triangles, invalid);
    bvh
}

#[test]
fn soups_of_many_sizes() {
    for (i, n) in [0usize, 1, 2, 3, 5, 8, 9, 17, 100, 1000, 20_000, 100_000]
        .into_iter()
        .enumerate()
    {
        let m = soup(n, i as u64);
        let bvh = check_all(&m);
        if n > 1000 {
            let s = bvh.stats();
            assert!(s.sah_cost > 1.0 && s.sah_cost.is_finite(), "{s:?}");
        }
    }
}

#[test]
fn degenerate_and_nan_triangles() {
    let mut m = soup(3000, 7);
    let mut rng = Rng::new(99);
    // Zero-area triangles, NaN and infinite vertices, huge coordinates, bad indices.
    for t in 0..m.triangle_count() {
        match rng.below(12) {
            0 => m.indices[t] = [m.indices[t][0]; 3],
            1 => {
                let i = m.indices[t][1] as usize;
                m.positions[i][rng.below(3)] = f32::NAN;
            }
            2 => {
                let i = m.indices[t][2] as usize;
                m.positions[i][0] = f32::INFINITY;
            }
            3 => {
                let i = m.indices[t][0] as usize;
                m.positions[i][1] = 1e30;
            }
            4 => m.indices[t][2] = u32::MAX,
            _ => {}
        }
    }
    let bvh = check_all(&m);
    assert!(bvh.stats().invalid_triangles > 0);
    // Rays still work.
    for rh in &mut random_rays(&soup(10, 1), 1000, 3) {
        bvh.intersect1(rh);
        assert!(!rh.is_hit() || rh.ray.tfar.is_finite());
    }
}

#[test]
fn identical_triangles_and_all_invalid() {
    // Many copies of one triangle: every centroid coincides, SAH cannot split.
    let m = Mesh {
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        normals: None,
        uvs: None,
        indices: vec![[0, 1, 2]; 5000],
        material_ids: vec![0; 5000],
        instancing: Default::default(),
    };
    let bvh = check_all(&m);
    let mut rh = RayHit::new(Ray::new(
        Vec3::new(0.2, 0.2, 1.0),
        -Vec3::Z,
        0.0,
        f32::INFINITY,
        0,
    ));
    bvh.intersect1(&mut rh);
    assert_eq!(rh.hit.prim_id, 0, "tie goes to the smallest prim_id");
    assert_eq!(rh.ray.tfar, 1.0);

    let m = Mesh {
        positions: vec![[f32::NAN; 3]; 3],
        normals: None,
        uvs: None,
        indices: vec![[0, 1, 2]; 10],
        material_ids: vec![0; 10],
        instancing: Default::default(),
    };
    let bvh = check_all(&m);
    assert_eq!(bvh.stats().invalid_triangles, 10);
    let mut rh = RayHit::new(Ray::new(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY, 0));
    bvh.intersect1(&mut rh);
    assert!(!rh.is_hit());
}

#[test]
fn bunny_build() {
    let m = shared_scene("bunny.zip", "bunny.obj");
    let bvh = check_all(&m);
    let s = bvh.stats();
    eprintln!("bunny: {s:?}");
    assert!(s.sah_cost.is_finite() && s.sah_cost > 1.0);
    assert!(s.max_depth < 70);
    // The SAH-optimal collapse fills the wide nodes: 75% of the slots here (a greedy collapse,
    // opening the largest child until the node is full, filled 57%).
    let used: usize = bvh
        .nodes()
        .iter()
        .map(|n| n.child.iter().filter(|&&c| c != EMPTY_CHILD).count())
        .sum();
    let fill = used as f64 / (ARITY * s.nodes) as f64;
    assert!(fill > 0.7, "{:.1}% of the node slots used", 100.0 * fill);
}
