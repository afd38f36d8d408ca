//! Shared helpers of the BVH tests (included with `#[path]`; no tests of its own).
#![allow(dead_code)]

#[path = "bvh_util/cluster_key.rs"]
mod cluster_key;
#[path = "common/unzip.rs"]
mod unzip;
pub use cluster_key::cluster_key;

use clustray::bvh::Bvh;
use clustray::ray::{Ray, RayHit};
use clustray::scene::{load_obj, LoadOptions, Mesh};
use glam::Vec3;

/// A small deterministic PRNG (PCG32).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        let mut r = Rng(seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407));
        r.next_u32();
        r
    }
    pub fn next_u32(&mut self) -> u32 {
        let old = self.0;
        self.0 = old
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }
    /// Uniform in [0, 1).
    pub fn f(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }
    pub fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f()
    }
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u32() as u64 * n as u64) >> 32) as usize
    }
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
    /// Cosine-distributed direction around `n`.
    pub fn cosine(&mut self, n: Vec3) -> Vec3 {
        let (t, b) = n.any_orthonormal_pair();
        let r = self.f().sqrt();
        let phi = 2.0 * std::f32::consts::PI * self.f();
        let z = (1.0 - r * r).max(0.0).sqrt();
        (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
    }
    /// Direction within `half_angle` radians of `axis`.
    pub fn cone(&mut self, axis: Vec3, half_angle: f32) -> Vec3 {
        let (t, b) = axis.any_orthonormal_pair();
        let cos_max = half_angle.cos();
        let z = self.range(cos_max, 1.0);
        let s = (1.0 - z * z).max(0.0).sqrt();
        let phi = 2.0 * std::f32::consts::PI * self.f();
        (t * (s * phi.cos()) + b * (s * phi.sin()) + axis * z).normalize()
    }
}

/// A soup of `n` random triangles in the unit cube, sizes spread over two decades.
pub fn soup(n: usize, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = Mesh::default();
    for t in 0..n {
        let c = Vec3::new(rng.f(), rng.f(), rng.f());
        let s = 0.002 * 10f32.powf(rng.range(0.0, 2.0));
        for _ in 0..3 {
            let p = c + rng.unit() * s;
            m.positions.push(p.into());
        }
        let b = 3 * t as u32;
        m.indices.push([b, b + 1, b + 2]);
        m.material_ids.push(0);
    }
    m
}

/// Loads `obj` from the shared scene archive `zip` (unpacked once, `common/unzip.rs`).
pub fn shared_scene(zip: &str, obj: &str) -> Mesh {
    let path = unzip::shared_scene_dir(zip.trim_end_matches(".zip")).join(obj);
    load_obj(&path, &LoadOptions::default())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
        .mesh
}

/// Random rays over a mesh: half uniform (origin in the inflated bounds, any direction),
/// half aimed from a random origin at a random point of a random triangle.
pub fn random_rays(mesh: &Mesh, n: usize, seed: u64) -> Vec<RayHit> {
    let mut rng = Rng::new(seed);
    let b = mesh.bounds();
    let e = b.extent() * 0.1 + Vec3::splat(1e-3);
    let (lo, hi) = (b.min - e, b.max + e);
    (0..n)
        .map(|i| {
            let o = Vec3::new(
                rng.range(lo.x, hi.x),
                rng.range(lo.y, hi.y),
                rng.range(lo.z, hi.z),
            );
            let d = if i % 2 == 0 {
                rng.unit()
            } else {
                let t = rng.below(mesh.triangle_count());
                let [a, bb, c] = mesh.triangle(t);
                let (mut u, mut v) = (rng.f(), rng.f());
                if u + v > 1.0 {
                    u = 1.0 - u;
                    v = 1.0 - v;
                }
                let p = a + (bb - a) * u + (c - a) * v;
                (p - o).try_normalize().unwrap_or(Vec3::X)
            };
            RayHit::new(Ray::new(o, d, 0.0, f32::INFINITY, i as u32))
        })
        .collect()
}

/// Diffuse-bounce rays: primary rays from a point outside the bounds hit the mesh; from
/// each hit a cosine-distributed ray leaves the side facing the camera ray.
pub fn bounce_rays(bvh: &Bvh, mesh: &Mesh, n: usize, seed: u64) -> Vec<RayHit> {
    let mut rng = Rng::new(seed);
    let b = mesh.bounds();
    let c = b.center();
    let r = b.extent().length();
    let mut out = Vec::with_capacity(n);
    let mut tries = 0;
    while out.len() < n && tries < 20 * n {
        tries += 1;
        // Camera somewhere inside the bounds' central region, looking anywhere.
        let o = c + Vec3::new(
            rng.range(-0.3, 0.3),
            rng.range(-0.3, 0.3),
            rng.range(-0.3, 0.3),
        ) * r
            * 0.5;
        let d = rng.unit();
        let mut rh = RayHit::new(Ray::new(o, d, 0.0, f32::INFINITY, 0));
        bvh.intersect1(&mut rh);
        if !rh.is_hit() {
            continue;
        }
        let p = o + d * rh.ray.tfar;
        let mut ng = rh.hit.ng().normalize_or_zero();
        if ng == Vec3::ZERO {
            continue;
        }
        if ng.dot(d) > 0.0 {
            ng = -ng;
        }
        let dir = rng.cosine(ng);
        let org = p + ng * (1e-4 * r);
        out.push(RayHit::new(Ray::new(
            org,
            dir,
            0.0,
            f32::INFINITY,
            out.len() as u32,
        )));
    }
    out
}

/// Clustered rays: `clusters` groups of `per` rays, origins within `spread` of a surface
/// point, directions within `cone` radians of a common axis.
pub fn cluster_rays(
    bvh: &Bvh,
    mesh: &Mesh,
    clusters: usize,
    per: usize,
    cone: f32,
    seed: u64,
) -> Vec<RayHit> {
    let mut rng = Rng::new(seed);
    let seeds = bounce_rays(bvh, mesh, clusters, seed ^ 0x5eed);
    let r = mesh.bounds().extent().length();
    let mut out = Vec::with_capacity(clusters * per);
    for s in &seeds {
        let axis = s.ray.dir();
        for _ in 0..per {
            let o = s.ray.org() + rng.unit() * (0.005 * r * rng.f());
            let d = rng.cone(axis, cone);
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

/// Sorts rays by (quantised direction, Morton code of the quantised origin): a quick
/// clustering order for measurements.
pub fn sort_clustered(
    rays: &mut [RayHit],
    bounds: clustray::scene::Aabb,
    dir_cells: u32,
    org_bits: u32,
) {
    rays.sort_by_cached_key(|rh| {
        let d = rh.ray.dir().normalize_or_zero();
        cluster_key(d, rh.ray.org(), &bounds, dir_cells, org_bits)
    });
}
