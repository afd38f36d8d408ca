//! What the ranks send each other, as bytes or floats: render settings, the loaded scene and its
//! sky, and a rank's render counters.
//!
//! Structs are taken apart field by field with exhaustive patterns, so a field added to any of
//! them is a compile error here rather than a value silently left out of the message.

use clustray::render::{DepthStats, RenderStats};
use clustray::scene::{
    CameraDesc, Instance, Instancing, Material, MaterialKind, Mesh, PunctualKind, PunctualLight,
    Scene,
};
use clustray::sky::{Background, BackgroundSpec, EnvMapSpec, Sky, SkySpec, SunSpec};
use glam::Vec3;
use std::path::Path;

mod settings;
mod textures;

pub use settings::{get_settings, put_settings};
use settings::{order_code, order_of, Field};

/// Little-endian bytes.
#[derive(Default)]
pub struct Writer {
    /// The bytes written.
    pub bytes: Vec<u8>,
}

impl Writer {
    fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn vec3(&mut self, v: Vec3) {
        for x in v.to_array() {
            self.f32(x);
        }
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes.extend_from_slice(s.as_bytes());
    }
    /// A count, then the triples' 4-byte values, each written by `put`.
    fn triples<T: Copy>(&mut self, v: &[[T; 3]], put: fn(&mut Self, T)) {
        self.u64(v.len() as u64);
        self.bytes.reserve(v.len() * 12);
        for t in v {
            for &x in t {
                put(self, x);
            }
        }
    }
    fn triples_f32(&mut self, v: &[[f32; 3]]) {
        self.triples(v, Self::f32);
    }
    fn triples_u32(&mut self, v: &[[u32; 3]]) {
        self.triples(v, Self::u32);
    }
    fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(v.len() * 4);
        for x in v {
            self.u32(*x);
        }
    }
}

/// Reads what [`Writer`] wrote; every read checks the length left.
pub struct Reader<'a> {
    bytes: &'a [u8],
    what: &'static str,
}

impl<'a> Reader<'a> {
    /// Reads `bytes`, naming `what` in errors.
    pub fn new(bytes: &'a [u8], what: &'static str) -> Reader<'a> {
        Reader { bytes, what }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.bytes.len() < n {
            return Err(format!("{} from rank 0 is truncated", self.what));
        }
        let (a, b) = self.bytes.split_at(n);
        self.bytes = b;
        Ok(a)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn vec3(&mut self) -> Result<Vec3, String> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
    /// A count of items of `size` bytes each, checked against the bytes left.
    fn count(&mut self, size: usize) -> Result<usize, String> {
        let n = self.u64()?;
        if n.saturating_mul(size as u64) > self.bytes.len() as u64 {
            return Err(format!("{} from rank 0 is truncated", self.what));
        }
        Ok(n as usize)
    }
    fn str(&mut self) -> Result<String, String> {
        let n = self.count(1)?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| format!("{} from rank 0 has a bad string", self.what))
    }
    /// A count, then that many triples of 4-byte values, each read by `get`.
    fn triples<T>(
        &mut self,
        get: fn(&mut Self) -> Result<T, String>,
    ) -> Result<Vec<[T; 3]>, String> {
        let n = self.count(12)?;
        (0..n)
            .map(|_| Ok([get(self)?, get(self)?, get(self)?]))
            .collect()
    }
    fn triples_f32(&mut self) -> Result<Vec<[f32; 3]>, String> {
        self.triples(Self::f32)
    }
    fn triples_u32(&mut self) -> Result<Vec<[u32; 3]>, String> {
        self.triples(Self::u32)
    }
    fn u32s(&mut self) -> Result<Vec<u32>, String> {
        let n = self.count(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        self.bytes
    }
}

fn kind_code(k: MaterialKind) -> u8 {
    match k {
        MaterialKind::Diffuse => 0,
        MaterialKind::Glossy => 1,
        MaterialKind::Mirror => 2,
        MaterialKind::Dielectric => 3,
        MaterialKind::MetallicRoughness => 4,
    }
}

