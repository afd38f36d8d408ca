//! Closest-hit and occlusion queries over a caller's batch of rays.
//!
//! A batch is ordered with [`StreamOrder`] (generation, random or clustered); each cluster task
//! builds its rays' records in slot order and traces them, clusters in parallel on the device's
//! threads, and the results are scattered back so that result `i` always belongs to ray `i`.

use super::backend::BackendKind;
use super::error::{clustray_error, guard, Error};
use super::object::{clustray_scene, scene_ref};
use super::types::{
    clustray_hit, clustray_order, clustray_ray, clustray_trace_options,
    CLUSTRAY_CLUSTER_CELLS_DERIVED, CLUSTRAY_INVALID_ID, CLUSTRAY_ORDER_AUTO,
    CLUSTRAY_ORDER_CLUSTERED, CLUSTRAY_ORDER_GENERATION, CLUSTRAY_ORDER_RANDOM,
};
use crate::cluster::{split_clusters, ClusterParams, Order, StreamOrder};
use crate::ray::{Ray, RayHit, INVALID_ID};
use crate::render::wavefront::{trace_closest, trace_occluded};
use glam::Vec3;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// The default trace options.
pub(crate) const DEFAULT_TRACE_OPTIONS: clustray_trace_options = clustray_trace_options {
    order: CLUSTRAY_ORDER_AUTO,
    cluster_angle_deg: 0.0,
    cluster_cells: 0,
    max_cluster: 0,
    seed: 0,
};

/// Resolves a `clustray_order` value.
pub(crate) fn order_from(order: clustray_order) -> Result<Order, Error> {
    match order {
        CLUSTRAY_ORDER_AUTO => Ok(Order::Auto),
        CLUSTRAY_ORDER_CLUSTERED => Ok(Order::Clustered),
        CLUSTRAY_ORDER_GENERATION => Ok(Order::Generation),
        CLUSTRAY_ORDER_RANDOM => Ok(Order::Random),
        other => Err(Error::invalid(format!(
            "order {other} is not a clustray_order (expected CLUSTRAY_ORDER_AUTO = 0, \
             CLUSTRAY_ORDER_GENERATION = 1, CLUSTRAY_ORDER_RANDOM = 2 or \
             CLUSTRAY_ORDER_CLUSTERED = 3)"
        ))),
    }
}

/// Cluster parameters from the C options, validated: 0 is the device's default for each knob
/// ([`BackendKind::cluster_defaults`]), `CLUSTRAY_CLUSTER_CELLS_DERIVED` a derived grid.
pub(crate) fn cluster_params(
    device: &BackendKind,
    angle_deg: f32,
    cells: u32,
    max_cluster: u32,
) -> Result<ClusterParams, Error> {
    // 0 is "the device's default" for every knob; an explicitly derived grid has its own value.
    let given = |x: u32| (x != 0).then_some(x);
    let cells = match cells {
        CLUSTRAY_CLUSTER_CELLS_DERIVED => Some(0),
        c => given(c),
    };
    let p = device.cluster_defaults().with(
        (angle_deg != 0.0).then_some(angle_deg),
        cells,
        given(max_cluster),
    );
    p.validate()
        .map_err(|e| Error::invalid(e.message_with(option_name(e.setting))))?;
    Ok(p)
}

/// The C option field a library setting is given by.
pub(crate) fn option_name(setting: &str) -> &str {
    match setting {
        "cluster_angle" => "cluster_angle_deg",
        other => other,
    }
}

/// Validated trace options.
struct TraceOptions {
    order: Order,
    params: ClusterParams,
    seed: u64,
}

impl TraceOptions {
    fn from_c(
        device: &BackendKind,
        opts: Option<&clustray_trace_options>,
    ) -> Result<TraceOptions, Error> {
        let o = opts.unwrap_or(&DEFAULT_TRACE_OPTIONS);
        Ok(TraceOptions {
            order: order_from(o.order)?,
            params: cluster_params(device, o.cluster_angle_deg, o.cluster_cells, o.max_cluster)?,
            seed: o.seed,
        })
    }
}

/// The ray record for a caller's ray, or `None` if the ray is invalid (see `clustray_ray`).
fn record(r: &clustray_ray, id: u32) -> Option<Ray> {
    let org = Vec3::from(r.origin);
    let dir = Vec3::from(r.direction);
    let tnear = if r.tnear < 0.0 { 0.0 } else { r.tnear };
    let valid = org.is_finite()
        && dir.is_finite()
        && dir != Vec3::ZERO
        && !r.tnear.is_nan()
        && !r.tfar.is_nan()
        && tnear <= r.tfar;
    valid.then(|| Ray::new(org, dir, tnear, r.tfar, id))
}

