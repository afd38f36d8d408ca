//! The BVH against Embree ray for ray, and the cluster traversal against the single-ray one.

#[path = "bvh_util.rs"]
mod util;

use clustray::backend::bvh::{BvhBackend, BvhMode};
use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
use clustray::backend::{Backend, StreamKind};
use clustray::bvh::{Bvh, Counters, Isa, WalkParams};
use clustray::embree::Device;
use clustray::ray::{Ray, RayHit};
use clustray::scene::Mesh;
use glam::Vec3;
use util::*;

/// Triangle `prim` of `mesh` alone, as a mesh of its own.
fn one_triangle(mesh: &Mesh, prim: usize) -> Mesh {
    let [a, b, c] = mesh.triangle(prim);
    Mesh {
        positions: vec![a.into(), b.into(), c.into()],
        normals: None,
        uvs: None,
        indices: vec![[0, 1, 2]],
        material_ids: vec![0],
        instancing: Default::default(),
    }
}

/// Distance to `prim` along the ray by our own watertight test (for judging ties).
fn t_on(mesh: &Mesh, r: &Ray, prim: u32) -> Option<f32> {
    let one = one_triangle(mesh, prim as usize);
    let mut rh = RayHit::new(*r);
    rh.ray.tfar = f32::INFINITY;
    Bvh::build(&one).intersect1(&mut rh);
    rh.is_hit().then_some(rh.ray.tfar)
}

/// Compares BVH hits with Embree's; returns the number of documented ties (different
/// triangle at the same distance).
fn agree(name: &str, mesh: &Mesh, rays: &[RayHit]) -> usize {
    let dev = Device::new().expect("embree device");
    let emb = EmbreeBackend::new(&dev, mesh, EmbreeMode::Single).expect("embree scene");
    let bvh = BvhBackend::new(mesh, BvhMode::Single);
    let mut a = rays.to_vec();
    let mut b = rays.to_vec();
    emb.intersect(&mut a, StreamKind::Unordered);
    bvh.intersect(&mut b, StreamKind::Unordered);
    let mut ties = 0;
    let mut hits = 0;
    let bb = mesh.bounds();
    let scale = bb.min.abs().max(bb.max.abs()).max_element();
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(
            x.is_hit(),
            y.is_hit(),
            "{name} ray {i}: embree hit {} bvh hit {} ({:?})",
            x.is_hit(),
            y.is_hit(),
            rays[i].ray
        );
        if !x.is_hit() {
            continue;
        }
        hits += 1;
        let (te, tb) = (x.ray.tfar, y.ray.tfar);
        // Relative tolerance, plus a few ulps of the coordinates for rays starting very close
        // to the surface they hit.
        let close = (te - tb).abs() <= 1e-4 * te.abs().max(tb.abs()) + 1e-6 * scale;
        assert!(
            close,
            "{name} ray {i}: t {te} vs {tb} (prims {} {})",
            x.hit.prim_id, y.hit.prim_id
        );
        assert_eq!(y.hit.geom_id, 0);
        if x.hit.prim_id != y.hit.prim_id {
            // A tie: the same distance (checked above) on a triangle that shares a vertex
            // with ours (a ray through a shared edge: Embree's test is not watertight and may
            // pick the other side), or that our own test also hits at that distance
            // (coplanar duplicates).
            let tx = mesh.triangle(x.hit.prim_id as usize);
            let ty = mesh.triangle(y.hit.prim_id as usize);
            let shares = tx.iter().any(|p| ty.contains(p));
            let t = t_on(mesh, &rays[i].ray, x.hit.prim_id);
            assert!(
                shares || t.is_some_and(|t| (t - tb).abs() <= 1e-4 * tb.abs() + 1e-6 * scale),
                "{name} ray {i}: prim {} vs {} is not a tie",
                x.hit.prim_id,
                y.hit.prim_id
            );
            ties += 1;
            continue;
        }
        // Same orientation of the geometric normal, and the same barycentrics.
        let (ne, nb) = (x.hit.ng(), y.hit.ng());
        assert!(
            ne.normalize().dot(nb.normalize()) > 0.9999,
            "{name} ray {i}: ng {ne} vs {nb}"
        );
        // Same hit point from the barycentrics (u weights vertex 1, v vertex 2). Compared
        // in 3D: on slivers the barycentrics themselves are ill-conditioned.
        let [p0, p1, p2] = mesh.triangle(x.hit.prim_id as usize);
        let at = |u: f32, v: f32| p0 + (p1 - p0) * u + (p2 - p0) * v;
        let (pe, pb) = (at(x.hit.u, x.hit.v), at(y.hit.u, y.hit.v));
        let size = (p1 - p0)
            .length()
            .max((p2 - p0).length())
            .max((p2 - p1).length());
        assert!(
            (pe - pb).length() <= 1e-3 * size + 1e-4 * tb + 1e-6 * scale,
            "{name} ray {i}: uv {} {} vs {} {}",
            x.hit.u,
            x.hit.v,
            y.hit.u,
            y.hit.v
        );
    }
    eprintln!("{name}: {} rays, {hits} hits, {ties} ties", rays.len());
    // The conference room has many coplanar duplicate faces: about 1% of rays aimed at its
    // triangles end on two triangles at the same distance.
    assert!(
        ties * 50 <= rays.len().max(50),
        "{name}: too many ties ({ties})"
    );
    assert!(hits > 0);
    ties
}

