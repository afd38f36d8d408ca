//! Queries on a committed scene: one ray at a time, SIMD packets of 4, 8 or 16 rays, and (Embree 3
//! only) ray streams.
//!
//! This is where the two Embree generations differ for a caller, and the only place: Embree 3
//! passes an `RTCIntersectContext` (with the coherence hint in it) and has the stream API
//! `rtcIntersect1M`; Embree 4 passes `RTCIntersectArguments` / `RTCOccludedArguments` (the hint
//! becomes a ray query flag), has no stream API, and its `RTCHit` carries an instance primitive id
//! that makes `RTCRayHit` 96 bytes instead of clustray's 80-byte [`RayHit`], so single rays are
//! copied through an `RTCRayHit` on the stack there. A [`Submission`] can only be made for what
//! the linked Embree has, so asking for a stream on Embree 4 is an error when the submission is
//! chosen, not a silent change of method when rays are traced.

use super::device::EmbreeError;
use super::scene::Scene;
use crate::ray::{Ray, RayHit};
use clustray_sys::embree as rtc;

/// The major version of the Embree clustray is linked with (3 or 4), fixed when `clustray-sys`
/// was built. [`super::Device::version`] gives the full version of the library loaded.
pub const EMBREE_MAJOR: u32 = rtc::MAJOR;

/// The Embree version of the headers clustray was built with (`RTC_VERSION_STRING`, e.g.
/// `"4.3.3"`); the Debian package's library is the same release.
pub const EMBREE_VERSION: &str = version_string(rtc::RTC_VERSION_STRING);

/// The text of a NUL-terminated C string constant, without its NUL.
const fn version_string(bytes: &'static [u8]) -> &'static str {
    let (text, _nul) = bytes.split_at(bytes.len() - 1);
    match std::str::from_utf8(text) {
        Ok(s) => s,
        Err(_) => "unknown",
    }
}

/// Whether the linked Embree has the ray-stream API (`rtcIntersect1M`; Embree 3 only).
pub const HAS_STREAMS: bool = cfg!(embree3);

/// The coherence hint passed with a query (Embree 3's `RTC_INTERSECT_CONTEXT_FLAG_*`, Embree 4's
/// `RTC_RAY_QUERY_FLAG_*`).
///
/// Embree 3 cuts coherent streams into SoA packets, which pays only when the rays of a packet
/// really travel together (camera rays, tight clusters); what the hint does elsewhere is up to
/// the Embree build, which is why each use of it is measured (BENCHMARKS.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamFlag {
    /// Rays of the stream are coherent.
    Coherent,
    /// Rays are incoherent.
    Incoherent,
}

/// The lane count of a SIMD packet query (`rtcIntersect4/8/16`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketWidth {
    /// `rtcIntersect4` / `rtcOccluded4`.
    Four,
    /// `rtcIntersect8` / `rtcOccluded8`.
    Eight,
    /// `rtcIntersect16` / `rtcOccluded16`.
    Sixteen,
}

/// How a slice of rays is handed to Embree. Made only for a method the linked Embree has:
/// [`Submission::stream`] fails on Embree 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Submission(How);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum How {
    Single,
    Packet(PacketWidth, StreamFlag),
    #[cfg(embree3)]
    Stream(StreamFlag),
}

impl Submission {
    /// One `rtcIntersect1` / `rtcOccluded1` call per ray.
    pub fn single() -> Submission {
        Submission(How::Single)
    }

    /// Consecutive rays in SIMD packets of `width` lanes; a last short packet leaves its
    /// missing lanes invalid.
    pub fn packet(width: PacketWidth, flag: StreamFlag) -> Submission {
        Submission(How::Packet(width, flag))
    }

    /// The whole slice as one ray stream (`rtcIntersect1M`), or an error naming the version
    /// when the linked Embree has no stream API (Embree 4).
    pub fn stream(flag: StreamFlag) -> Result<Submission, EmbreeError> {
        #[cfg(embree3)]
        {
            Ok(Submission(How::Stream(flag)))
        }
        #[cfg(embree4)]
        {
            let _ = flag;
            Err(EmbreeError {
                code: "RTC_ERROR_INVALID_OPERATION",
                message: format!(
                    "ray streams (rtcIntersect1M) are an Embree 3 API; this clustray is linked \
                     with Embree {EMBREE_MAJOR}, which has none (use packets or single rays)"
                ),
            })
        }
    }
}