/// What is traced in place of an invalid ray: an empty interval, so no backend does work for
/// it; its result is overwritten with a miss anyway.
fn inactive(id: u32) -> Ray {
    Ray::new(Vec3::ZERO, Vec3::Z, 0.0, 0.0, id)
}

/// The hit record of a miss.
pub(crate) const MISS: clustray_hit = clustray_hit {
    t: f32::INFINITY,
    primitive: CLUSTRAY_INVALID_ID,
    u: 0.0,
    v: 0.0,
    normal: [0.0; 3],
};

/// The ray records of a caller's batch (`id` = the caller's index; invalid rays become
/// inactive ones), ordered.
fn order_batch(
    rays: &[clustray_ray],
    o: &TraceOptions,
    scene: &clustray_scene,
) -> StreamOrder<Ray> {
    let records: Vec<Ray> = rays
        .par_iter()
        .enumerate()
        .map(|(i, r)| record(r, i as u32).unwrap_or_else(|| inactive(i as u32)))
        .collect();
    let mut order = StreamOrder::new();
    order.order_all(o.order, &o.params, &scene.bounds, o.seed, &records, |r| {
        (r.org(), r.dir())
    });
    order
}

/// `caller index → slot` of an ordered batch.
fn slots_of(order: &StreamOrder<Ray>) -> Vec<u32> {
    let mut inv = vec![0u32; order.len()];
    for (slot, r) in order.records().iter().enumerate() {
        inv[r.id as usize] = slot as u32;
    }
    inv
}

/// Working memory per ray of a batch besides the caller's arrays: its record (48 bytes), the
/// order's slot (48), key (4) and sort pair (8), the traced stream record (up to 80) and the
/// caller-to-slot map (4).
const BATCH_BYTES_PER_RAY: u64 = 48 + 48 + 4 + 8 + 80 + 4;

/// Checks a batch size: ray ids are 32-bit, and the batch's working memory must fit in the
/// memory `available` (bytes; `None` where unknown), so that a huge `n` is an error rather
/// than an allocation failure that aborts the host.
fn check_len(n: usize, available: Option<u64>) -> Result<(), Error> {
    if n > u32::MAX as usize {
        return Err(Error::invalid(format!(
            "n = {n} rays is too many for one call (at most 2^32 - 1)"
        )));
    }
    let need = n as u64 * BATCH_BYTES_PER_RAY;
    if let Some(avail) = available.filter(|&a| need > a) {
        return Err(Error::invalid(format!(
            "n = {n} rays need {} of working memory, more than the {} available: trace them in \
             smaller batches",
            crate::memory::gib(need),
            crate::memory::gib(avail)
        )));
    }
    Ok(())
}

/// Traces `rays` in the order the options ask for and writes one result per ray into `out`,
/// in the caller's order: each ray becomes a stream record (`start`), the ordered records are
/// traced cluster by cluster in parallel (`trace`), and `finish` turns a ray's traced record
/// into its result. The one ordered-stream path of the closest-hit and occlusion calls.
fn trace_in_order<S, O>(
    scene: &clustray_scene,
    rays: &[clustray_ray],
    out: &mut [MaybeUninit<O>],
    opts: Option<&clustray_trace_options>,
    start: impl Fn(Ray) -> S + Sync,
    trace: impl Fn(&mut [S], Order) + Sync,
    finish: impl Fn(&S, &clustray_ray) -> O + Sync,
) -> Result<(), Error>
where
    S: Clone + Send + Sync,
    O: Send,
{
    let mut o = TraceOptions::from_c(&scene.device.backend, opts)?;
    o.order = o
        .order
        .resolve(scene.scene.mesh.triangle_count(), rays.len());
    check_len(rays.len(), crate::memory::mem_available())?;
    if rays.is_empty() {
        return Ok(());
    }
    scene.device.pool.install(|| {
        let order = order_batch(rays, &o, scene);
        let mut stream = vec![start(inactive(0)); rays.len()];
        split_clusters(&mut stream, order.clusters())
            .into_par_iter()
            .zip(order.clusters())
            .for_each(|(records, c)| {
                for (rec, r) in records.iter_mut().zip(order.cluster(c)) {
                    *rec = start(*r);
                }
                trace(records, o.order);
            });
        let inverse = slots_of(&order);
        out.par_iter_mut().enumerate().for_each(|(src, res)| {
            res.write(finish(&stream[inverse[src] as usize], &rays[src]));
        });
    });
    Ok(())
}