fn kind_of(code: u8) -> Option<MaterialKind> {
    [
        MaterialKind::Diffuse,
        MaterialKind::Glossy,
        MaterialKind::Mirror,
        MaterialKind::Dielectric,
        MaterialKind::MetallicRoughness,
    ]
    .get(code as usize)
    .copied()
}

/// Appends everything of the scene a render reads (not its load warnings), texture images as
/// their files' bytes. Fails if a texture file cannot be read any more.
pub fn put_scene(w: &mut Writer, scene: &Scene) -> Result<(), String> {
    let Scene {
        mesh,
        materials,
        camera,
        sky: _, // sent as its description: `put_sky`
        punctual_lights,
        warnings: _,
    } = scene;
    let Mesh {
        positions,
        normals,
        uvs,
        indices,
        material_ids,
        instancing,
    } = mesh;
    w.triples_f32(positions);
    match normals {
        Some(n) => {
            w.u8(1);
            w.triples_f32(n);
        }
        None => w.u8(0),
    }
    match uvs {
        Some(uv) => {
            w.u8(1);
            w.u64(uv.len() as u64);
            for [u, v] in uv {
                w.f32(*u);
                w.f32(*v);
            }
        }
        None => w.u8(0),
    }
    w.triples_u32(indices);
    w.u32s(material_ids);
    put_instancing(w, instancing);
    w.u64(materials.len() as u64);
    for m in materials {
        let Material {
            name,
            kind,
            diffuse,
            specular,
            shininess,
            emission,
            ior,
            transmission,
            metallic,
            roughness,
            specular_weight,
            textures: _, // after the materials: `textures::put`
        } = m;
        w.str(name);
        w.u8(kind_code(*kind));
        w.vec3(*diffuse);
        w.vec3(*specular);
        w.f32(*shininess);
        w.vec3(*emission);
        w.f32(*ior);
        w.vec3(*transmission);
        w.f32(*metallic);
        w.f32(*roughness);
        w.f32(*specular_weight);
    }
    textures::put(w, materials)?;
    camera.put(w);
    w.u64(punctual_lights.len() as u64);
    for l in punctual_lights {
        let (code, a, b, c) = match l.kind {
            PunctualKind::Point { position } => (0, position, Vec3::ZERO, [0.0; 2]),
            PunctualKind::Spot {
                position,
                direction,
                cos_inner,
                cos_outer,
            } => (1, position, direction, [cos_inner, cos_outer]),
            PunctualKind::Directional { towards } => (2, towards, Vec3::ZERO, [0.0; 2]),
        };
        w.u8(code);
        w.vec3(a);
        w.vec3(b);
        w.f32(c[0]);
        w.f32(c[1]);
        w.vec3(l.intensity);
    }
    Ok(())
}

/// Instancing: the prototype ranges, then each instance's prototype and the 12 floats of its
/// transform to scene space (the rest is derived on arrival).
fn put_instancing(w: &mut Writer, inst: &Instancing) {
    w.u64(inst.prototypes.len() as u64);
    for r in &inst.prototypes {
        w.u32(r.start);
        w.u32(r.end);
    }
    w.u64(inst.instances.len() as u64);
    for i in &inst.instances {
        w.u32(i.prototype());
        for v in i.to_world().to_cols_array() {
            w.f32(v);
        }
    }
}

fn get_instancing(r: &mut Reader) -> Result<Instancing, String> {
    let n = r.count(8)?;
    let prototypes = (0..n)
        .map(|_| Ok(r.u32()?..r.u32()?))
        .collect::<Result<Vec<_>, String>>()?;
    let n = r.count(52)?;
    let mut instances = Vec::with_capacity(n);
    for _ in 0..n {
        let prototype = r.u32()?;
        let mut m = [0.0f32; 12];
        for v in &mut m {
            *v = r.f32()?;
        }
        instances.push(
            Instance::new(prototype, glam::Affine3A::from_cols_array(&m))
                .ok_or("a singular instance transform from rank 0")?,
        );
    }
    Ok(Instancing {
        prototypes,
        instances,
    })
}