fn occlusion_agree(name: &str, mesh: &Mesh, rays: &[RayHit]) {
    let dev = Device::new().expect("embree device");
    let emb = EmbreeBackend::new(&dev, mesh, EmbreeMode::Single).expect("embree scene");
    let single = BvhBackend::new(mesh, BvhMode::Single);
    // Shadow rays of finite length: half the distance to a random point.
    let mut rng = Rng::new(5);
    let shadow: Vec<Ray> = rays
        .iter()
        .map(|r| {
            let mut s = r.ray;
            s.tfar = rng.range(0.0, 2.0) * mesh.bounds().extent().length() * 0.3;
            s
        })
        .collect();
    let mut a = shadow.clone();
    let mut b = shadow.clone();
    let mut c = shadow.clone();
    emb.occluded(&mut a, StreamKind::Unordered);
    single.occluded(&mut b, StreamKind::Unordered);
    let mut cnt = Counters::default();
    single
        .bvh()
        .occluded_cluster::<false>(&mut c, &WalkParams::default(), &mut cnt);
    let mut blocked = 0;
    let mut disagree = 0;
    for i in 0..a.len() {
        assert_eq!(
            b[i].tfar.to_bits(),
            c[i].tfar.to_bits(),
            "{name} shadow {i}: cluster vs single"
        );
        if a[i].is_occluded() != b[i].is_occluded() {
            // Only at the very end of the interval may rounding differ.
            let mut rh = RayHit::new(shadow[i]);
            rh.ray.tfar = f32::INFINITY;
            single.bvh().intersect1(&mut rh);
            assert!(
                (rh.ray.tfar - shadow[i].tfar).abs() <= 1e-4 * shadow[i].tfar,
                "{name} shadow {i}: embree {} bvh {}",
                a[i].is_occluded(),
                b[i].is_occluded()
            );
            disagree += 1;
        }
        blocked += a[i].is_occluded() as usize;
    }
    eprintln!(
        "{name}: {} shadow rays, {blocked} blocked, {disagree} boundary cases",
        a.len()
    );
    assert!(blocked > 0 && blocked < a.len());
}

/// [`agree`] on `n` random rays ([`random_rays`] with `seed`), which it returns.
fn random_agree(name: &str, mesh: &Mesh, n: usize, seed: u64) -> Vec<RayHit> {
    let rays = random_rays(mesh, n, seed);
    agree(name, mesh, &rays);
    rays
}

/// [`agree`] on `n` bounce rays ([`bounce_rays`] with `seed`), which it returns.
fn bounce_agree(name: &str, mesh: &Mesh, n: usize, seed: u64) -> Vec<RayHit> {
    let bvh = Bvh::build(mesh);
    let rays = bounce_rays(&bvh, mesh, n, seed);
    agree(&format!("{name} bounce"), mesh, &rays);
    rays
}