#[cfg(embree3)]
fn context(flag: StreamFlag) -> rtc::RTCIntersectContext {
    let mut ctx = rtc::rtc_init_intersect_context();
    ctx.flags = match flag {
        StreamFlag::Coherent => rtc::RTCIntersectContextFlags_RTC_INTERSECT_CONTEXT_FLAG_COHERENT,
        StreamFlag::Incoherent => {
            rtc::RTCIntersectContextFlags_RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT
        }
    };
    ctx
}

#[cfg(embree4)]
fn query_flags(flag: StreamFlag) -> rtc::RTCRayQueryFlags {
    match flag {
        StreamFlag::Coherent => rtc::RTCRayQueryFlags_RTC_RAY_QUERY_FLAG_COHERENT,
        StreamFlag::Incoherent => rtc::RTCRayQueryFlags_RTC_RAY_QUERY_FLAG_INCOHERENT,
    }
}

/// Largest stream handed to Embree in one call (`M` is an `unsigned int`).
#[cfg(embree3)]
const MAX_STREAM: usize = 1 << 30;

/// A packet's valid mask: -1 for the lanes in use, 0 for the rest. Embree reads it with
/// aligned vector loads (`rtcIntersect4/8/16` need it aligned as the packet: 16, 32, 64 bytes;
/// a 4-byte aligned array crashed Embree 3's AVX-512 kernels), so it is aligned for the widest.
#[repr(C, align(64))]
struct ValidMask<const W: usize>([i32; W]);

impl<const W: usize> ValidMask<W> {
    fn as_ptr(&self) -> *const i32 {
        self.0.as_ptr()
    }
}

/// Copies `src` into lanes of packet `p` and returns the valid mask (-1 for the lanes filled, 0
/// for the rest); `back` writes the packet's results into the records. One body per width.
macro_rules! packet_io {
    ($ray:ident, $rayhit:ident, $to_ray:ident, $to_rayhit:ident, $from_rayhit:ident, $w:literal) => {
        fn $to_ray<'a>(rays: impl Iterator<Item = &'a Ray>, p: &mut rtc::$ray) -> ValidMask<$w> {
            let mut valid = ValidMask([0i32; $w]);
            for (i, r) in rays.enumerate() {
                valid.0[i] = -1;
                p.org_x[i] = r.org_x;
                p.org_y[i] = r.org_y;
                p.org_z[i] = r.org_z;
                p.tnear[i] = r.tnear;
                p.dir_x[i] = r.dir_x;
                p.dir_y[i] = r.dir_y;
                p.dir_z[i] = r.dir_z;
                p.time[i] = r.time;
                p.tfar[i] = r.tfar;
                p.mask[i] = r.mask;
                p.id[i] = r.id;
                p.flags[i] = r.flags;
            }
            valid
        }

        fn $to_rayhit(chunk: &[RayHit], p: &mut rtc::$rayhit) -> ValidMask<$w> {
            let valid = $to_ray(chunk.iter().map(|r| &r.ray), &mut p.ray);
            // Embree writes a lane's hit only when it hits: a miss keeps the record's own.
            for (i, r) in chunk.iter().enumerate() {
                let h = &r.hit;
                p.hit.Ng_x[i] = h.ng_x;
                p.hit.Ng_y[i] = h.ng_y;
                p.hit.Ng_z[i] = h.ng_z;
                p.hit.u[i] = h.u;
                p.hit.v[i] = h.v;
                p.hit.primID[i] = h.prim_id;
                p.hit.geomID[i] = h.geom_id;
                p.hit.instID[0][i] = h.inst_id;
            }
            valid
        }

        fn $from_rayhit(p: &rtc::$rayhit, chunk: &mut [RayHit]) {
            for (i, r) in chunk.iter_mut().enumerate() {
                r.ray.tfar = p.ray.tfar[i];
                let h = &mut r.hit;
                h.ng_x = p.hit.Ng_x[i];
                h.ng_y = p.hit.Ng_y[i];
                h.ng_z = p.hit.Ng_z[i];
                h.u = p.hit.u[i];
                h.v = p.hit.v[i];
                h.prim_id = p.hit.primID[i];
                h.geom_id = p.hit.geomID[i];
                h.inst_id = p.hit.instID[0][i];
            }
        }
    };
}

packet_io!(RTCRay4, RTCRayHit4, to_ray4, to_rayhit4, from_rayhit4, 4);
packet_io!(RTCRay8, RTCRayHit8, to_ray8, to_rayhit8, from_rayhit8, 8);
packet_io!(
    RTCRay16,
    RTCRayHit16,
    to_ray16,
    to_rayhit16,
    from_rayhit16,
    16
);