/// Reads a scene written by [`put_scene`].
pub fn get_scene(r: &mut Reader) -> Result<Scene, String> {
    let positions = r.triples_f32()?;
    let normals = match r.u8()? {
        0 => None,
        _ => Some(r.triples_f32()?),
    };
    let uvs = match r.u8()? {
        0 => None,
        _ => {
            let n = r.count(8)?;
            Some(
                (0..n)
                    .map(|_| Ok([r.f32()?, r.f32()?]))
                    .collect::<Result<Vec<_>, String>>()?,
            )
        }
    };
    let indices = r.triples_u32()?;
    let material_ids = r.u32s()?;
    let instancing = get_instancing(r)?;
    let n = r.count(1)?;
    let mut materials = Vec::with_capacity(n);
    for _ in 0..n {
        let name = r.str()?;
        let kind = kind_of(r.u8()?).ok_or("bad material kind from rank 0")?;
        materials.push(Material {
            name,
            kind,
            diffuse: r.vec3()?,
            specular: r.vec3()?,
            shininess: r.f32()?,
            emission: r.vec3()?,
            ior: r.f32()?,
            transmission: r.vec3()?,
            metallic: r.f32()?,
            roughness: r.f32()?,
            specular_weight: r.f32()?,
            textures: Default::default(),
        });
    }
    textures::get(r, &mut materials)?;
    let camera = CameraDesc::get(r)?;
    let n = r.count(1)?;
    let mut punctual_lights = Vec::with_capacity(n);
    for _ in 0..n {
        let code = r.u8()?;
        let (a, b, ci, co) = (r.vec3()?, r.vec3()?, r.f32()?, r.f32()?);
        let kind = match code {
            0 => PunctualKind::Point { position: a },
            1 => PunctualKind::Spot {
                position: a,
                direction: b,
                cos_inner: ci,
                cos_outer: co,
            },
            2 => PunctualKind::Directional { towards: a },
            _ => return Err("bad punctual light kind from rank 0".into()),
        };
        punctual_lights.push(PunctualLight {
            kind,
            intensity: r.vec3()?,
        });
    }
    // The renderer indexes materials and vertices without checks: refuse what would not index.
    let nv = positions.len() as u64;
    if indices.iter().flatten().any(|&i| u64::from(i) >= nv)
        || material_ids.len() != indices.len()
        || material_ids.iter().any(|&m| m as usize >= materials.len())
        || normals.as_ref().is_some_and(|n| n.len() != positions.len())
        || uvs.as_ref().is_some_and(|t| t.len() != positions.len())
    {
        return Err("the scene from rank 0 is inconsistent".into());
    }
    instancing
        .check(indices.len())
        .map_err(|e| format!("the scene from rank 0 is inconsistent: {e}"))?;
    Ok(Scene {
        mesh: Mesh {
            positions,
            normals,
            uvs,
            indices,
            material_ids,
            instancing,
        },
        materials,
        camera,
        sky: Sky::black(), // the caller builds it: `get_sky`
        punctual_lights,
        warnings: Vec::new(),
    })
}

/// What the sky is made from: its description and, for an environment map, the map. `file`
/// holds the map file's bytes (sent to ranks that cannot read the file); without it, the map
/// as loaded here is named by its size and its integral, so that ranks that each loaded it
/// can check they hold the same one.
pub fn put_sky(w: &mut Writer, spec: &SkySpec, sky: &Sky, file: Option<&[u8]>) {
    let SkySpec { background, sun } = spec;
    match background {
        BackgroundSpec::Constant(c) => {
            w.u8(0);
            w.vec3(*c);
        }
        BackgroundSpec::Map(EnvMapSpec {
            file: path,
            rotate_deg,
            scale,
        }) => {
            w.u8(1);
            w.str(&path.to_string_lossy());
            w.f32(*rotate_deg);
            w.f32(*scale);
            match file {
                Some(bytes) => {
                    w.u8(1);
                    w.u64(bytes.len() as u64);
                    w.bytes.extend_from_slice(bytes);
                }
                None => {
                    w.u8(0);
                    if let Background::Map(m) = sky.background() {
                        w.u64(m.width() as u64);
                        w.u64(m.height() as u64);
                        w.vec3(m.integral());
                    }
                }
            }
        }
    }
    match sun {
        Some(SunSpec {
            direction,
            irradiance,
            angle_deg,
        }) => {
            w.u8(1);
            w.vec3(*direction);
            w.vec3(*irradiance);
            w.f32(*angle_deg);
        }
        None => w.u8(0),
    }
}

