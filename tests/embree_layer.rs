//! The safe Embree layer on hand-built geometry with known answers.

use clustray::embree::{
    BuildQuality, Device, PacketWidth, SceneBuilder, SceneFlags, StreamFlag, Submission,
    EMBREE_MAJOR, HAS_STREAMS,
};
use clustray::ray::{Ray, RayHit, INVALID_ID};
use glam::Vec3;

/// Two parallel unit squares facing +z, at z = 0 and z = 2 (four triangles).
fn two_squares() -> clustray::embree::Scene {
    let dev = Device::new().unwrap();
    let mut b = SceneBuilder::new(&dev, BuildQuality::High, SceneFlags::default()).unwrap();
    let mut pos = Vec::new();
    let mut idx = Vec::new();
    for z in [0.0f32, 2.0] {
        let base = pos.len() as u32;
        pos.extend([
            [-1.0, -1.0, z],
            [1.0, -1.0, z],
            [1.0, 1.0, z],
            [-1.0, 1.0, z],
        ]);
        idx.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    }
    assert_eq!(b.attach_triangles(&pos, &idx).unwrap(), 0);
    b.commit().unwrap()
}

#[test]
fn closest_hit_miss_and_interval_limits() {
    let s = two_squares();
    // From z = -3 along +z: closest hit at t = 3 on the first square.
    let mut r = RayHit::new(Ray::new(
        Vec3::new(0.2, 0.3, -3.0),
        Vec3::Z,
        0.0,
        f32::INFINITY,
        7,
    ));
    s.intersect1(&mut r);
    assert!(r.is_hit());
    assert!((r.ray.tfar - 3.0).abs() < 1e-6);
    assert!(r.hit.prim_id < 2);
    assert_eq!(r.hit.geom_id, 0);
    assert_eq!(r.ray.id, 7);
    // Normal is along z (unnormalised), barycentrics inside the triangle.
    assert!(r.hit.ng_x.abs() < 1e-6 && r.hit.ng_y.abs() < 1e-6 && r.hit.ng_z.abs() > 0.0);
    assert!(r.hit.u >= 0.0 && r.hit.v >= 0.0 && r.hit.u + r.hit.v <= 1.0);
    // tnear past the first square: the second one at t = 5.
    let mut r = RayHit::new(Ray::new(
        Vec3::new(0.2, 0.3, -3.0),
        Vec3::Z,
        3.5,
        f32::INFINITY,
        0,
    ));
    s.intersect1(&mut r);
    assert!(r.is_hit() && (r.ray.tfar - 5.0).abs() < 1e-6 && r.hit.prim_id >= 2);
    // tfar short of the first square: miss, record untouched.
    let mut r = RayHit::new(Ray::new(Vec3::new(0.2, 0.3, -3.0), Vec3::Z, 0.0, 2.5, 0));
    s.intersect1(&mut r);
    assert!(!r.is_hit() && r.ray.tfar == 2.5 && r.hit.prim_id == INVALID_ID);
    // Outside the squares: miss.
    let mut r = RayHit::new(Ray::new(
        Vec3::new(1.5, 0.0, -3.0),
        Vec3::Z,
        0.0,
        f32::INFINITY,
        0,
    ));
    s.intersect1(&mut r);
    assert!(!r.is_hit() && r.ray.tfar == f32::INFINITY);
    // Unnormalised direction: t in units of the direction.
    let mut r = RayHit::new(Ray::new(
        Vec3::new(0.0, 0.0, -3.0),
        Vec3::Z * 2.0,
        0.0,
        f32::INFINITY,
        0,
    ));
    s.intersect1(&mut r);
    assert!((r.ray.tfar - 1.5).abs() < 1e-6);
}

#[test]
fn occlusion_respects_the_interval() {
    let s = two_squares();
    let mut blocked = Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z, 0.0, 10.0, 0);
    s.occluded1(&mut blocked);
    assert!(blocked.is_occluded());
    let mut free = Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z, 0.0, 0.9, 0);
    s.occluded1(&mut free);
    assert!(!free.is_occluded() && free.tfar == 0.9);
    let mut between = Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::Z, 0.0, 1.0, 0);
    s.occluded1(&mut between);
    assert!(!between.is_occluded());
    let mut away = Ray::new(Vec3::new(0.0, 0.0, 0.5), -Vec3::Z, 0.0, 1.0, 0);
    s.occluded1(&mut away);
    assert!(away.is_occluded());
}

/// Deterministic pseudo-random numbers in [0, 1).
fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 40) as f32 / (1u64 << 24) as f32
}