/// [`random_agree`] on `n` random rays (`seed`), then [`bounce_agree`] on 10 000 bounce rays
/// (`seed + 1`) and [`occlusion_agree`] on those.
fn agree_with_bounces(name: &str, mesh: &Mesh, n: usize, seed: u64) {
    random_agree(name, mesh, n, seed);
    let b = bounce_agree(name, mesh, 10_000, seed + 1);
    occlusion_agree(name, mesh, &b);
}

#[test]
fn agree_soup() {
    let m = soup(30_000, 11);
    let rays = random_agree("soup", &m, 15_000, 12);
    occlusion_agree("soup", &m, &rays[..10_000]);
}

#[test]
fn agree_cornell() {
    let m = shared_scene("CornellBox.zip", "CornellBox-Original.obj");
    agree_with_bounces("cornell", &m, 20_000, 13);
    let m = shared_scene("CornellBox.zip", "CornellBox-Sphere.obj");
    random_agree("cornell sphere", &m, 10_000, 15);
}

#[test]
fn agree_bunny() {
    let m = shared_scene("bunny.zip", "bunny.obj");
    let rays = random_agree("bunny", &m, 15_000, 16);
    bounce_agree("bunny", &m, 10_000, 17);
    occlusion_agree("bunny", &m, &rays[..10_000]);
}

#[test]
fn agree_conference() {
    let m = shared_scene("conference.zip", "conference.obj");
    agree_with_bounces("conference", &m, 20_000, 18);
}

/// A copy of `rays` walked by `walk` in chunks of `per`.
/// A closest-hit walk of a chunk of rays.
type HitWalk<'a> = dyn Fn(&mut [RayHit]) + 'a;
/// An occlusion walk of a chunk of rays.
type ShadowWalk<'a> = dyn Fn(&mut [Ray]) + 'a;

fn in_chunks<T: Clone>(rays: &[T], per: usize, mut walk: impl FnMut(&mut [T])) -> Vec<T> {
    let mut out = rays.to_vec();
    for ch in out.chunks_mut(per) {
        walk(ch);
    }
    out
}

fn bits(r: &RayHit) -> [u32; 9] {
    [
        r.ray.tfar.to_bits(),
        r.hit.prim_id,
        r.hit.geom_id,
        r.hit.u.to_bits(),
        r.hit.v.to_bits(),
        r.hit.ng_x.to_bits(),
        r.hit.ng_y.to_bits(),
        r.hit.ng_z.to_bits(),
        r.hit.inst_id,
    ]
}

fn cluster_equals_single(name: &str, mesh: &Mesh, rays: &[RayHit], per: usize) {
    let bvh = Bvh::build(mesh);
    let mut s = rays.to_vec();
    let mut c = Counters::default();
    bvh.intersect_rays::<true>(&mut s, &mut c);
    for fallback in [1usize, 8, 64] {
        let params = WalkParams { fallback };
        let mut k = rays.to_vec();
        let mut cc = Counters::default();
        for ch in k.chunks_mut(per) {
            bvh.intersect_cluster::<true>(ch, &params, &mut cc);
        }
        for i in 0..rays.len() {
            assert_eq!(
                bits(&s[i]),
                bits(&k[i]),
                "{name} ray {i} (fallback {fallback})"
            );
        }
        eprintln!(
            "{name} fallback {fallback}: fetches/ray single {:.2} cluster {:.2}, tris/ray {:.2} vs {:.2}",
            c.node_fetches as f64 / c.rays as f64,
            cc.node_fetches as f64 / cc.rays as f64,
            c.triangles_tested as f64 / c.rays as f64,
            cc.triangles_tested as f64 / cc.rays as f64
        );
        assert_eq!(cc.rays, c.rays);
    }
}

/// [`cluster_equals_single`] on 40 clusters of `per` rays within cones of `cone` radians
/// ([`cluster_rays`] with `seed`), traced `per` rays a cluster.
fn clusters_equal_single(name: &str, mesh: &Mesh, per: usize, cone: f32, seed: u64) {
    let bvh = Bvh::build(mesh);
    let rays = cluster_rays(&bvh, mesh, 40, per, cone, seed);
    cluster_equals_single(&format!("{name} clustered"), mesh, &rays, per);
}

