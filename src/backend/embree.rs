//! The Embree backend: one Embree triangle geometry over the scene mesh.

use super::{Backend, StreamKind};
use crate::embree::{
    BuildQuality, Device, EmbreeError, Scene, SceneBuilder, SceneFlags, StreamFlag,
};
use crate::ray::{HitFilter, Ray, RayHit};
use crate::scene::Mesh;
use std::sync::Arc;

/// How the Embree backend submits a stream (`--embree-mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EmbreeMode {
    /// The measured-fastest choice per stream kind (README, "Embree modes"): coherent stream
    /// for camera rays (1.7x `rtcIntersect1`), incoherent stream per cluster (1.2x), a plain
    /// `rtcIntersect1` loop for unordered rays.
    #[default]
    Auto,
    /// `rtcIntersect1M` / `rtcOccluded1M` with the coherent flag.
    CoherentStream,
    /// `rtcIntersect1M` / `rtcOccluded1M` with the incoherent flag.
    IncoherentStream,
    /// A loop of `rtcIntersect1` / `rtcOccluded1`.
    Single,
    /// SIMD packets of eight consecutive rays (`rtcIntersect8` / `rtcOccluded8`).
    Packet8,
}

impl EmbreeMode {
    /// Parses a `--embree-mode` value.
    pub fn parse(s: &str) -> Option<EmbreeMode> {
        Some(match s {
            "auto" => EmbreeMode::Auto,
            "coherent-stream" => EmbreeMode::CoherentStream,
            "incoherent-stream" => EmbreeMode::IncoherentStream,
            "single" => EmbreeMode::Single,
            "packet8" => EmbreeMode::Packet8,
            _ => return None,
        })
    }

    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            EmbreeMode::Auto => "auto",
            EmbreeMode::CoherentStream => "coherent-stream",
            EmbreeMode::IncoherentStream => "incoherent-stream",
            EmbreeMode::Single => "single",
            EmbreeMode::Packet8 => "packet8",
        }
    }

    /// The concrete submission used for a stream of this kind.
    fn resolve(self, kind: StreamKind) -> EmbreeMode {
        match (self, kind) {
            (EmbreeMode::Auto, StreamKind::Primary) => EmbreeMode::CoherentStream,
            (EmbreeMode::Auto, StreamKind::Cluster) => EmbreeMode::IncoherentStream,
            (EmbreeMode::Auto, StreamKind::Unordered) => EmbreeMode::Single,
            (m, _) => m,
        }
    }
}

/// Embree tracing backend.
pub struct EmbreeBackend {
    scene: Scene,
    mode: EmbreeMode,
}

impl EmbreeBackend {
    /// Builds an Embree scene (high quality) over `mesh` on `device`.
    pub fn new(device: &Device, mesh: &Mesh, mode: EmbreeMode) -> Result<Self, EmbreeError> {
        EmbreeBackend::with_quality(device, mesh, mode, BuildQuality::High)
    }

    /// Builds an Embree scene of the given build quality (`High` is what the renderer and the
    /// benchmarks use; `Medium` leaves out Embree's spatial splits, for comparing trees).
    pub fn with_quality(
        device: &Device,
        mesh: &Mesh,
        mode: EmbreeMode,
        quality: BuildQuality,
    ) -> Result<Self, EmbreeError> {
        let mut b = SceneBuilder::new(device, quality, SceneFlags::default())?;
        b.attach_triangles(&mesh.positions, &mesh.indices)?;
        Ok(EmbreeBackend {
            scene: b.commit()?,
            mode,
        })
    }

    /// [`EmbreeBackend::with_quality`] with a test every candidate hit must pass (alpha
    /// cut-outs: an Embree intersection and occlusion filter function).
    pub fn with_filter(
        device: &Device,
        mesh: &Mesh,
        mode: EmbreeMode,
        quality: BuildQuality,
        filter: Option<Arc<dyn HitFilter>>,
    ) -> Result<Self, EmbreeError> {
        let mut b = SceneBuilder::new(device, quality, SceneFlags::default())?;
        let id = b.attach_triangles(&mesh.positions, &mesh.indices)?;
        if let Some(f) = filter {
            b.set_hit_filter(id, f)?;
        }
        Ok(EmbreeBackend {
            scene: b.commit()?,
            mode,
        })
    }

    /// The submission mode.
    pub fn mode(&self) -> EmbreeMode {
        self.mode
    }

    /// The committed Embree scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}

impl Backend for EmbreeBackend {
    fn name(&self) -> &'static str {
        "embree"
    }

    fn intersect(&self, rays: &mut [RayHit], kind: StreamKind) {
        intersect_in(&self.scene, self.mode.resolve(kind), rays);
    }

    fn occluded(&self, rays: &mut [Ray], kind: StreamKind) {
        occluded_in(&self.scene, self.mode.resolve(kind), rays);
    }
}

/// Closest hits of `rays` on `scene`, submitted in `mode` (`Auto` as `Single`). The one place
/// a mode becomes Embree calls: the backend and the benchmark's views of one scene share it.
pub fn intersect_in(scene: &Scene, mode: EmbreeMode, rays: &mut [RayHit]) {
    match mode {
        EmbreeMode::CoherentStream => scene.intersect_stream(rays, StreamFlag::Coherent),
        EmbreeMode::IncoherentStream => scene.intersect_stream(rays, StreamFlag::Incoherent),
        EmbreeMode::Packet8 => scene.intersect8(rays, StreamFlag::Incoherent),
        EmbreeMode::Single | EmbreeMode::Auto => rays.iter_mut().for_each(|r| scene.intersect1(r)),
    }
}

/// Occlusion of `rays` on `scene`, submitted in `mode` (`Auto` as `Single`).
pub fn occluded_in(scene: &Scene, mode: EmbreeMode, rays: &mut [Ray]) {
    match mode {
        EmbreeMode::CoherentStream => scene.occluded_stream(rays, StreamFlag::Coherent),
        EmbreeMode::IncoherentStream => scene.occluded_stream(rays, StreamFlag::Incoherent),
        EmbreeMode::Packet8 => scene.occluded8(rays, StreamFlag::Incoherent),
        EmbreeMode::Single | EmbreeMode::Auto => rays.iter_mut().for_each(|r| scene.occluded1(r)),
    }
}
