//! The Embree backend: one Embree triangle geometry over the scene mesh, and the submission
//! modes (`--embree-mode`) a stream is handed to Embree in.

use super::{Backend, StreamKind};
use crate::embree::{
    BuildQuality, Device, PacketWidth, Scene, SceneBuilder, SceneFlags, StreamFlag, Submission,
    HAS_STREAMS,
};
use crate::error::SettingError;
use crate::ray::{HitFilter, Ray, RayHit, INVALID_ID};
use crate::scene::Mesh;
use crate::Error;
use std::sync::Arc;

/// How the Embree backend submits a stream (`--embree-mode`).
///
/// Which modes exist depends on the Embree clustray is linked with: the stream modes need
/// Embree 3's `rtcIntersect1M`, which Embree 4 removed ([`EmbreeMode::available`]); asking for
/// one there is an error naming the mode and the version ([`EmbreeMode::check`]), never a
/// quiet change of method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EmbreeMode {
    /// The measured-fastest choice per stream kind and Embree generation (README, "Embree
    /// modes"; [`EmbreeMode::resolve`]).
    #[default]
    Auto,
    /// `rtcIntersect1M` / `rtcOccluded1M` with the coherent flag (Embree 3 only).
    CoherentStream,
    /// `rtcIntersect1M` / `rtcOccluded1M` with the incoherent flag (Embree 3 only).
    IncoherentStream,
    /// A loop of `rtcIntersect1` / `rtcOccluded1`.
    Single,
    /// SIMD packets of four consecutive rays (`rtcIntersect4` / `rtcOccluded4`).
    Packet4,
    /// SIMD packets of eight consecutive rays (`rtcIntersect8` / `rtcOccluded8`).
    Packet8,
    /// SIMD packets of sixteen consecutive rays (`rtcIntersect16` / `rtcOccluded16`).
    Packet16,
    /// Packets of four with the coherent hint (`RTC_RAY_QUERY_FLAG_COHERENT` on Embree 4).
    CoherentPacket4,
    /// Packets of eight with the coherent hint.
    CoherentPacket8,
    /// Packets of sixteen with the coherent hint.
    CoherentPacket16,
}

impl EmbreeMode {
    /// Every mode, `auto` first, in the order reports and help text list them.
    pub const ALL: [EmbreeMode; 10] = [
        EmbreeMode::Auto,
        EmbreeMode::CoherentStream,
        EmbreeMode::IncoherentStream,
        EmbreeMode::Single,
        EmbreeMode::Packet4,
        EmbreeMode::Packet8,
        EmbreeMode::Packet16,
        EmbreeMode::CoherentPacket4,
        EmbreeMode::CoherentPacket8,
        EmbreeMode::CoherentPacket16,
    ];