#[test]
fn cluster_matches_single() {
    let m = soup(50_000, 21);
    clusters_equal_single("soup", &m, 256, 0.05, 22);
    cluster_equals_single("soup incoherent", &m, &random_rays(&m, 8_000, 23), 512);
    let m = shared_scene("bunny.zip", "bunny.obj");
    clusters_equal_single("bunny", &m, 256, 0.05, 24);
    cluster_equals_single("bunny incoherent", &m, &random_rays(&m, 8_000, 25), 1000);
    let m = shared_scene("CornellBox.zip", "CornellBox-Original.obj");
    clusters_equal_single("cornell", &m, 128, 0.1, 26);
}

#[test]
fn backend_modes_agree() {
    let m = soup(20_000, 31);
    let single = BvhBackend::new(&m, BvhMode::Single);
    let cluster = BvhBackend::new(&m, BvhMode::Cluster).with_counters(true);
    let rays = cluster_rays(single.bvh(), &m, 20, 200, 0.05, 32);
    for kind in [
        StreamKind::Cluster,
        StreamKind::Primary,
        StreamKind::Unordered,
    ] {
        let mut a = rays.clone();
        let mut b = rays.clone();
        single.intersect(&mut a, kind);
        cluster.intersect(&mut b, kind);
        assert!(a.iter().zip(&b).all(|(x, y)| bits(x) == bits(y)));
        let mut c = rays.clone();
        cluster.intersect_cluster(&mut c);
        assert!(a.iter().zip(&c).all(|(x, y)| bits(x) == bits(y)));
    }
    let st = cluster.stats().expect("counting on");
    assert_eq!(st.rays, 6 * rays.len() as u64);
    assert!(st.node_fetches > 0 && st.triangles_tested > 0);
    cluster.reset_stats();
    assert_eq!(cluster.stats().map(|s| s.rays), Some(0));
    assert_eq!(single.stats(), None);
    assert_eq!(BvhMode::parse("single"), Some(BvhMode::Single));
    assert_eq!(
        BvhMode::parse(BvhMode::Cluster.as_str()),
        Some(BvhMode::Cluster)
    );
    assert_eq!(BvhMode::parse("x"), None);
}

/// Rays with NaN, infinite, zero and tiny components, odd `tnear`/`tfar`, and axis-parallel
/// rays starting exactly on box planes.
fn odd_rays(m: &Mesh) -> Vec<RayHit> {
    let mut rays = Vec::new();
    let vals = [
        0.0f32,
        -0.0,
        0.5,
        -1.0,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e-30,
        1e30,
    ];
    let mut rng = Rng::new(42);
    for i in 0..2000 {
        let mut p = [0f32; 8];
        for x in &mut p {
            *x = if rng.below(3) == 0 {
                vals[rng.below(vals.len())]
            } else {
                rng.range(-0.5, 1.5)
            };
        }
        let tnear = if i % 5 == 0 { p[6].abs() } else { 0.0 };
        let tfar = if i % 7 == 0 { p[7] } else { f32::INFINITY };
        rays.push(RayHit::new(Ray::new(
            Vec3::new(p[0], p[1], p[2]),
            Vec3::new(p[3], p[4], p[5]),
            tnear,
            tfar,
            i,
        )));
    }
    // Axis-parallel rays starting exactly on box planes.
    for t in 0..200 {
        let [a, _, _] = m.triangle(t);
        for d in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
            rays.push(RayHit::new(Ray::new(a - d * 0.5, d, 0.0, f32::INFINITY, 0)));
        }
    }
    rays
}

#[test]
fn nan_and_odd_rays() {
    let m = soup(5_000, 41);
    let bvh = Bvh::build(&m);
    let rays = odd_rays(&m);
    let mut a = rays.clone();
    let mut b = rays.clone();
    let mut c = Counters::default();
    bvh.intersect_rays::<false>(&mut a, &mut c);
    bvh.intersect_rays::<false>(&mut b, &mut c);
    let mut k = rays.clone();
    bvh.intersect_cluster::<false>(&mut k, &WalkParams::default(), &mut c);
    for i in 0..rays.len() {
        assert_eq!(bits(&a[i]), bits(&b[i]));
        assert_eq!(bits(&a[i]), bits(&k[i]), "ray {i} {:?}", rays[i].ray);
    }
    let mut s: Vec<Ray> = rays.iter().map(|r| r.ray).collect();
    let mut s2 = s.clone();
    bvh.occluded_rays::<false>(&mut s, &mut c);
    bvh.occluded_cluster::<false>(&mut s2, &WalkParams::default(), &mut c);
    for i in 0..s.len() {
        assert_eq!(s[i].tfar.to_bits(), s2[i].tfar.to_bits());
    }
}