/// The packet loops of one width: `$isect` / `$occl` are Embree's packet calls.
macro_rules! packet_loops {
    ($intersect:ident, $occluded:ident, $ray:ident, $rayhit:ident, $to_ray:ident,
     $to_rayhit:ident, $from_rayhit:ident, $isect:ident, $occl:ident, $w:literal) => {
        fn $intersect(scene: rtc::RTCScene, rays: &mut [RayHit], flag: StreamFlag) {
            #[cfg(embree3)]
            let mut ctx = context(flag);
            #[cfg(embree4)]
            let mut args = rtc::rtc_init_intersect_arguments(query_flags(flag));
            let mut p = rtc::$rayhit::default();
            for chunk in rays.chunks_mut($w) {
                let valid = $to_rayhit(chunk, &mut p);
                // SAFETY: `p` is an aligned packet (bindgen keeps the header's alignment) and
                // `valid` its lane mask, aligned to 64 bytes, both living for the call; the
                // context/arguments block is initialised as the header's inline initialiser
                // does; the scene is committed.
                #[cfg(embree3)]
                unsafe {
                    rtc::$isect(valid.as_ptr(), scene, &mut ctx, &mut p)
                };
                // SAFETY: as above.
                #[cfg(embree4)]
                unsafe {
                    rtc::$isect(valid.as_ptr(), scene, &mut p, &mut args)
                };
                $from_rayhit(&p, chunk);
            }
        }

        fn $occluded(scene: rtc::RTCScene, rays: &mut [Ray], flag: StreamFlag) {
            #[cfg(embree3)]
            let mut ctx = context(flag);
            #[cfg(embree4)]
            let mut args = rtc::rtc_init_occluded_arguments(query_flags(flag));
            let mut p = rtc::$ray::default();
            for chunk in rays.chunks_mut($w) {
                let valid = $to_ray(chunk.iter(), &mut p);
                // SAFETY: as in the closest-hit loop, for a ray packet.
                #[cfg(embree3)]
                unsafe {
                    rtc::$occl(valid.as_ptr(), scene, &mut ctx, &mut p)
                };
                // SAFETY: as above.
                #[cfg(embree4)]
                unsafe {
                    rtc::$occl(valid.as_ptr(), scene, &mut p, &mut args)
                };
                for (i, r) in chunk.iter_mut().enumerate() {
                    r.tfar = p.tfar[i];
                }
            }
        }
    };
}

packet_loops!(
    intersect4,
    occluded4,
    RTCRay4,
    RTCRayHit4,
    to_ray4,
    to_rayhit4,
    from_rayhit4,
    rtcIntersect4,
    rtcOccluded4,
    4
);
packet_loops!(
    intersect8,
    occluded8,
    RTCRay8,
    RTCRayHit8,
    to_ray8,
    to_rayhit8,
    from_rayhit8,
    rtcIntersect8,
    rtcOccluded8,
    8
);
packet_loops!(
    intersect16,
    occluded16,
    RTCRay16,
    RTCRayHit16,
    to_ray16,
    to_rayhit16,
    from_rayhit16,
    rtcIntersect16,
    rtcOccluded16,
    16
);

impl Scene {
    /// Closest hit of one ray (`rtcIntersect1`, incoherent).
    #[inline]
    pub fn intersect1(&self, rayhit: &mut RayHit) {
        #[cfg(embree3)]
        {
            let mut ctx = context(StreamFlag::Incoherent);
            // SAFETY: `RayHit` has Embree 3's `RTCRayHit` layout and alignment (checked at
            // compile time in `ray.rs`); the scene is committed and `ctx` lives for the call.
            unsafe {
                rtc::rtcIntersect1(
                    self.raw(),
                    &mut ctx,
                    rayhit as *mut RayHit as *mut rtc::RTCRayHit,
                )
            };
        }
        #[cfg(embree4)]
        {
            let mut args = rtc::rtc_init_intersect_arguments(query_flags(StreamFlag::Incoherent));
            let mut rh = rtc::RTCRayHit {
                ray: to_rtc_ray(&rayhit.ray),
                hit: rtc::RTCHit {
                    Ng_x: rayhit.hit.ng_x,
                    Ng_y: rayhit.hit.ng_y,
                    Ng_z: rayhit.hit.ng_z,
                    u: rayhit.hit.u,
                    v: rayhit.hit.v,
                    primID: rayhit.hit.prim_id,
                    geomID: rayhit.hit.geom_id,
                    instID: [rayhit.hit.inst_id],
                    ..Default::default()
                },
            };
            // SAFETY: `rh` is an aligned `RTCRayHit` and `args` an initialised argument block,
            // both on this stack frame for the call; the scene is committed.
            unsafe { rtc::rtcIntersect1(self.raw(), &mut rh, &mut args) };
            rayhit.ray.tfar = rh.ray.tfar;
            let h = &mut rayhit.hit;
            h.ng_x = rh.hit.Ng_x;
            h.ng_y = rh.hit.Ng_y;
            h.ng_z = rh.hit.Ng_z;
            h.u = rh.hit.u;
            h.v = rh.hit.v;
            h.prim_id = rh.hit.primID;
            h.geom_id = rh.hit.geomID;
            h.inst_id = rh.hit.instID[0];
        }
    }