    /// Parses a `--embree-mode` value (any mode, available or not: see [`EmbreeMode::check`]).
    pub fn parse(s: &str) -> Option<EmbreeMode> {
        EmbreeMode::ALL.into_iter().find(|m| m.as_str() == s)
    }

    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            EmbreeMode::Auto => "auto",
            EmbreeMode::CoherentStream => "coherent-stream",
            EmbreeMode::IncoherentStream => "incoherent-stream",
            EmbreeMode::Single => "single",
            EmbreeMode::Packet4 => "packet4",
            EmbreeMode::Packet8 => "packet8",
            EmbreeMode::Packet16 => "packet16",
            EmbreeMode::CoherentPacket4 => "coherent-packet4",
            EmbreeMode::CoherentPacket8 => "coherent-packet8",
            EmbreeMode::CoherentPacket16 => "coherent-packet16",
        }
    }

    /// True if the linked Embree has this mode (the stream modes need Embree 3).
    pub fn available(self) -> bool {
        !self.is_stream() || HAS_STREAMS
    }

    /// The modes the linked Embree has, `auto` first.
    pub fn available_modes() -> Vec<EmbreeMode> {
        EmbreeMode::ALL
            .into_iter()
            .filter(|m| m.available())
            .collect()
    }

    /// The available modes' spellings, for help text and error messages (`"auto, single, ..."`).
    pub fn available_list() -> String {
        let names: Vec<&str> = EmbreeMode::available_modes()
            .into_iter()
            .map(EmbreeMode::as_str)
            .collect();
        names.join(", ")
    }

    /// `Ok` if the linked Embree has this mode; else an error on the setting `embree_mode`
    /// naming the mode and the Embree version (`--embree-mode` on the command line).
    pub fn check(self) -> Result<(), SettingError> {
        if self.available() {
            return Ok(());
        }
        Err(SettingError::new(
            "embree_mode",
            self.as_str(),
            format!(
                "needs Embree 3's ray-stream API (rtcIntersect1M), and this clustray is linked \
                 with Embree {}, which has none; available modes: {}",
                embree_version(),
                EmbreeMode::available_list()
            ),
        ))
    }

    fn is_stream(self) -> bool {
        matches!(
            self,
            EmbreeMode::CoherentStream | EmbreeMode::IncoherentStream
        )
    }

    /// [`EmbreeMode::resolve`] on a scene with or without instancing: on an instanced scene
    /// the modes with Embree's coherent flag are replaced by their incoherent twins (stream,
    /// packets of the same width). Embree 3.13.5 with the coherent flag did not return on
    /// instanced scenes: `render --embree-mode coherent-stream` of `gen-scene --instances
    /// 1000`, 64x64 at 1 spp, still running after 60 s (every other mode: milliseconds), and
    /// `coherent-packet16` on `tests/instancing.rs`'s cubes (AVX-512 machine); `auto` picks
    /// the coherent stream for camera rays.
    pub fn resolve_on(self, kind: StreamKind, instanced: bool) -> EmbreeMode {
        match self.resolve(kind) {
            m if !instanced => m,
            EmbreeMode::CoherentStream => EmbreeMode::IncoherentStream,
            EmbreeMode::CoherentPacket4 => EmbreeMode::Packet4,
            EmbreeMode::CoherentPacket8 => EmbreeMode::Packet8,
            EmbreeMode::CoherentPacket16 => EmbreeMode::Packet16,
            m => m,
        }
    }

    /// The concrete mode used for a stream of this kind: itself, or for `auto` the fastest
    /// measured on this Embree generation (BENCHMARKS.md, "Embree modes"). Embree 3: coherent
    /// stream for camera rays, incoherent stream per cluster, a `rtcIntersect1` loop for
    /// unordered rays. Embree 4 (no streams): see [`AUTO_EMBREE4`].
    pub fn resolve(self, kind: StreamKind) -> EmbreeMode {
        if self != EmbreeMode::Auto {
            return self;
        }
        let [primary, cluster, unordered] = if HAS_STREAMS {
            [
                EmbreeMode::CoherentStream,
                EmbreeMode::IncoherentStream,
                EmbreeMode::Single,
            ]
        } else {
            AUTO_EMBREE4
        };
        match kind {
            StreamKind::Primary => primary,
            StreamKind::Cluster => cluster,
            StreamKind::Unordered => unordered,
        }
    }

    /// The safe layer's submission for a concrete (resolved) mode; `auto` as `single`.
    pub(crate) fn submission(self) -> Result<Submission, SettingError> {
        self.check()?;
        let packet = |w, f| Ok(Submission::packet(w, f));
        match self {
            EmbreeMode::Auto | EmbreeMode::Single => Ok(Submission::single()),
            EmbreeMode::CoherentStream => Submission::stream(StreamFlag::Coherent),
            EmbreeMode::IncoherentStream => Submission::stream(StreamFlag::Incoherent),
            EmbreeMode::Packet4 => packet(PacketWidth::Four, StreamFlag::Incoherent),
            EmbreeMode::Packet8 => packet(PacketWidth::Eight, StreamFlag::Incoherent),
            EmbreeMode::Packet16 => packet(PacketWidth::Sixteen, StreamFlag::Incoherent),
            EmbreeMode::CoherentPacket4 => packet(PacketWidth::Four, StreamFlag::Coherent),
            EmbreeMode::CoherentPacket8 => packet(PacketWidth::Eight, StreamFlag::Coherent),
            EmbreeMode::CoherentPacket16 => packet(PacketWidth::Sixteen, StreamFlag::Coherent),
        }
        .map_err(|e| SettingError::new("embree_mode", self.as_str(), e.message))
    }
}

/// What `auto` uses on Embree 4 for camera rays, clusters and unordered rays, in that order:
/// the fastest of the modes Embree 4 has, measured per ray kind (BENCHMARKS.md, "Embree 4"):
/// the coherent hint pays on camera packets only (it halves the speed of secondary rays, as
/// Embree 3's coherent streams do), and packets of eight beat the single-ray loop a little on
/// secondary rays in every order measured.
pub const AUTO_EMBREE4: [EmbreeMode; 3] = [
    EmbreeMode::CoherentPacket8,
    EmbreeMode::Packet8,
    EmbreeMode::Packet8,
];

/// The Embree version clustray is linked with, as `"4.3.3"` (the headers' version string).
pub fn embree_version() -> &'static str {
    crate::embree::EMBREE_VERSION
}

/// The submissions of one mode per stream kind, resolved once when the backend is made.
#[derive(Clone, Copy, Debug)]
struct Submissions([Submission; 3]);

