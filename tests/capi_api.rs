//! The C ABI called from Rust, the way a C host calls it: handles, error codes and messages,
//! NULL and bad arguments, NaN rays, result order, concurrency, rendering.

mod common;

use clustray::capi::*;
use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};

fn cornell_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.obj")
}

fn last_message() -> String {
    // SAFETY: the message pointer is valid until this thread's next clustray call.
    unsafe { CStr::from_ptr(clustray_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

/// Panics with the code's name and the message unless `code` is `CLUSTRAY_OK`.
fn ok(code: clustray_error) {
    if code != CLUSTRAY_OK {
        // SAFETY: static string.
        let name = unsafe { CStr::from_ptr(clustray_error_name(code)) };
        panic!("{name:?}: {}", last_message());
    }
}

/// Owns a device handle.
struct Device(*mut clustray_device);
// SAFETY: devices are thread-safe (documented); the handle is just a pointer.
unsafe impl Send for Device {}
// SAFETY: as above.
unsafe impl Sync for Device {}

impl Device {
    fn new(backend: clustray_backend, threads: u32) -> Device {
        let mut d = null_mut();
        // SAFETY: valid out-pointer.
        ok(unsafe { clustray_device_new(backend, threads, &mut d) });
        assert!(!d.is_null());
        Device(d)
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: we own one reference.
        ok(unsafe { clustray_device_release(self.0) });
    }
}

/// Owns a scene handle.
struct Scene(*mut clustray_scene);
// SAFETY: scenes are immutable and thread-safe (documented).
unsafe impl Send for Scene {}
// SAFETY: as above.
unsafe impl Sync for Scene {}

impl Scene {
    /// `clustray_render` of this scene with `o` into `rgba` (its length passed as the buffer's),
    /// without layers or AOVs.
    ///
    /// # Safety
    /// The pointers in `o` (the cancel flag, the progress callback's data) are NULL or valid
    /// for the call.
    unsafe fn render_into(&self, o: &clustray_render_options, rgba: &mut [f32]) -> clustray_error {
        // SAFETY: a live scene; `rgba.len()` writable floats; layers and AOVs NULL; `o` by the
        // caller's contract.
        unsafe {
            clustray_render(
                self.0,
                o,
                rgba.as_mut_ptr(),
                rgba.len(),
                null_mut(),
                0,
                null_mut(),
                0,
            )
        }
    }

    fn obj(device: &Device, path: &Path) -> Scene {
        let p = CString::new(path.to_str().unwrap()).unwrap();
        let mut s = null_mut();
        // SAFETY: live device, NUL-terminated path, valid out-pointer.
        ok(unsafe { clustray_scene_new_from_obj(device.0, p.as_ptr(), &mut s) });
        Scene(s)
    }

    fn arrays(device: &Device, positions: &[f32], indices: &[u32]) -> Scene {
        let mut s = null_mut();
        // SAFETY: the slices hold 3 * n elements each.
        ok(unsafe {
            clustray_scene_new_from_arrays(
                device.0,
                positions.as_ptr(),
                positions.len() / 3,
                indices.as_ptr(),
                indices.len() / 3,
                &mut s,
            )
        });
        Scene(s)
    }

    fn trace(&self, rays: &[clustray_ray], order: clustray_order) -> Vec<clustray_hit> {
        let mut hits = vec![clustray_hit::default(); rays.len()];
        let opts = clustray_trace_options {
            order,
            cluster_angle_deg: 0.0,
            cluster_cells: 0,
            max_cluster: 0,
            seed: 7,
        };
        // SAFETY: arrays of rays.len() elements, live scene.
        ok(unsafe { clustray_trace(self.0, rays.as_ptr(), hits.as_mut_ptr(), rays.len(), &opts) });
        hits
    }

    fn occluded(&self, rays: &[clustray_ray], order: clustray_order) -> Vec<u8> {
        let mut occ = vec![7u8; rays.len()];
        let mut opts = clustray_trace_options {
            order: 99,
            cluster_angle_deg: 1.0,
            cluster_cells: 1,
            max_cluster: 1,
            seed: 1,
        };
        // SAFETY: valid out-pointer.
        ok(unsafe { clustray_trace_options_init(&mut opts) });
        opts.order = order;
        // SAFETY: arrays of rays.len() elements, live scene.
        ok(unsafe {
            clustray_occluded(self.0, rays.as_ptr(), occ.as_mut_ptr(), rays.len(), &opts)
        });
        occ
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: we own one reference.
        ok(unsafe { clustray_scene_release(self.0) });
    }
}

/// Deterministic rays from inside the Cornell box (about 0..556 x 0..548 x 0..559) in all
/// directions.
fn box_rays(n: usize, seed: u64) -> Vec<clustray_ray> {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let o = [
                10.0 + 530.0 * next(),
                10.0 + 520.0 * next(),
                10.0 + 540.0 * next(),
            ];
            let d = [next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 2.0 - 1.0];
            clustray_ray {
                origin: o,
                tnear: 0.0,
                direction: d,
                tfar: f32::INFINITY,
            }
        })
        .collect()
}

fn same_hits(a: &[clustray_hit], b: &[clustray_hit]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.t.to_bits() == y.t.to_bits()
                && x.primitive == y.primitive
                && x.u.to_bits() == y.u.to_bits()
                && x.v.to_bits() == y.v.to_bits()
                && x.normal.map(f32::to_bits) == y.normal.map(f32::to_bits)
        })
}

/// A unit quad in the z = 0 plane (triangles 0 and 1), seen from +z.
const QUAD_POS: [f32; 12] = [0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.];
const QUAD_IDX: [u32; 6] = [0, 1, 2, 0, 2, 3];

fn down_ray(x: f32, y: f32) -> clustray_ray {
    clustray_ray {
        origin: [x, y, 2.0],
        tnear: 0.0,
        direction: [0.0, 0.0, -2.0],
        tfar: f32::INFINITY,
    }
}

#[test]
fn version_and_error_names() {
    // SAFETY: static strings.
    let v = unsafe { CStr::from_ptr(clustray_version()) };
    assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    // The header's Embree version is the one the loaded library reports of itself.
    // SAFETY: a static string.
    let embree = unsafe { CStr::from_ptr(clustray_embree_version()) };
    let loaded = clustray::embree::Device::new().unwrap().version();
    assert_eq!(embree.to_str().unwrap(), loaded);
    assert!(loaded.starts_with(&format!("{}.", clustray::embree::EMBREE_MAJOR)));
    // SAFETY: static strings.
    let name = |c| {
        unsafe { CStr::from_ptr(clustray_error_name(c)) }
            .to_str()
            .unwrap()
    };
    assert_eq!(name(CLUSTRAY_OK), "CLUSTRAY_OK");
    assert_eq!(name(CLUSTRAY_ERROR_IO), "CLUSTRAY_ERROR_IO");
    assert_eq!(name(-5), "CLUSTRAY_ERROR_UNKNOWN");
}