    /// Occlusion of one ray (`rtcOccluded1`): sets `tfar = -inf` if something blocks it.
    #[inline]
    pub fn occluded1(&self, ray: &mut Ray) {
        // SAFETY (both arms): `Ray` has `RTCRay`'s layout and alignment in both Embree
        // generations (checked at compile time in `ray.rs`); the scene is committed and the
        // context / arguments live for the call.
        #[cfg(embree3)]
        unsafe {
            let mut ctx = context(StreamFlag::Incoherent);
            rtc::rtcOccluded1(self.raw(), &mut ctx, ray as *mut Ray as *mut rtc::RTCRay)
        };
        #[cfg(embree4)]
        unsafe {
            let mut args = rtc::rtc_init_occluded_arguments(query_flags(StreamFlag::Incoherent));
            rtc::rtcOccluded1(self.raw(), ray as *mut Ray as *mut rtc::RTCRay, &mut args)
        };
    }

    /// Closest hits of `rays`, submitted as `how` says. Each record's result stays in its own
    /// slot whatever order Embree works in.
    pub fn intersect(&self, rays: &mut [RayHit], how: Submission) {
        match how.0 {
            How::Single => rays.iter_mut().for_each(|r| self.intersect1(r)),
            How::Packet(PacketWidth::Four, flag) => intersect4(self.raw(), rays, flag),
            How::Packet(PacketWidth::Eight, flag) => intersect8(self.raw(), rays, flag),
            How::Packet(PacketWidth::Sixteen, flag) => intersect16(self.raw(), rays, flag),
            #[cfg(embree3)]
            How::Stream(flag) => {
                let mut ctx = context(flag);
                for chunk in rays.chunks_mut(MAX_STREAM) {
                    // SAFETY: `chunk` is a valid, 16-byte aligned array of `RTCRayHit`-layout
                    // records of length <= 2^30 with stride 80; scene committed.
                    unsafe {
                        rtc::rtcIntersect1M(
                            self.raw(),
                            &mut ctx,
                            chunk.as_mut_ptr() as *mut rtc::RTCRayHit,
                            chunk.len() as u32,
                            std::mem::size_of::<RayHit>(),
                        )
                    };
                }
            }
        }
    }

    /// Occlusion of `rays` (`tfar = -inf` where blocked), submitted as `how` says.
    pub fn occluded(&self, rays: &mut [Ray], how: Submission) {
        match how.0 {
            How::Single => rays.iter_mut().for_each(|r| self.occluded1(r)),
            How::Packet(PacketWidth::Four, flag) => occluded4(self.raw(), rays, flag),
            How::Packet(PacketWidth::Eight, flag) => occluded8(self.raw(), rays, flag),
            How::Packet(PacketWidth::Sixteen, flag) => occluded16(self.raw(), rays, flag),
            #[cfg(embree3)]
            How::Stream(flag) => {
                let mut ctx = context(flag);
                for chunk in rays.chunks_mut(MAX_STREAM) {
                    // SAFETY: as in `intersect`, for `RTCRay`-layout records of stride 48.
                    unsafe {
                        rtc::rtcOccluded1M(
                            self.raw(),
                            &mut ctx,
                            chunk.as_mut_ptr() as *mut rtc::RTCRay,
                            chunk.len() as u32,
                            std::mem::size_of::<Ray>(),
                        )
                    };
                }
            }
        }
    }
}

#[cfg(embree4)]
fn to_rtc_ray(r: &Ray) -> rtc::RTCRay {
    rtc::RTCRay {
        org_x: r.org_x,
        org_y: r.org_y,
        org_z: r.org_z,
        tnear: r.tnear,
        dir_x: r.dir_x,
        dir_y: r.dir_y,
        dir_z: r.dir_z,
        time: r.time,
        tfar: r.tfar,
        mask: r.mask,
        id: r.id,
        flags: r.flags,
    }
}