impl Submissions {
    /// The submissions of `mode` on a scene with or without `instances`
    /// ([`EmbreeMode::resolve_on`]).
    fn new(mode: EmbreeMode, instances: bool) -> Result<Submissions, SettingError> {
        // The mode asked for must exist on the linked Embree, even where it is replaced.
        mode.check()?;
        let of = |k| mode.resolve_on(k, instances).submission();
        Ok(Submissions([
            of(StreamKind::Primary)?,
            of(StreamKind::Cluster)?,
            of(StreamKind::Unordered)?,
        ]))
    }

    fn get(&self, kind: StreamKind) -> Submission {
        self.0[match kind {
            StreamKind::Primary => 0,
            StreamKind::Cluster => 1,
            StreamKind::Unordered => 2,
        }]
    }
}

/// Embree tracing backend.
pub struct EmbreeBackend {
    scene: Scene,
    mode: EmbreeMode,
    submit: Submissions,
    /// How hits on instances are turned into the mesh's numbering, for a mesh with instancing.
    instances: Option<Placements>,
}

/// A mesh's prototypes as Embree scenes, placed by instance geometries of the top scene; and
/// what turns Embree's hits on them into clustray's (`inst_id` the mesh's instance index,
/// `prim_id` the triangle's index in the mesh, `Ng` in scene space).
struct Placements {
    /// Per top-scene geometry id: the mesh's instance index (`INVALID_ID` for the world
    /// triangles' geometry).
    instance_of_geom: Vec<u32>,
    /// Per instance: the first triangle of its prototype.
    first_triangle: Vec<u32>,
    instances: Vec<crate::scene::Instance>,
}

impl Placements {
    /// Builds one Embree scene per prototype (its triangles with their own vertex range) and
    /// attaches an instance geometry per placement to `top`.
    fn attach(
        device: &Device,
        mesh: &Mesh,
        quality: BuildQuality,
        filter: Option<Arc<dyn HitFilter>>,
        top: &mut SceneBuilder,
    ) -> Result<Placements, Error> {
        let inst = &mesh.instancing;
        let mut children = Vec::with_capacity(inst.prototypes.len());
        for r in &inst.prototypes {
            let tris = &mesh.indices[r.start as usize..r.end as usize];
            let lo = tris.iter().flatten().copied().min().unwrap_or(0);
            let hi = tris.iter().flatten().copied().max().map_or(0, |h| h + 1);
            let local: Vec<[u32; 3]> = tris.iter().map(|t| t.map(|i| i - lo)).collect();
            let mut b = SceneBuilder::new(device, quality, SceneFlags::default())?;
            let id = b.attach_triangles(&mesh.positions[lo as usize..hi as usize], &local)?;
            if let Some(f) = &filter {
                b.set_hit_filter_offset(id, f.clone(), r.start)?;
            }
            children.push(Arc::new(b.commit()?));
        }
        let mut instance_of_geom = vec![INVALID_ID];
        let mut first_triangle = Vec::with_capacity(inst.instances.len());
        for (k, i) in inst.instances.iter().enumerate() {
            let p = i.prototype() as usize;
            let id = top.attach_instance(&children[p], &i.to_world().to_cols_array())? as usize;
            if instance_of_geom.len() <= id {
                instance_of_geom.resize(id + 1, INVALID_ID);
            }
            instance_of_geom[id] = k as u32;
            first_triangle.push(inst.prototypes[p].start);
        }
        Ok(Placements {
            instance_of_geom,
            first_triangle,
            instances: inst.instances.clone(),
        })
    }

    /// Turns the hits on instances into the mesh's numbering and scene-space normals.
    fn renumber(&self, rays: &mut [RayHit]) {
        for rh in rays {
            let h = &mut rh.hit;
            if h.geom_id == INVALID_ID || h.inst_id == INVALID_ID {
                continue;
            }
            let Some(&k) = self.instance_of_geom.get(h.inst_id as usize) else {
                continue;
            };
            if k == INVALID_ID {
                continue;
            }
            let ng = self.instances[k as usize].normal(h.ng());
            h.ng_x = ng.x;
            h.ng_y = ng.y;
            h.ng_z = ng.z;
            h.prim_id += self.first_triangle[k as usize];
            h.geom_id = 0;
            h.inst_id = k;
        }
    }
}

impl EmbreeBackend {
    /// Builds an Embree scene (high quality) over `mesh` on `device`.
    ///
    /// Errors: [`Error::Setting`] (`embree_mode`) for a mode the linked Embree does not have,
    /// [`Error::Embree`] for Embree's own.
    pub fn new(device: &Device, mesh: &Mesh, mode: EmbreeMode) -> Result<Self, Error> {
        EmbreeBackend::with_quality(device, mesh, mode, BuildQuality::High)
    }