/// The last-occluder cache (the previous blocker tested first) never changes an answer:
/// coherent shadow rays in cluster order, with lengths that sometimes stop short of the cached
/// occluder, give exactly `occluded1`'s per-ray answers (a fresh call, no cache) in both the
/// single-ray stream and the cluster walk.
#[test]
fn last_occluder_cache_never_changes_an_answer() {
    let mesh = soup(20_000, 3);
    let bvh = Bvh::build(&mesh);
    let r = mesh.bounds().extent().length();
    let mut rng = Rng::new(9);
    let mut rays: Vec<Ray> = cluster_rays(&bvh, &mesh, 60, 64, 0.05, 4)
        .into_iter()
        .map(|rh| {
            let mut s = rh.ray;
            // Short and long rays mixed within a cluster: the cached blocker of a long ray
            // may lie beyond a short one's end.
            s.tfar = if rng.f() < 0.5 {
                rng.range(0.0, 0.05) * r
            } else {
                r
            };
            s
        })
        .collect();
    // Half the clusters in reverse, so consecutive clusters also differ.
    for (k, c) in rays.chunks_mut(64).enumerate() {
        if k % 2 == 1 {
            c.reverse();
        }
    }
    let fresh: Vec<bool> = rays
        .iter()
        .map(|s| {
            let mut s = *s;
            bvh.occluded1(&mut s);
            s.is_occluded()
        })
        .collect();
    let mut a = rays.clone();
    let mut c = Counters::default();
    bvh.occluded_rays::<false>(&mut a, &mut c);
    let mut b = rays.clone();
    for ch in b.chunks_mut(64) {
        bvh.occluded_cluster::<false>(ch, &WalkParams::default(), &mut c);
    }
    let blocked = fresh.iter().filter(|&&x| x).count();
    for i in 0..rays.len() {
        assert_eq!(a[i].is_occluded(), fresh[i], "single-ray stream, ray {i}");
        assert_eq!(b[i].is_occluded(), fresh[i], "cluster walk, ray {i}");
    }
    assert!(
        blocked > rays.len() / 10 && blocked < rays.len() * 9 / 10,
        "{blocked} of {} blocked",
        rays.len()
    );
}

/// The answer must not depend on the order the tree is walked in. A box's computed entry
/// distance can exceed the computed `t` of a hit on its face; culling boxes against the
/// closest hit itself then made the single-ray walk and the cluster walk (which visit
/// children in different orders) disagree on a few conference-room rays in 100k (the
/// culling bound is now widened, `bvh::cull_bound`).
#[test]
fn walk_order_never_changes_a_closest_hit() {
    let m = shared_scene("conference.zip", "conference.obj");
    let bvh = Bvh::build(&m);
    let mut rays = bounce_rays(&bvh, &m, 60_000, 41);
    rays.extend(random_rays(&m, 40_000, 42));
    sort_clustered(&mut rays, m.bounds(), 4, 3);
    cluster_equals_single("conference bounce+random", &m, &rays, 512);
}