#[test]
fn known_answer_on_a_quad() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
    let rays = [
        down_ray(0.75, 0.25),
        down_ray(0.25, 0.75),
        down_ray(3.0, 3.0),
    ];
    let hits = scene.trace(&rays, CLUSTRAY_ORDER_CLUSTERED);
    assert_eq!(hits[0].primitive, 0);
    assert_eq!(hits[1].primitive, 1);
    assert!((hits[0].t - 1.0).abs() < 1e-6, "t = {}", hits[0].t);
    // Ng = cross(v1 - v0, v2 - v0) = +z for the quad's winding.
    assert!(hits[0].normal[2] > 0.0 && hits[0].normal[0] == 0.0);
    assert_eq!(hits[2].primitive, CLUSTRAY_INVALID_ID);
    assert_eq!(hits[2].t, f32::INFINITY);
    let mut n = 0usize;
    // SAFETY: live scene, valid out-pointer.
    ok(unsafe { clustray_scene_triangle_count(scene.0, &mut n) });
    assert_eq!(n, 2);
    let (mut lo, mut hi) = ([9.0f32; 3], [9.0f32; 3]);
    // SAFETY: three floats each.
    ok(unsafe { clustray_scene_bounds(scene.0, lo.as_mut_ptr(), hi.as_mut_ptr()) });
    assert_eq!((lo, hi), ([0.0, 0.0, 0.0], [1.0, 1.0, 0.0]));
    // Occlusion: blocked through the quad, free when the interval stops short of it.
    let mut short = rays;
    short[0].tfar = 0.5;
    let occ = scene.occluded(&short, CLUSTRAY_ORDER_GENERATION);
    assert_eq!(occ, vec![0, 1, 0]);
}