    /// Builds an Embree scene of the given build quality (`High` is what the renderer and the
    /// benchmarks use; `Medium` leaves out Embree's spatial splits, for comparing trees).
    pub fn with_quality(
        device: &Device,
        mesh: &Mesh,
        mode: EmbreeMode,
        quality: BuildQuality,
    ) -> Result<Self, Error> {
        EmbreeBackend::with_filter(device, mesh, mode, quality, None)
    }

    /// [`EmbreeBackend::with_quality`] with a test every candidate hit must pass (alpha
    /// cut-outs: an Embree intersection and occlusion filter function).
    pub fn with_filter(
        device: &Device,
        mesh: &Mesh,
        mode: EmbreeMode,
        quality: BuildQuality,
        filter: Option<Arc<dyn HitFilter>>,
    ) -> Result<Self, Error> {
        let submit = Submissions::new(mode, !mesh.instancing.is_empty())?;
        let mut b = SceneBuilder::new(device, quality, SceneFlags::default())?;
        let world = mesh.world_triangles();
        let id = b.attach_triangles(&mesh.positions, &mesh.indices[..world])?;
        if let Some(f) = &filter {
            b.set_hit_filter(id, f.clone())?;
        }
        let instances = if mesh.instancing.is_empty() {
            None
        } else {
            Some(Placements::attach(device, mesh, quality, filter, &mut b)?)
        };
        Ok(EmbreeBackend {
            scene: b.commit()?,
            mode,
            submit,
            instances,
        })
    }

    /// The submission mode.
    pub fn mode(&self) -> EmbreeMode {
        self.mode
    }

    /// The committed Embree scene (its hits on instances in Embree's numbering: trace through
    /// the backend for the mesh's).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// True when the scene has instances.
    pub fn is_instanced(&self) -> bool {
        self.instances.is_some()
    }

    /// Closest hits submitted as `how` (the benchmarks' per-mode views), numbered as
    /// [`Backend::intersect`] numbers them.
    pub(crate) fn intersect_as(&self, rays: &mut [RayHit], how: Submission) {
        self.scene.intersect(rays, how);
        if let Some(p) = &self.instances {
            p.renumber(rays);
        }
    }

    /// Occlusion submitted as `how`.
    pub(crate) fn occluded_as(&self, rays: &mut [Ray], how: Submission) {
        self.scene.occluded(rays, how);
    }
}

impl Backend for EmbreeBackend {
    fn name(&self) -> &'static str {
        "embree"
    }

    fn intersect(&self, rays: &mut [RayHit], kind: StreamKind) {
        self.intersect_as(rays, self.submit.get(kind));
    }

    fn occluded(&self, rays: &mut [Ray], kind: StreamKind) {
        self.occluded_as(rays, self.submit.get(kind));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_parses_from_its_spelling_and_nothing_else_does() {
        for m in EmbreeMode::ALL {
            assert_eq!(EmbreeMode::parse(m.as_str()), Some(m));
        }
        for bad in ["", "stream", "packet2", "Packet8", "coherent"] {
            assert_eq!(EmbreeMode::parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn auto_resolves_to_modes_the_linked_embree_has() {
        for kind in [
            StreamKind::Primary,
            StreamKind::Cluster,
            StreamKind::Unordered,
        ] {
            let m = EmbreeMode::Auto.resolve(kind);
            assert_ne!(m, EmbreeMode::Auto);
            assert!(m.available(), "{kind:?} -> {m:?}");
            assert!(m.submission().is_ok());
        }
        assert_eq!(
            EmbreeMode::Packet8.resolve(StreamKind::Primary),
            EmbreeMode::Packet8
        );
    }

    #[test]
    fn a_mode_the_linked_embree_lacks_is_an_error_naming_it_and_the_version() {
        for m in [EmbreeMode::CoherentStream, EmbreeMode::IncoherentStream] {
            let checked = m.check();
            assert_eq!(checked.is_ok(), HAS_STREAMS, "{checked:?}");
            match checked {
                Ok(()) => {}
                Err(e) => {
                    assert_eq!(e.setting, "embree_mode");
                    assert_eq!(e.value, m.as_str());
                    assert!(e.rule.contains(embree_version()), "{e}");
                    assert!(e.rule.contains("packet8"), "{e}");
                    assert!(!EmbreeMode::available_list().contains("stream"));
                }
            }
        }
        // Everything but the streams exists on both generations.
        for m in EmbreeMode::ALL {
            if !m.is_stream() {
                assert!(m.check().is_ok(), "{m:?}");
            }
        }
    }
}