/// Closest hits of `rays` into `hits` (same length), in the caller's order.
pub(crate) fn trace_batch(
    scene: &clustray_scene,
    rays: &[clustray_ray],
    hits: &mut [MaybeUninit<clustray_hit>],
    opts: Option<&clustray_trace_options>,
) -> Result<(), Error> {
    trace_in_order(
        scene,
        rays,
        hits,
        opts,
        RayHit::new,
        |records, order| trace_closest(scene.backend.as_ref(), records, order, false),
        |rh, ray| {
            if rh.hit.geom_id == INVALID_ID || record(ray, 0).is_none() {
                MISS
            } else {
                clustray_hit {
                    t: rh.ray.tfar,
                    primitive: rh.hit.prim_id,
                    u: rh.hit.u,
                    v: rh.hit.v,
                    normal: [rh.hit.ng_x, rh.hit.ng_y, rh.hit.ng_z],
                }
            }
        },
    )
}

/// Occlusion of `rays` into `occluded` (1 = something lies in `[tnear, tfar]`), caller's order.
pub(crate) fn occluded_batch(
    scene: &clustray_scene,
    rays: &[clustray_ray],
    occluded: &mut [MaybeUninit<u8>],
    opts: Option<&clustray_trace_options>,
) -> Result<(), Error> {
    trace_in_order(
        scene,
        rays,
        occluded,
        opts,
        |r| r,
        |records, order| trace_occluded(scene.backend.as_ref(), records, order),
        |r, ray| u8::from(r.is_occluded() && record(ray, 0).is_some()),
    )
}

/// Borrows a caller's array of `n` elements; NULL is allowed only for `n == 0`.
///
/// # Safety
/// `p` is NULL or points to `n` readable, initialised `T`s not mutated during the call.
unsafe fn slice_in<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Error> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: non-NULL, `n` elements readable by the caller's contract; `T` is plain data.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Borrows a caller's output array of `n` elements, possibly uninitialised; NULL is allowed
/// only for `n == 0`.
///
/// # Safety
/// `p` is NULL or points to `n` writable `T`s not accessed by anyone else during the call.
pub(crate) unsafe fn slice_out<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [MaybeUninit<T>], Error> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: non-NULL, `n` elements writable and unaliased by the caller's contract; viewed
    // as `MaybeUninit`, so the memory need not be initialised, and it is only written.
    Ok(unsafe { std::slice::from_raw_parts_mut(p as *mut MaybeUninit<T>, n) })
}

/// A batch query into outputs of `T`: [`trace_batch`] or [`occluded_batch`].
type BatchFn<T> = fn(
    &clustray_scene,
    &[clustray_ray],
    &mut [MaybeUninit<T>],
    Option<&clustray_trace_options>,
) -> Result<(), Error>;

/// The body of `clustray_trace` and `clustray_occluded`: checks and borrows the scene, the `n`
/// rays and the `n` outputs (named `out_name` in errors), in that order, then runs `batch`.
///
/// # Safety
/// `scene` is NULL or a live scene; `rays` points to `n` readable rays and `out` to `n`
/// writable `T`s (they must not overlap); `opts` is NULL or readable.
unsafe fn batch_call<T>(
    scene: *const clustray_scene,
    rays: *const clustray_ray,
    out: *mut T,
    out_name: &str,
    n: usize,
    opts: *const clustray_trace_options,
    batch: BatchFn<T>,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract, for each pointer.
        let s = unsafe { scene_ref(scene, "scene") }?;
        // SAFETY: as above.
        let rays = unsafe { slice_in(rays, n, "rays") }?;
        // SAFETY: as above.
        let out = unsafe { slice_out(out, n, out_name) }?;
        // SAFETY: NULL or a readable options struct.
        let opts = unsafe { opts.as_ref() };
        batch(s, rays, out, opts)
    })
}

/// Fills `*opts` with the default trace options: clustered order, seed 0, and the default
/// cluster shape (all three knobs 0: 45-degree direction cells, 8 origin cells per axis,
/// clusters of at most 4096 rays).
///
/// Errors: `NULL_ARGUMENT`.
///
/// # Safety
/// `opts` is NULL or points to a writable `clustray_trace_options`.
#[no_mangle]
pub unsafe extern "C" fn clustray_trace_options_init(
    opts: *mut clustray_trace_options,
) -> clustray_error {
    guard(|| {
        if opts.is_null() {
            return Err(Error::null("opts"));
        }
        // SAFETY: non-NULL and writable by the caller's contract.
        unsafe { *opts = DEFAULT_TRACE_OPTIONS };
        Ok(())
    })
}