/// Builds the sky that [`put_sky`] wrote with the map file's bytes, exactly as the sender
/// built it: the same description, and the map decoded from the same bytes (through a
/// temporary file named `temp`, removed afterwards, as maps load from files).
pub fn get_sky(r: &mut Reader, temp: &Path) -> Result<Sky, String> {
    let background = match r.u8()? {
        0 => BackgroundSpec::Constant(r.vec3()?),
        1 => {
            let name = r.str()?;
            let (rotate_deg, scale) = (r.f32()?, r.f32()?);
            if r.u8()? != 1 {
                return Err("the environment map from rank 0 came without its file".into());
            }
            let n = r.count(1)?;
            let bytes = r.take(n)?;
            let ext = Path::new(&name)
                .extension()
                .map(|e| e.to_string_lossy().into_owned())
                .unwrap_or_default();
            let file = temp.with_extension(ext);
            std::fs::write(&file, bytes).map_err(|e| {
                format!(
                    "{}: cannot write rank 0's environment map: {e}",
                    file.display()
                )
            })?;
            BackgroundSpec::Map(EnvMapSpec {
                file,
                rotate_deg,
                scale,
            })
        }
        _ => return Err("bad sky from rank 0".into()),
    };
    let sun = match r.u8()? {
        0 => None,
        _ => Some(SunSpec {
            direction: r.vec3()?,
            irradiance: r.vec3()?,
            angle_deg: r.f32()?,
        }),
    };
    let spec = SkySpec { background, sun };
    let sky = spec.build().map_err(|e| e.to_string());
    if let BackgroundSpec::Map(m) = &spec.background {
        let _ = std::fs::remove_file(&m.file);
    }
    sky
}

/// A 64-bit digest of bytes (FxHash-style word mixing), for checking that two ranks hold the
/// same scene and settings. Not cryptographic: it guards against a different file, not an
/// adversary.
pub fn digest(bytes: &[u8]) -> u64 {
    const K: u64 = 0x517c_c1b7_2722_0a95;
    let mut h = bytes.len() as u64;
    let mut words = bytes.chunks_exact(8);
    for c in &mut words {
        let mut a = [0u8; 8];
        a.copy_from_slice(c);
        h = (h.rotate_left(5) ^ u64::from_le_bytes(a)).wrapping_mul(K);
    }
    for &b in words.remainder() {
        h = (h.rotate_left(5) ^ u64::from(b)).wrapping_mul(K);
    }
    h
}

/// Counters of one rank: what it rendered and its summed render counters.
#[derive(Clone, Debug, Default)]
pub struct RankStats {
    /// Work units rendered.
    pub units: usize,
    /// Pixels rendered.
    pub pixels: usize,
    /// Seconds spent rendering (inside `render_pixels`).
    pub busy_s: f64,
    /// Counters summed over its units (`seconds` = busy seconds).
    pub stats: RenderStats,
}

/// Floats per depth in [`RankStats::to_floats`]: the fields of a [`DepthStats`].
const DEPTH_FLOATS: usize = 9;

impl RankStats {
    /// Adds one unit's render.
    pub fn add(&mut self, pixels: usize, s: &RenderStats) {
        if self.units == 0 {
            self.stats.order = s.order;
        }
        self.units += 1;
        self.pixels += pixels;
        self.busy_s += s.seconds;
        let t = &mut self.stats;
        t.passes += s.passes;
        t.seconds += s.seconds;
        t.film_s += s.film_s;
        for (i, d) in s.depths.iter().enumerate() {
            t.add_depth(i, d);
        }
        // Every unit reads the same photon maps, traced by the first.
        if t.photons.is_none() {
            t.photons.clone_from(&s.photons);
        }
    }