#[test]
fn null_handles_and_pointers_are_rejected() {
    // SAFETY: every pointer passed is NULL or valid; NULLs must be rejected.
    unsafe {
        assert_eq!(
            clustray_device_new(CLUSTRAY_BACKEND_EMBREE, 1, null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(last_message().contains("out_device"), "{}", last_message());
        assert_eq!(
            clustray_device_release(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_device_retain(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_scene_release(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_scene_retain(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        let mut s = std::ptr::dangling_mut::<clustray_scene>();
        let path = CString::new(cornell_path().to_str().unwrap()).unwrap();
        assert_eq!(
            clustray_scene_new_from_obj(null_mut(), path.as_ptr(), &mut s),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(s.is_null(), "out_scene is cleared on failure");
        assert!(last_message().contains("device"), "{}", last_message());
        let rays = box_rays(4, 1);
        let mut hits = vec![clustray_hit::default(); 4];
        assert_eq!(
            clustray_trace(null(), rays.as_ptr(), hits.as_mut_ptr(), 4, null()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(last_message().contains("scene"), "{}", last_message());
        let mut rgba = vec![0f32; 16];
        assert_eq!(
            clustray_render(
                null(),
                null(),
                rgba.as_mut_ptr(),
                16,
                null_mut(),
                0,
                null_mut(),
                0
            ),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_trace_options_init(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_render_options_init(null_mut()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );

        let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
        let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
        assert_eq!(
            clustray_trace(scene.0, null(), hits.as_mut_ptr(), 4, null()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(last_message().contains("rays"), "{}", last_message());
        assert_eq!(
            clustray_trace(scene.0, rays.as_ptr(), null_mut(), 4, null()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(last_message().contains("hits"), "{}", last_message());
        assert_eq!(
            clustray_occluded(scene.0, rays.as_ptr(), null_mut(), 4, null()),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_render(scene.0, null(), null_mut(), 0, null_mut(), 0, null_mut(), 0),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, null(), 4, QUAD_IDX.as_ptr(), 2, &mut s),
            CLUSTRAY_ERROR_NULL_ARGUMENT
        );
        assert!(last_message().contains("positions"), "{}", last_message());
        // A scene handle where a device is expected, and vice versa.
        assert_eq!(
            clustray_scene_new_from_obj(scene.0 as *mut clustray_device, path.as_ptr(), &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            clustray_trace(
                dev.0 as *const clustray_scene,
                rays.as_ptr(),
                hits.as_mut_ptr(),
                4,
                null()
            ),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        // A success clears the message.
        ok(clustray_trace(
            scene.0,
            rays.as_ptr(),
            hits.as_mut_ptr(),
            4,
            null(),
        ));
        assert_eq!(last_message(), "");
    }
}

#[test]
fn zero_length_arrays_do_nothing() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
    let rays = [down_ray(0.5, 0.5)];
    let mut hits = [clustray_hit {
        t: 42.0,
        ..Default::default()
    }];
    let mut occ = [9u8];
    // SAFETY: n = 0: nothing is read or written; NULL is allowed.
    unsafe {
        ok(clustray_trace(scene.0, null(), null_mut(), 0, null()));
        ok(clustray_occluded(scene.0, null(), null_mut(), 0, null()));
        ok(clustray_trace(
            scene.0,
            rays.as_ptr(),
            hits.as_mut_ptr(),
            0,
            null(),
        ));
        ok(clustray_occluded(
            scene.0,
            rays.as_ptr(),
            occ.as_mut_ptr(),
            0,
            null(),
        ));
    }
    assert_eq!(hits[0].t, 42.0);
    assert_eq!(occ[0], 9);
}

#[test]
fn bad_values_are_invalid_arguments() {
    let mut d = null_mut();
    // SAFETY: valid out-pointers throughout; the values are what is wrong.
    unsafe {
        assert_eq!(
            clustray_device_new(7, 1, &mut d),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(last_message().contains("backend 7"), "{}", last_message());
        assert_eq!(
            clustray_device_new(CLUSTRAY_BACKEND_EMBREE, 100_000, &mut d),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(d.is_null());
    }
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
    let rays = [down_ray(0.5, 0.5)];
    let mut hits = [clustray_hit::default()];
    let mut s = null_mut();
    let bad_opts = [
        clustray_trace_options {
            order: 4,
            cluster_angle_deg: 0.0,
            cluster_cells: 0,
            max_cluster: 0,
            seed: 0,
        },
        clustray_trace_options {
            order: CLUSTRAY_ORDER_CLUSTERED,
            cluster_angle_deg: 120.0,
            cluster_cells: 0,
            max_cluster: 0,
            seed: 0,
        },
        clustray_trace_options {
            order: CLUSTRAY_ORDER_CLUSTERED,
            cluster_angle_deg: f32::NAN,
            cluster_cells: 0,
            max_cluster: 0,
            seed: 0,
        },
        clustray_trace_options {
            order: CLUSTRAY_ORDER_CLUSTERED,
            cluster_angle_deg: 10.0,
            cluster_cells: 5000,
            max_cluster: 0,
            seed: 0,
        },
    ];
    // SAFETY: valid arrays; the options or sizes are what is wrong.
    unsafe {
        for o in &bad_opts {
            assert_eq!(
                clustray_trace(scene.0, rays.as_ptr(), hits.as_mut_ptr(), 1, o),
                CLUSTRAY_ERROR_INVALID_ARGUMENT,
                "{o:?}"
            );
            assert!(!last_message().is_empty());
        }
        assert!(
            last_message().contains("cluster_cells"),
            "{}",
            last_message()
        );
        // Arrays: no triangle, index out of range, non-finite vertex, absurd sizes.
        let p = QUAD_POS.as_ptr();
        let i = QUAD_IDX.as_ptr();
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, p, 4, i, 0, &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, p, 3, i, 2, &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(
            last_message().contains("indices[5] = 3"),
            "{}",
            last_message()
        );
        let mut nan_pos = QUAD_POS;
        nan_pos[4] = f32::NAN;
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, nan_pos.as_ptr(), 4, i, 2, &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(last_message().contains("vertex 1"), "{}", last_message());
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, p, usize::MAX, i, 2, &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            clustray_scene_new_from_arrays(dev.0, p, 4, i, usize::MAX / 2, &mut s),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(s.is_null());
    }
}

#[test]
fn missing_and_broken_obj_files() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let missing = std::env::temp_dir().join("clustray-capi-no-such-scene.obj");
    let p = CString::new(missing.to_str().unwrap()).unwrap();
    let mut s = std::ptr::dangling_mut::<clustray_scene>();
    // SAFETY: live device, valid path and out-pointer.
    let code = unsafe { clustray_scene_new_from_obj(dev.0, p.as_ptr(), &mut s) };
    assert_eq!(code, CLUSTRAY_ERROR_IO, "{}", last_message());
    assert!(s.is_null());
    assert!(
        last_message().contains("clustray-capi-no-such-scene.obj"),
        "message does not name the file: {}",
        last_message()
    );
    // An OBJ without any face: read, but unusable.
    let empty =
        std::env::temp_dir().join(format!("clustray-capi-empty-{}.obj", std::process::id()));
    std::fs::write(&empty, "# nothing here\nv 0 0 0\n").unwrap();
    let p = CString::new(empty.to_str().unwrap()).unwrap();
    // SAFETY: as above.
    let code = unsafe { clustray_scene_new_from_obj(dev.0, p.as_ptr(), &mut s) };
    let _ = std::fs::remove_file(&empty);
    assert_eq!(code, CLUSTRAY_ERROR_SCENE_LOAD, "{}", last_message());
    assert!(
        last_message().contains("clustray-capi-empty-"),
        "{}",
        last_message()
    );
    // An empty path.
    // SAFETY: as above.
    let code = unsafe { clustray_scene_new_from_obj(dev.0, c"".as_ptr(), &mut s) };
    assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT);
}

#[test]
fn nan_and_degenerate_rays_miss_deterministically() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::obj(&dev, &cornell_path());
    let good = box_rays(64, 3);
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    let mut bad = vec![
        clustray_ray {
            origin: [nan, 1.0, 1.0],
            ..good[0]
        },
        clustray_ray {
            direction: [nan, nan, nan],
            ..good[1]
        },
        clustray_ray {
            direction: [0.0, 0.0, 0.0],
            ..good[2]
        },
        clustray_ray {
            tfar: nan,
            ..good[3]
        },
        clustray_ray {
            tnear: nan,
            ..good[4]
        },
        clustray_ray {
            origin: [inf, 0.0, 0.0],
            ..good[5]
        },
        clustray_ray {
            direction: [1.0, -inf, 0.0],
            ..good[6]
        },
        clustray_ray {
            tnear: 5.0,
            tfar: 1.0,
            ..good[7]
        },
    ];
    let nbad = bad.len();
    let mut rays = bad.clone();
    rays.extend_from_slice(&good);
    bad.clear();
    let reference = scene.trace(&good, CLUSTRAY_ORDER_GENERATION);
    for order in [
        CLUSTRAY_ORDER_GENERATION,
        CLUSTRAY_ORDER_RANDOM,
        CLUSTRAY_ORDER_CLUSTERED,
    ] {
        let hits = scene.trace(&rays, order);
        for h in &hits[..nbad] {
            assert_eq!(h.primitive, CLUSTRAY_INVALID_ID);
            assert_eq!(h.t, f32::INFINITY);
        }
        assert!(
            same_hits(&hits[nbad..], &reference),
            "valid rays changed by NaN neighbours"
        );
        let occ = scene.occluded(&rays, order);
        assert!(occ[..nbad].iter().all(|&o| o == 0));
        assert!(occ.iter().all(|&o| o <= 1));
    }
    // Negative tnear is treated as 0.
    let neg = [clustray_ray {
        tnear: -3.0,
        ..good[0]
    }];
    assert!(same_hits(
        &scene.trace(&neg, CLUSTRAY_ORDER_CLUSTERED),
        &reference[..1]
    ));
}

#[test]
fn every_order_gives_the_same_hits_in_the_callers_order() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::obj(&dev, &cornell_path());
    let rays = box_rays(20_000, 11);
    let gen = scene.trace(&rays, CLUSTRAY_ORDER_GENERATION);
    let hit = gen
        .iter()
        .filter(|h| h.primitive != CLUSTRAY_INVALID_ID)
        .count();
    assert!(
        hit > rays.len() / 2,
        "only {hit} of {} rays hit",
        rays.len()
    );
    assert!(same_hits(&gen, &scene.trace(&rays, CLUSTRAY_ORDER_RANDOM)));
    assert!(same_hits(
        &gen,
        &scene.trace(&rays, CLUSTRAY_ORDER_CLUSTERED)
    ));
    // Occlusion agrees with the closest hits: blocked just past the hit, free well before it.
    let past: Vec<clustray_ray> = rays
        .iter()
        .zip(&gen)
        .map(|(r, h)| clustray_ray {
            tfar: if h.t.is_finite() { h.t * 1.01 } else { 1e30 },
            ..*r
        })
        .collect();
    let before: Vec<clustray_ray> = rays
        .iter()
        .zip(&gen)
        .map(|(r, h)| clustray_ray {
            tfar: if h.t.is_finite() { h.t * 0.5 } else { 1e30 },
            ..*r
        })
        .collect();
    for order in [
        CLUSTRAY_ORDER_GENERATION,
        CLUSTRAY_ORDER_RANDOM,
        CLUSTRAY_ORDER_CLUSTERED,
    ] {
        let p = scene.occluded(&past, order);
        let b = scene.occluded(&before, order);
        for i in 0..rays.len() {
            let is_hit = gen[i].primitive != CLUSTRAY_INVALID_ID;
            assert_eq!(p[i], u8::from(is_hit), "ray {i} past its hit");
            assert_eq!(b[i], 0, "ray {i} before its hit");
        }
    }
}

#[test]
fn concurrent_traces_on_one_scene_match_a_single_threaded_reference() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::obj(&dev, &cornell_path());
    let batches: Vec<Vec<clustray_ray>> = (0..4).map(|t| box_rays(5000, 100 + t)).collect();
    let reference: Vec<Vec<clustray_hit>> = batches
        .iter()
        .map(|b| scene.trace(b, CLUSTRAY_ORDER_GENERATION))
        .collect();
    let orders = [
        CLUSTRAY_ORDER_CLUSTERED,
        CLUSTRAY_ORDER_RANDOM,
        CLUSTRAY_ORDER_GENERATION,
    ];
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|t| {
                let (scene, batches, reference) = (&scene, &batches, &reference);
                s.spawn(move || {
                    for round in 0..6 {
                        let b = (t + round) % 4;
                        let hits = scene.trace(&batches[b], orders[(t + round) % 3]);
                        assert!(same_hits(&hits, &reference[b]), "thread {t} round {round}");
                        let occ = scene.occluded(&batches[b], orders[round % 3]);
                        assert_eq!(occ.len(), batches[b].len());
                    }
                })
            })
            .collect();
        for h in handles {
            h.join().expect("a host thread failed");
        }
    });
}

#[test]
fn last_error_message_is_per_thread() {
    let mut d = null_mut();
    // SAFETY: valid out-pointer.
    assert_eq!(
        unsafe { clustray_device_new(9, 1, &mut d) },
        CLUSTRAY_ERROR_INVALID_ARGUMENT
    );
    let mine = last_message();
    std::thread::spawn(|| {
        assert_eq!(last_message(), "");
        // SAFETY: static string.
        assert!(!unsafe { CStr::from_ptr(clustray_version()) }
            .to_bytes()
            .is_empty());
    })
    .join()
    .unwrap();
    assert_eq!(last_message(), mine);
}

#[test]
fn references_keep_objects_alive() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
    // SAFETY: live handles; each retain is matched by one release.
    unsafe {
        ok(clustray_scene_retain(scene.0));
        ok(clustray_device_retain(dev.0));
        ok(clustray_device_release(dev.0));
    }
    let extra = Scene(scene.0);
    drop(dev); // the scene still holds its device
    let hits = extra.trace(&[down_ray(0.5, 0.2)], CLUSTRAY_ORDER_CLUSTERED);
    assert_eq!(hits[0].primitive, 0);
    drop(scene);
    let hits = extra.trace(&[down_ray(0.2, 0.5)], CLUSTRAY_ORDER_CLUSTERED);
    assert_eq!(hits[0].primitive, 1);
}

#[test]
fn bvh_backend_agrees_with_embree() {
    let embree = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let bvh = Device::new(CLUSTRAY_BACKEND_BVH, 2);
    let a = Scene::obj(&embree, &cornell_path());
    let b = Scene::obj(&bvh, &cornell_path());
    let rays = box_rays(5000, 5);
    let ha = a.trace(&rays, CLUSTRAY_ORDER_CLUSTERED);
    let hb = b.trace(&rays, CLUSTRAY_ORDER_CLUSTERED);
    assert!(same_hits(&hb, &b.trace(&rays, CLUSTRAY_ORDER_RANDOM)));
    let agree = ha
        .iter()
        .zip(&hb)
        .filter(|(x, y)| {
            x.primitive == y.primitive
                && (x.t == y.t || (x.t - y.t).abs() <= 1e-3 * x.t.abs().max(1.0))
        })
        .count();
    assert!(
        agree * 1000 >= rays.len() * 998,
        "{agree} of {} agree",
        rays.len()
    );
}

fn small_render(order: clustray_order) -> clustray_render_options {
    let mut o = clustray_render_options {
        width: 0,
        height: 0,
        spp: 0,
        max_depth: 0,
        order: 0,
        cluster_angle_deg: 0.0,
        cluster_cells: 0,
        max_cluster: 0,
        seed: 0,
        use_camera: 0,
        camera: clustray_camera::default(),
        progress: None,
        progress_user: null_mut(),
        cancel: null(),
    };
    // SAFETY: valid out-pointer.
    ok(unsafe { clustray_render_options_init(&mut o) });
    o.width = 24;
    o.height = 16;
    o.spp = 2;
    o.max_depth = 3;
    o.order = order;
    o
}

#[test]
fn render_fills_rgba_and_layers() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::obj(&dev, &cornell_path());
    let o = small_render(CLUSTRAY_ORDER_CLUSTERED);
    let n = (o.width * o.height * 4) as usize;
    let mut rgba = vec![f32::NAN; n];
    let mut layers = vec![f32::NAN; 4 * n];
    // SAFETY: buffers of the stated lengths.
    ok(unsafe {
        clustray_render(
            scene.0,
            &o,
            rgba.as_mut_ptr(),
            n,
            layers.as_mut_ptr(),
            4 * n,
            null_mut(),
            0,
        )
    });
    assert!(rgba.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(rgba.chunks(4).all(|p| p[3] == 1.0));
    let mean: f32 = rgba.chunks(4).map(|p| p[0] + p[1] + p[2]).sum::<f32>() / n as f32;
    assert!(mean > 0.01, "image is black (mean {mean})");
    for i in (0..n).filter(|i| i % 4 != 3) {
        let sum: f32 = (0..4).map(|l| layers[l * n + i]).sum();
        assert!(
            (sum - rgba[i]).abs() <= 1e-3 * rgba[i].max(1.0),
            "pixel value {i}"
        );
    }
    // The image does not depend on the order.
    let mut random = vec![0f32; n];
    let o2 = small_render(CLUSTRAY_ORDER_RANDOM);
    // SAFETY: buffer of n floats; layers NULL.
    ok(unsafe { scene.render_into(&o2, &mut random) });
    assert_eq!(
        rgba.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        random.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // An explicit camera: the scene's own gives the same image.
    let mut o3 = o;
    o3.use_camera = 1;
    // SAFETY: valid out-pointer.
    ok(unsafe { clustray_scene_camera(scene.0, &mut o3.camera) });
    assert_eq!(o3.camera.position, [278.0, 273.0, -800.0]);
    let mut same = vec![0f32; n];
    // SAFETY: buffer of n floats.
    ok(unsafe { scene.render_into(&o3, &mut same) });
    assert_eq!(same, rgba);
}

#[test]
fn render_rejects_bad_sizes_and_options() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let scene = Scene::arrays(&dev, &QUAD_POS, &QUAD_IDX);
    let o = small_render(CLUSTRAY_ORDER_CLUSTERED);
    let n = (o.width * o.height * 4) as usize;
    let mut rgba = vec![-1f32; n];
    let mut layers = vec![-1f32; 4 * n];
    // SAFETY: the lengths passed never exceed the buffers.
    unsafe {
        assert_eq!(
            scene.render_into(&o, &mut rgba[..n - 1]),
            CLUSTRAY_ERROR_BUFFER_TOO_SMALL
        );
        assert!(
            last_message().contains(&format!("need {n}")),
            "{}",
            last_message()
        );
        assert_eq!(
            clustray_render(
                scene.0,
                &o,
                rgba.as_mut_ptr(),
                n,
                layers.as_mut_ptr(),
                4 * n - 4,
                null_mut(),
                0
            ),
            CLUSTRAY_ERROR_BUFFER_TOO_SMALL
        );
        assert!(last_message().contains("layers_len"), "{}", last_message());
        assert!(rgba.iter().all(|&v| v == -1.0), "buffer written on error");
        let mut bad = o;
        bad.width = 0;
        assert_eq!(
            scene.render_into(&bad, &mut rgba),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        let mut bad = o;
        bad.spp = 0;
        assert_eq!(
            scene.render_into(&bad, &mut rgba),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(last_message().contains("spp"), "{}", last_message());
        let mut bad = o;
        bad.use_camera = 1;
        bad.camera.fov_y_deg = 200.0;
        bad.camera.target = [0.0, 0.0, -1.0];
        assert_eq!(
            scene.render_into(&bad, &mut rgba),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        assert!(last_message().contains("fov"), "{}", last_message());
        bad.use_camera = 2;
        assert_eq!(
            scene.render_into(&bad, &mut rgba),
            CLUSTRAY_ERROR_INVALID_ARGUMENT
        );
        // The array scene is lit by its white environment: not black.
        ok(scene.render_into(&o, &mut rgba));
        assert!(rgba.chunks(4).any(|p| p[0] > 0.1));
    }
}

#[test]
fn render_reports_progress_and_stops_when_cancelled() {
    use std::sync::atomic::{AtomicI32, Ordering};
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let scene = Scene::obj(&dev, &cornell_path());
    // Progress: never decreasing, ending at 1.
    unsafe extern "C" fn record(f: f32, user: *mut std::ffi::c_void) {
        // SAFETY: `user` is the test's Vec<f32>, used by this callback alone.
        unsafe { (*(user as *mut Vec<f32>)).push(f) };
    }
    let mut seen: Vec<f32> = Vec::new();
    let mut o = small_render(CLUSTRAY_ORDER_AUTO);
    o.progress = Some(record);
    o.progress_user = &mut seen as *mut Vec<f32> as *mut std::ffi::c_void;
    let n = (o.width * o.height * 4) as usize;
    let mut rgba = vec![0f32; n];
    let mut aovs = vec![f32::NAN; 3 * n];
    // SAFETY: buffers of the stated lengths.
    ok(unsafe {
        clustray_render(
            scene.0,
            &o,
            rgba.as_mut_ptr(),
            n,
            null_mut(),
            0,
            aovs.as_mut_ptr(),
            3 * n,
        )
    });
    assert!(!seen.is_empty());
    assert!(seen.windows(2).all(|w| w[0] <= w[1]), "{seen:?}");
    assert_eq!(*seen.last().unwrap(), 1.0);
    assert!(aovs.iter().all(|v| v.is_finite()));
    // A flag set before the render: cancelled at the first check, nothing written.
    let flag = AtomicI32::new(1);
    let mut c = small_render(CLUSTRAY_ORDER_CLUSTERED);
    c.cancel = flag.as_ptr();
    let mut untouched = vec![-3f32; n];
    // SAFETY: buffer of n floats; the flag outlives the call.
    let e = unsafe { scene.render_into(&c, &mut untouched) };
    assert_eq!(e, CLUSTRAY_ERROR_CANCELLED, "{}", last_message());
    assert!(last_message().contains("cancel"), "{}", last_message());
    assert!(untouched.iter().all(|&v| v == -3.0));
    // Set during a render that would take minutes, once it reports progress (it is under
    // way), by its own progress callback: no sleep, whatever the machine's speed.
    unsafe extern "C" fn cancel_on_progress(f: f32, user: *mut std::ffi::c_void) {
        if f > 0.0 {
            // SAFETY: `user` is the test's AtomicI32 cancel flag, which outlives the render.
            unsafe { (*(user as *const AtomicI32)).store(1, Ordering::Relaxed) };
        }
    }
    flag.store(0, Ordering::Relaxed);
    for order in [CLUSTRAY_ORDER_GENERATION, CLUSTRAY_ORDER_CLUSTERED] {
        let mut big = small_render(order);
        big.width = 128;
        big.height = 128;
        big.spp = 1 << 16;
        big.cancel = flag.as_ptr();
        big.progress = Some(cancel_on_progress);
        big.progress_user = &flag as *const AtomicI32 as *mut std::ffi::c_void;
        let mut out = vec![-3f32; (128 * 128 * 4) as usize];
        // SAFETY: buffer of the stated length; the flag outlives the call.
        let e = unsafe { scene.render_into(&big, &mut out) };
        assert_eq!(e, CLUSTRAY_ERROR_CANCELLED, "{}", last_message());
        assert_eq!(flag.load(Ordering::Relaxed), 1, "cancelled after progress");
        assert!(out.iter().all(|&v| v == -3.0));
        flag.store(0, Ordering::Relaxed);
    }
}

/// A 2 x 2 quad in the z = 0 plane facing +z, seen head-on from (0, 0, 1): every pixel sees it.
fn facing_quad(dev: &Device) -> (Scene, clustray_render_options) {
    let positions = [
        -1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 1.0, 0.0, -1.0, 1.0, 0.0,
    ];
    let scene = Scene::arrays(dev, &positions, &[0, 1, 2, 0, 2, 3]);
    let mut o = small_render(CLUSTRAY_ORDER_CLUSTERED);
    o.use_camera = 1;
    o.camera = clustray_camera {
        position: [0.0, 0.0, 1.0],
        target: [0.0, 0.0, 0.0],
        up: [0.0, 1.0, 0.0],
        fov_y_deg: 40.0,
    };
    (scene, o)
}

fn default_sky() -> clustray_sky {
    let mut s = clustray_sky {
        environment: [9.0; 3],
        envmap: c"junk".as_ptr(),
        envmap_rotate_deg: 9.0,
        envmap_scale: 9.0,
        sun_direction: [9.0; 3],
        sun_irradiance: [9.0; 3],
        sun_angle_deg: 9.0,
    };
    // SAFETY: valid out-pointer.
    ok(unsafe { clustray_sky_init(&mut s) });
    s
}

fn relit(scene: &Scene, sky: &clustray_sky) -> Result<Scene, (clustray_error, String)> {
    let mut out = null_mut();
    // SAFETY: live scene, readable sky, valid out-pointer.
    let code = unsafe { clustray_scene_new_with_sky(scene.0, sky, &mut out) };
    if code == CLUSTRAY_OK {
        Ok(Scene(out))
    } else {
        assert!(out.is_null(), "out_scene not NULL after an error");
        Err((code, last_message()))
    }
}

fn render_rgb(scene: &Scene, o: &clustray_render_options) -> Vec<[f32; 3]> {
    let n = (o.width * o.height * 4) as usize;
    let mut rgba = vec![f32::NAN; n];
    // SAFETY: a buffer of n floats; no layers or AOVs.
    ok(unsafe { scene.render_into(o, &mut rgba) });
    rgba.chunks(4).map(|p| [p[0], p[1], p[2]]).collect()
}

fn assert_all_near(px: &[[f32; 3]], want: [f32; 3], rel: f32, what: &str) {
    for (i, p) in px.iter().enumerate() {
        for c in 0..3 {
            assert!(
                (p[c] - want[c]).abs() <= rel * want[c].max(1e-3),
                "{what}: pixel {i} channel {c} = {}, expected {}",
                p[c],
                want[c]
            );
        }
    }
}

/// Closed forms through the C ABI: a grey (albedo 0.5) Lambertian quad under a constant sky
/// returns albedo * L; facing a delta sun of irradiance E it returns albedo * E / pi. Both are
/// exact per sample (cosine-sampled BSDF ray to a constant sky; next-event to a delta sun).
#[test]
fn relit_scenes_match_closed_forms_and_share_the_geometry() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let (scene, o) = facing_quad(&dev);
    // The arrays scene's own sky: white, radiance 1.
    assert_all_near(&render_rgb(&scene, &o), [0.5; 3], 1e-4, "own sky");

    let mut sky = default_sky();
    sky.environment = [0.2, 0.4, 0.8];
    let blue = relit(&scene, &sky).unwrap_or_else(|e| panic!("{e:?}"));
    let mut sky = default_sky();
    sky.sun_direction = [0.0, 0.0, 3.0];
    sky.sun_irradiance = [1.0, 2.0, 3.0];
    let sun = relit(&scene, &sky).unwrap_or_else(|e| panic!("{e:?}"));
    // The relit scenes keep the geometry alive on their own.
    drop(scene);
    for order in [
        CLUSTRAY_ORDER_CLUSTERED,
        CLUSTRAY_ORDER_GENERATION,
        CLUSTRAY_ORDER_RANDOM,
    ] {
        let o = clustray_render_options { order, ..o };
        assert_all_near(
            &render_rgb(&blue, &o),
            [0.1, 0.2, 0.4],
            1e-4,
            "constant sky",
        );
        let pi = std::f32::consts::PI;
        assert_all_near(
            &render_rgb(&sun, &o),
            [0.5 / pi, 1.0 / pi, 1.5 / pi],
            1e-4,
            "sun",
        );
    }
}

/// A constant environment map is a white furnace: albedo * radiance, up to sampling noise.
#[test]
fn relit_by_an_environment_map() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("capi-envmap");
    std::fs::create_dir_all(&dir).unwrap();
    let map = dir.join("grey.exr");
    let texels = vec![[0.6f32, 0.6, 0.6]; 32 * 16];
    clustray::image_io::write_exr(
        &map,
        32,
        16,
        &[clustray::image_io::ExrLayer::rgb("", &texels)],
    )
    .unwrap();
    let dev = Device::new(CLUSTRAY_BACKEND_BVH, 2);
    let (scene, mut o) = facing_quad(&dev);
    o.spp = 16;
    let path = CString::new(map.to_str().unwrap()).unwrap();
    let mut sky = default_sky();
    sky.envmap = path.as_ptr();
    sky.envmap_rotate_deg = 30.0;
    let lit = relit(&scene, &sky).unwrap_or_else(|e| panic!("{e:?}"));
    let px = render_rgb(&lit, &o);
    let mean = px.iter().map(|p| p[0] + p[1] + p[2]).sum::<f32>() / (3 * px.len()) as f32;
    assert!((mean - 0.3).abs() < 0.3 * 0.02, "mean {mean}, expected 0.3");
}

#[test]
fn bad_skies_are_reported_and_make_no_scene() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let (scene, _) = facing_quad(&dev);
    let mut out = null_mut();
    // SAFETY: NULL sky is the error under test.
    let code = unsafe { clustray_scene_new_with_sky(scene.0, null(), &mut out) };
    assert_eq!(code, CLUSTRAY_ERROR_NULL_ARGUMENT);
    assert!(out.is_null());

    let missing = CString::new("/nonexistent/sky.exr").unwrap();
    let mut sky = default_sky();
    sky.envmap = missing.as_ptr();
    let (code, msg) = relit(&scene, &sky).err().expect("missing map accepted");
    assert_eq!(code, CLUSTRAY_ERROR_IO, "{msg}");
    assert!(msg.contains("/nonexistent/sky.exr"), "{msg}");

    type BreakSky = fn(&mut clustray_sky);
    let cases: [(&str, BreakSky); 5] = [
        ("environment", |s| s.environment = [0.0, -1.0, 0.0]),
        ("environment", |s| s.environment = [f32::NAN, 0.0, 0.0]),
        ("sun", |s| s.sun_irradiance = [1.0; 3]),
        ("sun", |s| {
            s.sun_irradiance = [1.0; 3];
            s.sun_direction = [0.0, 1.0, 0.0];
            s.sun_angle_deg = 200.0;
        }),
        ("envmap_scale", |s| {
            s.envmap = c"/nonexistent/sky.exr".as_ptr();
            s.envmap_scale = -2.0;
        }),
    ];
    for (field, make) in cases {
        let mut sky = default_sky();
        make(&mut sky);
        let (code, msg) = relit(&scene, &sky).err().expect("bad sky accepted");
        assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT, "{msg}");
        assert!(msg.contains(field), "{field}: {msg}");
        if field == "envmap_scale" {
            // The library's rule, as `--envmap-scale -2` and the sidecar say it.
            assert_eq!(msg, "sky.envmap_scale = -2 must be finite and non-negative");
        }
    }
}

/// `clustray_render` of the textured Cornell box (a checker `map_Kd` floor, an alpha-cut leaf)
/// on both backends is the library's render of that scene, built with its alpha mask, bit for
/// bit (the library's image is checked against Mitsuba 3 in tests/render_textured.rs); and the
/// maps matter: without them the same scene renders differently.
#[test]
fn render_shows_the_scenes_textures_and_cut_outs() {
    use clustray::render::{render, Control, RenderSettings};
    use clustray::scene::{load_obj, AlphaMask};

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("scenes/cornell-textured.obj");
    let scene = load_obj(&path, &Default::default()).expect("textured scene");
    assert!(
        AlphaMask::of_scene(&scene).is_some(),
        "the scene has a cut-out"
    );
    // The same scene without its maps (the MTL's map lines dropped), in a scratch directory.
    let plain = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("capi_untextured");
    std::fs::create_dir_all(&plain).unwrap();
    for ext in ["obj", "toml"] {
        std::fs::copy(
            path.with_extension(ext),
            plain.join(format!("cornell-textured.{ext}")),
        )
        .unwrap();
    }
    let mtl = std::fs::read_to_string(path.with_extension("mtl")).unwrap();
    let mtl: String = mtl
        .lines()
        .filter(|l| !l.trim_start().starts_with("map_"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(plain.join("cornell-textured.mtl"), mtl).unwrap();

    let mut o = small_render(CLUSTRAY_ORDER_CLUSTERED);
    (o.width, o.height, o.spp) = (32, 32, 8);
    let n = (o.width * o.height * 4) as usize;
    let c_render = |dev: &Device, file: &Path| {
        let scene = Scene::obj(dev, file);
        let mut rgba = vec![f32::NAN; n];
        // SAFETY: a buffer of n floats; layers and AOVs NULL.
        ok(unsafe { scene.render_into(&o, &mut rgba) });
        rgba
    };
    let lib_backends = common::alpha_backends(&scene);
    for (kind, lib) in [CLUSTRAY_BACKEND_EMBREE, CLUSTRAY_BACKEND_BVH]
        .into_iter()
        .zip(lib_backends.iter().map(|(_, b)| b))
    {
        let dev = Device::new(kind, 2);
        let got = c_render(&dev, &path);
        // The library's image, in another ray order (the image does not depend on it).
        let s = RenderSettings {
            width: o.width,
            height: o.height,
            spp: o.spp,
            max_depth: o.max_depth,
            seed: o.seed,
            order: clustray::cluster::Order::Generation,
            ..RenderSettings::default()
        };
        let (film, _) = render(&scene, lib.as_ref(), &s, &mut Control::default()).unwrap();
        let want: Vec<u32> = film
            .beauty_mean()
            .iter()
            .flat_map(|p| [p.x, p.y, p.z, 1.0])
            .map(f32::to_bits)
            .collect();
        let got_bits: Vec<u32> = got.iter().map(|v| v.to_bits()).collect();
        assert!(
            got_bits == want,
            "{}: C ABI image differs from the library's",
            lib.name()
        );
        let untextured = c_render(&dev, &plain.join("cornell-textured.obj"));
        // The floor's checker and the leaf's holes change whole pixels (paths with the same
        // random numbers otherwise: the differences are the maps' alone).
        let mean = got.iter().sum::<f32>() / n as f32;
        let changed = got
            .chunks(4)
            .zip(untextured.chunks(4))
            .filter(|(a, b)| (0..3).any(|c| (a[c] - b[c]).abs() > 0.25 * mean))
            .count();
        assert!(
            changed * 64 >= n / 4,
            "{}: the maps change {changed} of {} pixels by more than a quarter of the image mean {mean}",
            lib.name(),
            n / 4
        );
    }
}

#[test]
fn scene_new_from_file_reads_gltf_as_the_obj_and_from_obj_reads_only_obj() {
    use common::gltf_write::{write_scene, Form};
    let obj = common::cornell();
    let dir = std::env::temp_dir().join(format!("clustray-capi-gltf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let glb = dir.join("box.glb");
    write_scene(&obj, &glb, Form::Glb);
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let load = |path: &Path,
                f: unsafe extern "C" fn(
        *mut clustray_device,
        *const std::ffi::c_char,
        *mut *mut clustray_scene,
    ) -> clustray_error| {
        let p = CString::new(path.to_str().unwrap()).unwrap();
        let mut s = null_mut();
        // SAFETY: live device, NUL-terminated path, valid out-pointer.
        let code = unsafe { f(dev.0, p.as_ptr(), &mut s) };
        (code, Scene(s))
    };
    let (code, from_gltf) = load(&glb, clustray_scene_new_from_file);
    ok(code);
    let (code, from_obj) = load(&cornell_path(), clustray_scene_new_from_file);
    ok(code);
    let rays = box_rays(5_000, 3);
    assert!(same_hits(
        &from_gltf.trace(&rays, CLUSTRAY_ORDER_CLUSTERED),
        &from_obj.trace(&rays, CLUSTRAY_ORDER_CLUSTERED)
    ));
    let (code, none) = load(&glb, clustray_scene_new_from_obj);
    assert_eq!(code, CLUSTRAY_ERROR_SCENE_LOAD, "{}", last_message());
    assert!(none.0.is_null());
    std::mem::forget(none);
    let _ = std::fs::remove_dir_all(&dir);
}

/// One camera rule for every front end: an up vector along the view is refused by the
/// library's `render`, the C ABI, the command line's flags and its sidecar, each with the same
/// message after the name its front end gives the field.
#[test]
fn every_front_end_refuses_an_up_vector_along_the_view_with_the_same_message() {
    use clustray::render::{render, Control, RenderSettings};
    let rule = "0,1,0 is parallel to the view direction 0,1,0";
    let cornell = common::cornell();
    let mut cam = cornell.camera;
    cam.target = cam.position + glam::Vec3::Y;
    cam.up = glam::Vec3::Y;
    // The library.
    let be = common::embree(&cornell, clustray::backend::embree::EmbreeMode::Auto);
    let s = RenderSettings {
        width: 8,
        height: 8,
        spp: 1,
        camera: Some(cam),
        ..Default::default()
    };
    let e = render(&cornell, &be, &s, &mut Control::default()).unwrap_err();
    assert_eq!(e.to_string(), format!("camera.up {rule}"));
    // The C ABI.
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 1);
    let scene = Scene::obj(&dev, &cornell_path());
    let mut o = small_render(CLUSTRAY_ORDER_CLUSTERED);
    o.use_camera = 1;
    o.camera.position = cam.position.to_array();
    o.camera.target = cam.target.to_array();
    o.camera.up = cam.up.to_array();
    let mut rgba = vec![0f32; (o.width * o.height * 4) as usize];
    // SAFETY: the buffer holds width x height x 4 floats.
    let code = unsafe { scene.render_into(&o, &mut rgba) };
    assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT);
    assert_eq!(last_message(), format!("camera.up {rule}"));
    // The command line: flags, and the same camera from a sidecar.
    let dir = std::env::temp_dir().join(format!("clustray-camera-rule-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_png = dir.join("x.png");
    let p = cam.position;
    let t = cam.target;
    let run = |obj: &Path, extra: &[&str]| {
        let mut args = vec![
            "render",
            obj.to_str().unwrap(),
            "--out",
            out_png.to_str().unwrap(),
        ];
        args.extend(extra);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_clustray"))
            .args(&args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let target = format!("{},{},{}", t.x, t.y, t.z);
    let (code, err) = run(
        &cornell_path(),
        &["--camera-target", &target, "--camera-up", "0,1,0"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("clustray: error: --camera-up {rule}")),
        "{err}"
    );
    for f in ["cornell-box.obj", "cornell-box.mtl"] {
        std::fs::copy(common::root().join("scenes").join(f), dir.join(f)).unwrap();
    }
    std::fs::write(
        dir.join("cornell-box.toml"),
        format!(
            "[camera]\nposition = [{}, {}, {}]\ntarget = [{}, {}, {}]\nup = [0.0, 1.0, 0.0]\n",
            p.x, p.y, p.z, t.x, t.y, t.z
        ),
    )
    .unwrap();
    let (code, err) = run(&dir.join("cornell-box.obj"), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&format!("--camera-up {rule}")), "{err}");
    assert!(!out_png.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// One thread-count rule: the C ABI's device and `--threads` refuse 5000 with the same
/// message after their own name for the field.
#[test]
fn the_c_abi_and_the_command_line_refuse_too_many_threads_alike() {
    let mut d = null_mut();
    // SAFETY: valid out-pointer.
    let code = unsafe { clustray_device_new(CLUSTRAY_BACKEND_EMBREE, 5000, &mut d) };
    assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT);
    assert!(d.is_null());
    assert_eq!(last_message(), "threads = 5000 must be between 1 and 4096");
    for cmd in ["render", "bench"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_clustray"))
            .args([cmd, cornell_path().to_str().unwrap(), "--threads", "5000"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("clustray: error: --threads 5000 must be between 1 and 4096"),
            "{cmd}: {err}"
        );
    }
}

fn with_caustics(scene: &Scene, c: &clustray_caustics) -> Result<Scene, (clustray_error, String)> {
    let mut out = null_mut();
    // SAFETY: live scene, readable caustics, valid out-pointer.
    let code = unsafe { clustray_scene_new_with_caustics(scene.0, c, &mut out) };
    if code == CLUSTRAY_OK {
        Ok(Scene(out))
    } else {
        assert!(out.is_null(), "out_scene not NULL after an error");
        Err((code, last_message()))
    }
}

/// Photon caustics through the C ABI: the caustics layer changes (and still adds up with the
/// others to the beauty), every order gives the same bits, and bad knobs are refused by name.
#[test]
fn photon_caustics_are_reachable_and_checked() {
    let dev = Device::new(CLUSTRAY_BACKEND_EMBREE, 2);
    let dir = common::unzip::shared_scene_dir("CornellBox");
    let base = Scene::obj(&dev, &dir.join("CornellBox-Sphere.obj"));
    let photons = with_caustics(
        &base,
        &clustray_caustics {
            photons: 1,
            photons_per_pass: 32768,
            photon_radius: 0.0,
        },
    )
    .expect("photons");
    let render = |scene: &Scene, order| {
        let mut o = small_render(order);
        (o.width, o.height, o.spp, o.max_depth) = (32, 32, 4, 5);
        o.use_camera = 1;
        o.camera = clustray_camera {
            position: [0.0, 1.0, 3.9],
            target: [0.0, 1.0, 0.0],
            up: [0.0, 1.0, 0.0],
            fov_y_deg: 40.0,
        };
        let n = (o.width * o.height * 4) as usize;
        let (mut rgba, mut layers) = (vec![f32::NAN; n], vec![f32::NAN; 4 * n]);
        // SAFETY: buffers of the stated lengths.
        ok(unsafe {
            clustray_render(
                scene.0,
                &o,
                rgba.as_mut_ptr(),
                n,
                layers.as_mut_ptr(),
                4 * n,
                null_mut(),
                0,
            )
        });
        (rgba, layers)
    };
    let (paths_rgba, paths_layers) = render(&base, CLUSTRAY_ORDER_CLUSTERED);
    let (rgba, layers) = render(&photons, CLUSTRAY_ORDER_CLUSTERED);
    let n = rgba.len();
    assert_ne!(
        paths_layers[3 * n..],
        layers[3 * n..],
        "caustics layer unchanged"
    );
    assert_eq!(paths_layers[..n], layers[..n], "direct layer changed");
    assert_ne!(paths_rgba, rgba);
    for i in (0..n).filter(|i| i % 4 != 3) {
        let sum: f32 = (0..4).map(|l| layers[l * n + i]).sum();
        assert!((sum - rgba[i]).abs() <= 1e-3 * rgba[i].max(1.0), "{i}");
    }
    let (random, _) = render(&photons, CLUSTRAY_ORDER_RANDOM);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&rgba), bits(&random));
    for (c, field) in [
        (
            clustray_caustics {
                photons: 1,
                photons_per_pass: 0,
                photon_radius: -1.0,
            },
            "caustics.photon_radius",
        ),
        (
            clustray_caustics {
                photons: 2,
                ..Default::default()
            },
            "caustics.photons",
        ),
        (
            clustray_caustics {
                photons: 0,
                photons_per_pass: 10,
                photon_radius: 0.0,
            },
            "caustics.photons_per_pass",
        ),
    ] {
        let (code, msg) = with_caustics(&base, &c).err().expect("refused");
        assert_eq!(code, CLUSTRAY_ERROR_INVALID_ARGUMENT);
        assert!(msg.contains(field), "{field}: {msg}");
    }
}