/// Closest hit of each of `n` rays: `hits[i]` is the hit of `rays[i]` whatever the trace
/// order. Blocks until done; runs on the scene's device threads. Safe to call concurrently
/// from many threads on the same scene.
///
/// `n == 0` does nothing and returns `CLUSTRAY_OK` (`rays` and `hits` may then be NULL).
/// `opts` may be NULL (defaults). Invalid rays (NaN, see `clustray_ray`) report a miss.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (bad options, not a live scene, `n` above
/// 2^32 - 1, or a batch whose working memory, about 192 bytes per ray, exceeds the memory
/// available). On error `hits` is left unchanged.
///
/// # Safety
/// `scene` is NULL or a live scene; `rays` points to `n` readable rays and `hits` to `n`
/// writable hits (they must not overlap); `opts` is NULL or readable.
#[no_mangle]
pub unsafe extern "C" fn clustray_trace(
    scene: *const clustray_scene,
    rays: *const clustray_ray,
    hits: *mut clustray_hit,
    n: usize,
    opts: *const clustray_trace_options,
) -> clustray_error {
    // SAFETY: the caller's contract, passed on.
    unsafe { batch_call(scene, rays, hits, "hits", n, opts, trace_batch) }
}

/// Occlusion of each of `n` rays: `occluded[i]` is 1 if any surface lies on `rays[i]` within
/// `[tnear, tfar]`, else 0 (also 0 for invalid rays). Same ordering, threading and error
/// rules as `clustray_trace`.
///
/// # Safety
/// `scene` is NULL or a live scene; `rays` points to `n` readable rays and `occluded` to `n`
/// writable bytes; `opts` is NULL or readable.
#[no_mangle]
pub unsafe extern "C" fn clustray_occluded(
    scene: *const clustray_scene,
    rays: *const clustray_ray,
    occluded: *mut u8,
    n: usize,
    opts: *const clustray_trace_options,
) -> clustray_error {
    // SAFETY: the caller's contract, passed on.
    unsafe { batch_call(scene, rays, occluded, "occluded", n, opts, occluded_batch) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_whose_working_memory_does_not_fit_is_an_error_not_an_abort() {
        // 2^30 rays need at least their 48-byte records and 48-byte slots: 96 GiB > 64 GiB.
        let e = check_len(1 << 30, Some(64 << 30)).unwrap_err();
        assert_eq!(e.code, crate::capi::CLUSTRAY_ERROR_INVALID_ARGUMENT);
        assert!(e.message.contains("smaller batches"), "{}", e.message);
        assert!(e.message.contains("64.0 GiB available"), "{}", e.message);
        assert!(check_len(1 << 20, Some(64 << 30)).is_ok());
        // Unknown memory: only the id limit applies.
        assert!(check_len(1 << 30, None).is_ok());
        assert!(check_len(u32::MAX as usize + 1, None).is_err());
    }

    /// Knobs left at 0 take the device's shape, given ones replace it, and the derived-grid
    /// value reaches the grid as 0 (derived) on either device.
    #[test]
    fn zero_knobs_take_the_device_shape() {
        use super::super::types::{CLUSTRAY_BACKEND_BVH, CLUSTRAY_BACKEND_EMBREE};
        let embree = BackendKind::new(CLUSTRAY_BACKEND_EMBREE, 1)
            .unwrap_or_else(|e| panic!("embree device: {}", e.message));
        // Without the feature `bvh` the shape is checked on Embree twice.
        let bvh_kind = if cfg!(feature = "bvh") {
            CLUSTRAY_BACKEND_BVH
        } else {
            CLUSTRAY_BACKEND_EMBREE
        };
        let bvh =
            BackendKind::new(bvh_kind, 1).unwrap_or_else(|e| panic!("bvh device: {}", e.message));
        let p = cluster_params(&bvh, 0.0, 0, 0).expect("valid");
        assert_eq!(p, ClusterParams::default());
        let p = cluster_params(&embree, 0.0, 0, 0).expect("valid");
        assert_eq!(p, ClusterParams::default());
        let p = cluster_params(&bvh, 20.0, CLUSTRAY_CLUSTER_CELLS_DERIVED, 0).expect("valid");
        assert_eq!((p.angle_deg, p.cells, p.max_cluster), (20.0, 0, 4096));
        let p = cluster_params(&embree, 0.0, 16, 256).expect("valid");
        assert_eq!((p.angle_deg, p.cells, p.max_cluster), (45.0, 16, 256));
        assert!(p.min_cluster <= p.max_cluster);
        assert!(cluster_params(&bvh, 0.0, 5000, 0).is_err());
    }
}