#[test]
fn streams_equal_single_rays_ray_for_ray() {
    // A random triangle soup.
    let dev = Device::new().unwrap();
    let mut b = SceneBuilder::new(&dev, BuildQuality::Medium, SceneFlags::default()).unwrap();
    let mut st = 42u64;
    let mut pos = Vec::new();
    let mut idx = Vec::new();
    for t in 0..2000u32 {
        let c = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 10.0;
        for _ in 0..3 {
            pos.push((c + Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) - 0.5).to_array());
        }
        idx.push([3 * t, 3 * t + 1, 3 * t + 2]);
    }
    b.attach_triangles(&pos, &idx).unwrap();
    let s = b.commit().unwrap();
    let rays: Vec<RayHit> = (0..5000)
        .map(|i| {
            let o = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 10.0;
            let d = Vec3::new(lcg(&mut st) - 0.5, lcg(&mut st) - 0.5, lcg(&mut st) - 0.5);
            RayHit::new(Ray::new(o, d, 0.0, f32::INFINITY, i))
        })
        .collect();
    let mut single = rays.clone();
    single.iter_mut().for_each(|r| s.intersect1(r));
    assert!(single.iter().filter(|r| r.is_hit()).count() > 1000);
    // Every submission the linked Embree has: packets of 4, 8 and 16 (5000 rays fill every
    // packet; 4997 leave the last one short) with both hints, and Embree 3's streams.
    let mut hows = Vec::new();
    for flag in [StreamFlag::Coherent, StreamFlag::Incoherent] {
        for w in [PacketWidth::Four, PacketWidth::Eight, PacketWidth::Sixteen] {
            hows.push(Submission::packet(w, flag));
        }
        let stream = Submission::stream(flag);
        assert_eq!(stream.is_ok(), HAS_STREAMS, "{stream:?}");
        match stream {
            Ok(how) => hows.push(how),
            Err(e) => {
                let version = format!("Embree {EMBREE_MAJOR}");
                assert!(e.message.contains(&version), "{e}");
            }
        }
    }
    assert_eq!(hows.len(), if HAS_STREAMS { 8 } else { 6 });
    for how in hows {
        for n in [5000, 4997] {
            let mut traced = rays[..n].to_vec();
            s.intersect(&mut traced, how);
            for (a, b) in single.iter().zip(&traced) {
                assert_eq!(a.hit.prim_id, b.hit.prim_id, "ray {} {how:?}", a.ray.id);
                assert_eq!(a.ray.tfar, b.ray.tfar, "ray {} {how:?}", a.ray.id);
                assert_eq!((a.hit.u, a.hit.v), (b.hit.u, b.hit.v), "ray {}", a.ray.id);
                assert_eq!(a.hit.ng_x, b.hit.ng_x, "ray {} {how:?}", a.ray.id);
            }
            let mut occl: Vec<Ray> = rays[..n].iter().map(|r| r.ray).collect();
            s.occluded(&mut occl, how);
            for (a, b) in single.iter().zip(&occl) {
                assert_eq!(a.is_hit(), b.is_occluded(), "ray {} {how:?}", a.ray.id);
            }
        }
    }
    s.check().unwrap();
}

#[test]
fn embree_errors_come_back_as_err() {
    let dev = Device::new().unwrap();
    // REFIT is not a valid *scene* build quality: Embree reports an error through the callback.
    let err = SceneBuilder::new(&dev, BuildQuality::Refit, SceneFlags::default())
        .err()
        .expect("refit scene must be rejected");
    assert!(err.code.starts_with("RTC_ERROR_"), "{err}");
    assert!(err.message.contains("rtcSetSceneBuildQuality"), "{err}");
    eprintln!("{err}");
    // A bad device configuration.
    let err = Device::with_config("threads=abc,isa=nonsense").err();
    if let Some(e) = err {
        assert!(e.code.starts_with("RTC_ERROR"), "{e}");
    }
    // The device keeps working after an error.
    let mut b = SceneBuilder::new(&dev, BuildQuality::Low, SceneFlags::default()).unwrap();
    b.attach_triangles(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[[0, 1, 2]])
        .unwrap();
    b.commit().unwrap();
}

#[test]
fn scenes_are_shared_across_threads() {
    let s = std::sync::Arc::new(two_squares());
    let handles: Vec<_> = (0..4)
        .map(|k| {
            let s = s.clone();
            std::thread::spawn(move || {
                for i in 0..1000 {
                    let x = (i as f32 / 1000.0) * 1.8 - 0.9;
                    let mut r = RayHit::new(Ray::new(
                        Vec3::new(x, 0.1 * k as f32, -1.0),
                        Vec3::Z,
                        0.0,
                        f32::INFINITY,
                        0,
                    ));
                    s.intersect1(&mut r);
                    assert!((r.ray.tfar - 1.0).abs() < 1e-6);
                }
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
}