    /// As floats for sending (counters are exact up to 2^53): seven for the rank, then
    /// [`DEPTH_FLOATS`] per depth.
    pub fn to_floats(&self) -> Vec<f64> {
        let t = &self.stats;
        let mut v = vec![
            self.units as f64,
            self.pixels as f64,
            self.busy_s,
            t.passes as f64,
            t.film_s,
            f64::from(order_code(t.order)),
            t.depths.len() as f64,
        ];
        for d in &t.depths {
            let DepthStats {
                rays,
                shadow_rays,
                clusters,
                max_cluster,
                largest_bucket,
                buckets_used,
                order_s,
                trace_s,
                shade_s,
            } = d;
            v.extend([
                *rays as f64,
                *shadow_rays as f64,
                *clusters as f64,
                *max_cluster as f64,
                *largest_bucket as f64,
                *buckets_used as f64,
                *order_s,
                *trace_s,
                *shade_s,
            ]);
        }
        v
    }

    /// The inverse of [`RankStats::to_floats`].
    pub fn from_floats(v: &[f64]) -> Result<RankStats, String> {
        let bad = || "bad counters from a rank".to_string();
        let head = v.get(..7).ok_or_else(bad)?;
        let depths = head[6] as usize;
        let rest = v.get(7..).ok_or_else(bad)?;
        if rest.len() != depths * DEPTH_FLOATS {
            return Err(bad());
        }
        let stats = RenderStats {
            depths: rest
                .chunks_exact(DEPTH_FLOATS)
                .map(|d| DepthStats {
                    rays: d[0] as u64,
                    shadow_rays: d[1] as u64,
                    clusters: d[2] as u64,
                    max_cluster: d[3] as u64,
                    largest_bucket: d[4] as u64,
                    buckets_used: d[5] as u64,
                    order_s: d[6],
                    trace_s: d[7],
                    shade_s: d[8],
                })
                .collect(),
            passes: head[3] as usize,
            seconds: head[2],
            film_s: head[4],
            order: order_of(head[5] as u8).ok_or_else(bad)?,
            // A rank's own `auto` measurement and photon passes stay on the rank.
            auto_probe: None,
            photons: None,
        };
        Ok(RankStats {
            units: head[0] as usize,
            pixels: head[1] as usize,
            busy_s: head[2],
            stats,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clustray::cluster::Order;
    use clustray::render::RenderSettings;

    #[test]
    fn settings_and_scene_round_trip() {
        let s = RenderSettings {
            width: 33,
            height: 17,
            spp: 5,
            order: Order::Clustered,
            seed: 9,
            shadow_clusters: false,
            texture_filter: clustray::render::TextureFilter::Bilinear,
            caustics: clustray::render::Caustics::Photons(clustray::render::PhotonParams {
                per_pass: Some(1234),
                radius: None,
            }),
            ..RenderSettings::default()
        };
        let mut scene = clustray::scene::load_obj(
            std::path::Path::new("scenes/cornell-textured.obj"),
            &Default::default(),
        )
        .expect("bundled scene");
        // UVs and texture maps (colour, alpha) travel too; the images' texels are compared
        // through the scenes' `Debug` below.
        assert!(scene.mesh.uvs.is_some());
        assert!(scene.materials.iter().any(|m| m.textures.alpha.is_some()));
        scene.warnings.clear();
        // Punctual lights (glTF) and a metallic-roughness material travel too.
        scene.punctual_lights = vec![
            PunctualLight {
                kind: PunctualKind::Spot {
                    position: Vec3::new(1.0, 2.0, 3.0),
                    direction: -Vec3::Y,
                    cos_inner: 0.9,
                    cos_outer: 0.8,
                },
                intensity: Vec3::new(4.0, 5.0, 6.0),
            },
            PunctualLight {
                kind: PunctualKind::Directional { towards: Vec3::Z },
                intensity: Vec3::ONE,
            },
        ];
        scene.materials.push(Material::metallic_roughness(
            "m",
            Vec3::splat(0.3),
            0.7,
            0.2,
            1.4,
        ));
        // Instancing: the last two triangles a prototype, placed twice.
        let n = scene.mesh.triangle_count() as u32;
        scene.mesh.instancing = Instancing {
            prototypes: std::iter::once(n - 2..n).collect(),
            instances: [
                glam::Affine3A::from_translation(Vec3::X),
                glam::Affine3A::from_rotation_y(0.3),
            ]
            .into_iter()
            .map(|a| Instance::new(0, a).expect("invertible"))
            .collect(),
        };
        let spec = SkySpec {
            background: BackgroundSpec::Constant(Vec3::new(0.25, 0.5, 1.0)),
            sun: Some(SunSpec {
                direction: Vec3::new(1.0, 3.0, -2.0),
                irradiance: Vec3::new(2.0, 1.5, 1.0),
                angle_deg: 0.53,
            }),
        };
        scene.sky = spec.build().expect("sky");
        let mut w = Writer::default();
        put_settings(&mut w, &s);
        put_scene(&mut w, &scene).expect("textures readable");
        put_sky(&mut w, &spec, &scene.sky, None);
        let temp = std::env::temp_dir().join("clustray-codec-test");
        let mut r = Reader::new(&w.bytes, "test");
        let s2 = get_settings(&mut r).expect("settings");
        let mut sc2 = get_scene(&mut r).expect("scene");
        sc2.sky = get_sky(&mut r, &temp).expect("sky");
        assert!(r.rest().is_empty());
        assert_eq!(format!("{s:?}"), format!("{s2:?}"));
        assert_eq!(format!("{scene:?}"), format!("{sc2:?}"));
        // A sky in the settings is refused by the receiver, not dropped.
        let mut w = Writer::default();
        put_settings(
            &mut w,
            &RenderSettings {
                sky: Some(Sky::black()),
                ..s.clone()
            },
        );
        assert!(get_settings(&mut Reader::new(&w.bytes, "test")).is_err());
        // Truncated input is an error, never a panic.
        let mut w = Writer::default();
        put_settings(&mut w, &s);
        put_scene(&mut w, &scene).expect("textures readable");
        put_sky(&mut w, &spec, &scene.sky, None);
        for cut in [0, 1, 10, w.bytes.len() / 2, w.bytes.len() - 1] {
            let mut r = Reader::new(&w.bytes[..cut], "test");
            let all = get_settings(&mut r)
                .and_then(|_| get_scene(&mut r))
                .and_then(|_| get_sky(&mut r, &temp));
            assert!(all.is_err(), "cut at {cut}");
        }
    }

    #[test]
    fn rank_stats_round_trip() {
        let mut a = RankStats::default();
        let s = RenderStats {
            depths: vec![
                DepthStats {
                    rays: 100,
                    shadow_rays: 7,
                    clusters: 3,
                    max_cluster: 50,
                    largest_bucket: 40,
                    buckets_used: 9,
                    order_s: 0.25,
                    trace_s: 0.5,
                    shade_s: 0.125,
                };
                2
            ],
            passes: 2,
            seconds: 1.5,
            film_s: 0.01,
            order: Order::Generation,
            auto_probe: None,
            photons: None,
        };
        a.add(256, &s);
        a.add(128, &s);
        let b = RankStats::from_floats(&a.to_floats()).expect("decode");
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert_eq!(b.stats.depths[1].rays, 200);
        assert!(RankStats::from_floats(&a.to_floats()[..9]).is_err());
    }

    #[test]
    fn digest_tells_bytes_apart() {
        assert_eq!(digest(b"abcdefghij"), digest(b"abcdefghij"));
        assert_ne!(digest(b"abcdefghij"), digest(b"abcdefghik"));
        assert_ne!(digest(b""), digest(b"\0"));
    }
}