/// Watertightness: a jittered height field of 2 x 64 x 64 triangles, rays from above aimed
/// exactly at its shared vertices and at points of its shared edges, with origins far off and
/// nearby. Every such ray passes inside the field's outline, so every one must hit (a test that
/// is not watertight lets some slip between the triangles of a vertex or an edge), and closest
/// hit and any hit must say the same.
#[test]
fn rays_through_shared_vertices_and_edges_never_slip_through() {
    let n = 64usize;
    let mut g = 0x9e3779b97f4a7c15u64;
    let mut rnd = || {
        g = g
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (g >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            // Jitter inside the cell, so the grid's vertices are not on round coordinates.
            let (jx, jy) = if i % n == 0 || j % n == 0 {
                (0.0, 0.0)
            } else {
                (0.4 * (rnd() - 0.5), 0.4 * (rnd() - 0.5))
            };
            positions.push([10.0 + i as f32 + jx, -7.0 + j as f32 + jy, 3.0 * rnd()]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut indices = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Alternate the diagonal, so vertices have different fans.
            if (i + j) % 2 == 0 {
                indices.extend([[a, b, c], [a, c, d]]);
            } else {
                indices.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    let mesh = Mesh {
        material_ids: vec![0; indices.len()],
        positions,
        normals: None,
        uvs: None,
        indices,
        instancing: Default::default(),
    };
    // The rays continue the mesh's random sequence (as before the test ran per ISA).
    let g0 = g;
    for isa in Isa::all_available() {
        let bvh = Bvh::build(&mesh).with_isa(isa).expect("available");
        let misses = slip_through(&mesh, &bvh, n, &id, g0);
        assert_eq!(misses, 0, "{isa}: {misses} rays slipped through the field");
    }
}

/// The rays of [`rays_through_shared_vertices_and_edges_never_slip_through`] on `bvh` (the
/// same rays on every call): how many miss.
fn slip_through(
    mesh: &Mesh,
    bvh: &Bvh,
    n: usize,
    id: &dyn Fn(usize, usize) -> u32,
    mut g: u64,
) -> usize {
    let mut rnd = || {
        g = g
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (g >> 40) as f32 / (1u64 << 24) as f32
    };
    let (mut rays, mut misses) = (0, 0);
    for j in 1..n {
        for i in 1..n {
            let at = |i: usize, j: usize| Vec3::from(mesh.positions[id(i, j) as usize]);
            let (p, q, r) = (at(i, j), at(i + 1, j), at(i, j + 1));
            // The vertex itself and points of the edges leaving it.
            let s = rnd();
            for target in [p, p + (q - p) * s, p + (r - p) * s] {
                for k in 0..3 {
                    let lift = [50.0, 1e4, 0.5][k];
                    let o =
                        target + Vec3::new(lift * (rnd() - 0.5), lift * (rnd() - 0.5), 3.0 + lift);
                    let ray = Ray::new(o, target - o, 0.0, f32::INFINITY, 0);
                    let mut rh = RayHit::new(ray);
                    bvh.intersect1(&mut rh);
                    let mut occ = ray;
                    bvh.occluded1(&mut occ);
                    assert_eq!(
                        rh.is_hit(),
                        occ.tfar == f32::NEG_INFINITY,
                        "closest and any hit disagree on a ray at {target}"
                    );
                    rays += 1;
                    misses += !rh.is_hit() as usize;
                }
            }
        }
    }
    assert!(rays > 30_000, "only {rays} rays");
    misses
}

/// Hits of `rays` on `bvh`: single-ray closest hits, the cluster walk's (chunks of `per`), and
/// both occlusion walks on rays cut to half the distance to the closest hit or to `reach`.
fn all_answers(bvh: &Bvh, rays: &[RayHit], per: usize, reach: f32) -> Vec<[u32; 9]> {
    let mut c = Counters::default();
    let params = WalkParams::default();
    let mut single = rays.to_vec();
    bvh.intersect_rays::<false>(&mut single, &mut c);
    let mut cluster = rays.to_vec();
    for ch in cluster.chunks_mut(per) {
        bvh.intersect_cluster::<true>(ch, &params, &mut c);
    }
    let mut shadow: Vec<Ray> = rays
        .iter()
        .zip(&single)
        .enumerate()
        .map(|(i, (r, h))| {
            let mut s = r.ray;
            s.tfar = if i % 2 == 0 && h.is_hit() {
                h.ray.tfar * 0.5
            } else {
                reach
            };
            s
        })
        .collect();
    let mut shadow_c = shadow.clone();
    bvh.occluded_rays::<false>(&mut shadow, &mut c);
    for ch in shadow_c.chunks_mut(per) {
        bvh.occluded_cluster::<false>(ch, &params, &mut c);
    }
    let mut out: Vec<[u32; 9]> = single.iter().chain(&cluster).map(bits).collect();
    out.extend(
        shadow
            .iter()
            .chain(&shadow_c)
            .map(|s| [s.tfar.to_bits(), 0, 0, 0, 0, 0, 0, 0, 0]),
    );
    out
}

/// Every instruction set this CPU runs gives the same answers, bit for bit (t, prim_id,
/// u, v, ng, and occlusion), in single-ray and cluster walks, on the ray sets of the tests
/// above: random and bounce rays on the soup, the Cornell box, the bunny and the conference
/// room, clustered rays, and the odd rays of `nan_and_odd_rays`'s kind.
#[test]
fn every_isa_gives_the_same_hits() {
    let isas = Isa::all_available();
    eprintln!("instruction sets: {isas:?}");
    let mut sets: Vec<(&str, Mesh, Vec<RayHit>, usize)> = Vec::new();
    let m = soup(30_000, 11);
    let b = Bvh::build(&m);
    let mut r = random_rays(&m, 15_000, 12);
    r.extend(cluster_rays(&b, &m, 40, 256, 0.05, 22));
    r.extend(odd_rays(&m));
    sets.push(("soup", m, r, 256));
    for (zip, obj, seed) in [
        ("CornellBox.zip", "CornellBox-Original.obj", 13),
        ("bunny.zip", "bunny.obj", 16),
        ("conference.zip", "conference.obj", 18),
    ] {
        let m = shared_scene(zip, obj);
        let b = Bvh::build(&m);
        let mut r = random_rays(&m, 15_000, seed);
        r.extend(bounce_rays(&b, &m, 10_000, seed + 1));
        sort_clustered(&mut r, m.bounds(), 4, 3);
        sets.push((obj, m, r, 512));
    }
    for (name, m, rays, per) in &sets {
        let bvh = Bvh::build(m);
        let reach = m.bounds().extent().length();
        let want = all_answers(
            &bvh.clone().with_isa(Isa::Baseline).expect("baseline"),
            rays,
            *per,
            reach,
        );
        let hits = want[..rays.len()]
            .iter()
            .filter(|b| b[1] != u32::MAX)
            .count();
        assert!(hits > rays.len() / 10, "{name}: only {hits} hits");
        for &isa in &isas {
            let got = all_answers(
                &bvh.clone().with_isa(isa).expect("available"),
                rays,
                *per,
                reach,
            );
            for (i, (w, g)) in want.iter().zip(&got).enumerate() {
                assert_eq!(w, g, "{name}, {isa} vs baseline: answer {i}");
            }
        }
        eprintln!("{name}: {} rays, {hits} hits, same on {isas:?}", rays.len());
    }
}

/// A hit filter for the tests: a checkerboard over each triangle's barycentrics (six by six
/// cells, shifted by the triangle's index), about half of every triangle a hole.
#[derive(Debug)]
struct Checker;

impl clustray::ray::HitFilter for Checker {
    fn rejects(&self, prim: u32, u: f32, v: f32) -> bool {
        ((u * 6.0) as u32 + (v * 6.0) as u32 + prim) % 2 == 1
    }
}

/// Alpha cut-outs in the BVH's leaves, on every instruction set this CPU runs and in every
/// walk (single-ray, cluster, from a ray class's entry cut; closest hit and occlusion): each
/// answer is the brute-force one, every triangle tested alone (whose `t`, `u`, `v` are those
/// of the whole tree bit for bit) with its rejected hits dropped, the closest kept hit taken
/// (lower `prim_id` on a tie), and a ray occluded iff a kept hit lies within its `tfar`. The
/// soup's leaves hold up to eight triangles, so both the four- and the eight-lane leaf tests
/// run, and the last-occluder cache does too.
#[test]
fn alpha_filter_is_exact_on_every_isa_and_walk() {
    use clustray::ray::HitFilter;
    let mesh = soup(400, 21);
    let plain = Bvh::build(&mesh);
    let mut rays = random_rays(&mesh, 3000, 22);
    rays.extend(cluster_rays(&plain, &mesh, 12, 128, 0.05, 23));
    // Brute force: every triangle alone, unfiltered, each ray to infinity.
    let mut cands: Vec<Vec<(f32, u32, f32, f32)>> = vec![Vec::new(); rays.len()];
    for k in 0..mesh.triangle_count() {
        let one = one_triangle(&mesh, k);
        let mut h = rays.clone();
        Bvh::build(&one).intersect_rays::<false>(&mut h, &mut Counters::default());
        for (i, r) in h.iter().enumerate() {
            if r.is_hit() {
                cands[i].push((r.ray.tfar, k as u32, r.hit.u, r.hit.v));
            }
        }
    }
    let kept = |i: usize| {
        cands[i]
            .iter()
            .filter(|&&(_, p, u, v)| !Checker.rejects(p, u, v))
    };
    // (t, prim, u, v) of the closest kept hit of each ray.
    let want: Vec<Option<(f32, u32, f32, f32)>> = (0..rays.len())
        .map(|i| {
            kept(i)
                .copied()
                .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
        })
        .collect();
    let holes = (0..rays.len())
        .filter(|&i| {
            let first = cands[i].iter().min_by(|x, y| x.0.total_cmp(&y.0));
            first.is_some_and(|f| Checker.rejects(f.1, f.2, f.3))
        })
        .count();
    let hits = want.iter().flatten().count();
    assert!(
        holes > 300 && hits > 1000,
        "{holes} rays through a hole, {hits} hits"
    );
    // Shadow rays: to half the kept hit, past it, or to the bounds' size.
    let reach = mesh.bounds().extent().length();
    let shadow: Vec<Ray> = rays
        .iter()
        .zip(&want)
        .enumerate()
        .map(|(i, (r, w))| {
            let mut s = r.ray;
            s.tfar = match (i % 3, w) {
                (0, Some(w)) => w.0 * 0.5,
                (1, Some(w)) => w.0 * 1.5,
                _ => reach,
            };
            s
        })
        .collect();
    let blocked: Vec<bool> = shadow
        .iter()
        .enumerate()
        .map(|(i, s)| kept(i).any(|&(t, ..)| t <= s.tfar))
        .collect();
    let check_hits = |what: &str, got: &[RayHit]| {
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            let g = g.is_hit().then(|| {
                (
                    g.ray.tfar.to_bits(),
                    g.hit.prim_id,
                    g.hit.u.to_bits(),
                    g.hit.v.to_bits(),
                )
            });
            let w = w.map(|(t, p, u, v)| (t.to_bits(), p, u.to_bits(), v.to_bits()));
            assert_eq!(g, w, "{what}: ray {i}");
        }
    };
    let check_blocked = |what: &str, got: &[Ray]| {
        for (i, (g, &w)) in got.iter().zip(&blocked).enumerate() {
            assert_eq!(g.is_occluded(), w, "{what}: shadow ray {i}");
        }
    };
    let per = 128;
    let params = WalkParams::default();
    for isa in Isa::all_available() {
        let mut bvh = plain.clone().with_isa(isa).expect("available");
        bvh.set_hit_filter(Some(std::sync::Arc::new(Checker)));
        // Each walk, closest hit and occlusion, on chunks of `per` rays (the single-ray
        // walks do not care); counts unused.
        let fresh = Counters::default;
        let walks: [(&str, &HitWalk, &ShadowWalk); 3] = [
            (
                "single",
                &|ch| bvh.intersect_rays::<false>(ch, &mut fresh()),
                &|ch| bvh.occluded_rays::<false>(ch, &mut fresh()),
            ),
            (
                "cluster",
                &|ch| bvh.intersect_cluster::<true>(ch, &params, &mut fresh()),
                &|ch| bvh.occluded_cluster::<false>(ch, &params, &mut fresh()),
            ),
            (
                "entry cut",
                &|ch| {
                    let plain_rays: Vec<Ray> = ch.iter().map(|r| r.ray).collect();
                    let cut = bvh.entry_cut(&plain_rays, 16);
                    bvh.intersect_from_cut::<false>(&cut, ch, &mut fresh());
                },
                &|ch| bvh.occluded_from_cut::<false>(&bvh.entry_cut(ch, 16), ch, &mut fresh()),
            ),
        ];
        for (walk, hit, occluded) in walks {
            check_hits(&format!("{isa} {walk}"), &in_chunks(&rays, per, hit));
            check_blocked(&format!("{isa} {walk}"), &in_chunks(&shadow, per, occluded));
        }
        eprintln!("{isa}: {hits} hits, {holes} rays through a hole: exact in every walk");
    }
}
