//! A deterministic benchmark scene of exactly N triangles (`clustray gen-scene`).
//!
//! A 10 x 4 x 10 m room (floor, ceiling, four walls: 12 triangles) with an emissive 2 x 2 m
//! ceiling quad (2 triangles, emitting downwards), filled with randomly placed, rotated and
//! scaled copies of a base mesh: a procedurally displaced icosphere (5120 triangles, every copy
//! displaced differently) or a given mesh (e.g. the Stanford bunny). The last copy is cut short
//! so the total is exactly N. Everything is a pure function of (N, seed, base mesh).
//!
//! [`write_scene`] writes `NAME.obj`, `NAME.mtl` and a `NAME.toml` camera sidecar, each through
//! a temporary file renamed into place; copies are formatted in parallel and written through
//! one buffered writer (5M triangles take a few seconds).
//!
//! [`generate_instanced`] makes the instancing benchmark instead: the same room and one
//! object of exactly N triangles (the icosphere subdivided far enough, or the given mesh, cut
//! short), placed M times as the copies would be; [`write_gltf`] writes it as glTF 2.0 (one
//! mesh, M nodes using it), which loads as one prototype and M instances.

use crate::error::{Error, SettingError};

use super::{Aabb, Mesh};
use glam::{Affine3A, Quat, Vec3};
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Room size in metres (x, y, z); the floor is y = 0.
pub const ROOM: Vec3 = Vec3::new(10.0, 4.0, 10.0);
/// Triangles of the room and its light.
pub const ROOM_TRIANGLES: usize = 14;
/// Object material count (`obj0` ... `obj7`).
const OBJECT_MATERIALS: usize = 8;

/// Parameters of [`generate`].
#[derive(Clone, Debug)]
pub struct GenParams {
    /// Exact triangle count, at least [`ROOM_TRIANGLES`] + 1.
    pub triangles: usize,
    /// Seed of the placement and displacement.
    pub seed: u64,
    /// Base mesh to copy; `None` = displaced icosphere.
    pub base: Option<Mesh>,
}

/// A generated scene: geometry with material names per triangle.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles.
    pub indices: Vec<[u32; 3]>,
    /// Index into [`Generated::materials`] per triangle.
    pub material_ids: Vec<u32>,
    /// Material names, diffuse colours and emission.
    pub materials: Vec<(String, [f32; 3], [f32; 3])>,
    /// Object copies placed.
    pub copies: usize,
    /// The room and then one group per object, in order.
    pub groups: Vec<Group>,
}

/// A contiguous run of triangles and of the vertices they use (the room, or one object).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group {
    /// First triangle.
    pub first_tri: usize,
    /// Triangles.
    pub tris: usize,
    /// First vertex.
    pub first_vertex: usize,
    /// Vertices.
    pub vertices: usize,
}

/// SplitMix64.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e3779b97f4a7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
        z ^ (z >> 31)
    }
    fn f(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f()
    }
}

/// Icosphere: 20 * 4^level triangles on the unit sphere, wound counter-clockwise seen from
/// outside (winding normals point outward).
pub fn icosphere(level: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(f.len() * 4);
        let mut m = |a: u32, b: u32, v: &mut Vec<Vec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                (v.len() - 1) as u32
            })
        };
        for &[a, b, c] in &f {
            let ab = m(a, b, &mut v);
            let bc = m(b, c, &mut v);
            let ca = m(c, a, &mut v);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

/// The base shape, centred at the origin and scaled into the unit sphere.
struct Base {
    verts: Vec<Vec3>,
    tris: Vec<[u32; 3]>,
    displace: bool,
}

impl Base {
    fn new(mesh: Option<&Mesh>) -> Result<Base, &'static str> {
        let Some(m) = mesh else {
            let (verts, tris) = icosphere(4);
            return Ok(Base {
                verts,
                tris,
                displace: true,
            });
        };
        if m.indices.is_empty() {
            return Err("has no triangles");
        }
        let n = m.positions.len() as u32;
        if m.indices.iter().flatten().any(|&i| i >= n) {
            return Err("has a vertex index out of range");
        }
        let b = m.bounds();
        let c = b.center();
        let verts: Vec<Vec3> = m.positions.iter().map(|&p| Vec3::from(p) - c).collect();
        let r = verts.iter().map(|v| v.length()).fold(0.0f32, f32::max);
        if !(r > 0.0 && r.is_finite()) {
            return Err("is degenerate or not finite");
        }
        Ok(Base {
            verts: verts.into_iter().map(|v| v / r).collect(),
            tris: m.indices.clone(),
            displace: false,
        })
    }
}

/// One placed object: transform, displacement and how many base triangles it keeps.
#[derive(Clone, Copy)]
struct Placement {
    center: Vec3,
    rot: Quat,
    scale: f32,
    /// Frequencies and phases of the displacement (icosphere only).
    waves: [(Vec3, f32); 3],
    tris: usize,
    material: u32,
}

impl Placement {
    fn vertex(&self, v: Vec3, displace: bool) -> Vec3 {
        let r = if displace {
            1.0 + self
                .waves
                .iter()
                .map(|(f, ph)| 0.12 * (f.dot(v) + ph).sin())
                .sum::<f32>()
        } else {
            1.0
        };
        self.center + self.rot * (v * (r * self.scale))
    }
}

fn placements(p: &GenParams, base_tris: usize) -> Vec<Placement> {
    let object_tris = p.triangles - ROOM_TRIANGLES;
    let copies = object_tris.div_ceil(base_tris);
    let mut rng = Rng(p.seed ^ 0x243f6a8885a308d3);
    // Objects fill about a third of the room's volume: copies * (2 s)^3 = V / 3.
    let s0 = ((ROOM.x * ROOM.y * ROOM.z) / (24.0 * copies as f32))
        .cbrt()
        .clamp(0.02, 1.6);
    (0..copies)
        .map(|i| {
            let scale = s0 * rng.range(0.6, 1.25);
            let m = Vec3::splat(scale.min(ROOM.y * 0.5 - 0.01));
            let center = Vec3::new(
                rng.range(m.x, ROOM.x - m.x),
                rng.range(m.y, ROOM.y - 0.3 - m.y).max(m.y),
                rng.range(m.z, ROOM.z - m.z),
            );
            // Uniform random rotation (Shoemake).
            let (u1, u2, u3) = (rng.f(), rng.f(), rng.f());
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let tau = std::f32::consts::TAU;
            let rot = Quat::from_xyzw(
                a * (tau * u2).sin(),
                a * (tau * u2).cos(),
                b * (tau * u3).sin(),
                b * (tau * u3).cos(),
            )
            .normalize();
            let mut wave = || {
                (
                    Vec3::new(
                        rng.range(-5.0, 5.0),
                        rng.range(-5.0, 5.0),
                        rng.range(-5.0, 5.0),
                    ),
                    rng.range(0.0, tau),
                )
            };
            let waves = [wave(), wave(), wave()];
            Placement {
                center,
                rot,
                scale,
                waves,
                tris: base_tris.min(object_tris - i * base_tris),
                material: (i % OBJECT_MATERIALS) as u32,
            }
        })
        .collect()
}

/// The room's materials (wall, floor, light) and the objects' (`obj0`...): name, diffuse
/// colour, emission.
type Materials = Vec<(String, [f32; 3], [f32; 3])>;

fn default_materials() -> Materials {
    let mut materials = vec![
        ("wall".to_string(), [0.75, 0.75, 0.72], [0.0; 3]),
        ("floor".to_string(), [0.45, 0.42, 0.40], [0.0; 3]),
        ("light".to_string(), [0.0; 3], [12.0, 11.0, 9.5]),
    ];
    let colours = [
        [0.8, 0.2, 0.2],
        [0.2, 0.7, 0.25],
        [0.2, 0.3, 0.8],
        [0.8, 0.7, 0.2],
        [0.7, 0.3, 0.7],
        [0.25, 0.7, 0.75],
        [0.85, 0.5, 0.25],
        [0.6, 0.6, 0.6],
    ];
    for (i, c) in colours.iter().enumerate() {
        materials.push((format!("obj{i}"), *c, [0.0; 3]));
    }
    materials
}

/// The room: 6 faces and the ceiling light (winding normal pointing down).
fn room() -> (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<u32>) {
    let (x, y, z) = (ROOM.x, ROOM.y, ROOM.z);
    let mut v: Vec<[f32; 3]> = vec![
        [0.0, 0.0, 0.0],
        [x, 0.0, 0.0],
        [x, 0.0, z],
        [0.0, 0.0, z],
        [0.0, y, 0.0],
        [x, y, 0.0],
        [x, y, z],
        [0.0, y, z],
    ];
    // Quads, wound to face into the room.
    let quads: [([u32; 4], u32); 6] = [
        ([0, 3, 2, 1], 1), // floor, normal +y
        ([4, 5, 6, 7], 0), // ceiling, normal -y
        ([0, 1, 5, 4], 0), // z = 0 wall, normal +z
        ([3, 7, 6, 2], 0), // z = Z wall, normal -z
        ([0, 4, 7, 3], 0), // x = 0 wall, normal +x
        ([1, 2, 6, 5], 0), // x = X wall, normal -x
    ];
    let mut f = Vec::new();
    let mut m = Vec::new();
    for (q, mat) in quads {
        f.push([q[0], q[1], q[2]]);
        f.push([q[0], q[2], q[3]]);
        m.extend([mat, mat]);
    }
    let ly = y - 0.01;
    let (l0, l1) = (x * 0.5 - 1.0, x * 0.5 + 1.0);
    let (k0, k1) = (z * 0.5 - 1.0, z * 0.5 + 1.0);
    let b = v.len() as u32;
    v.extend([[l0, ly, k0], [l1, ly, k0], [l1, ly, k1], [l0, ly, k1]]);
    // (b, b+1, b+2): e1 = +x, e2 = +x+z: cross = -y (down).
    f.push([b, b + 1, b + 2]);
    f.push([b, b + 2, b + 3]);
    m.extend([2, 2]);
    (v, f, m)
}

/// Generates the scene. Cost: linear in N; the copies are transformed in parallel.
pub fn generate(p: &GenParams) -> Result<Generated, Error> {
    if p.triangles <= ROOM_TRIANGLES {
        return Err(Error::Setting(SettingError::new(
            "triangles",
            p.triangles,
            format!("must be more than the room's {ROOM_TRIANGLES}"),
        )));
    }
    if p.triangles > u32::MAX as usize / 2 {
        return Err(Error::Setting(SettingError::new(
            "triangles",
            p.triangles,
            format!("must be at most {}", u32::MAX / 2),
        )));
    }
    let base = Base::new(p.base.as_ref())
        .map_err(|rule| Error::Setting(SettingError::new("base", "mesh", rule)))?;
    let places = placements(p, base.tris.len());
    let materials = default_materials();

    let (mut positions, mut indices, mut material_ids) = room();
    let mut groups = vec![Group {
        first_tri: 0,
        tris: ROOM_TRIANGLES,
        first_vertex: 0,
        vertices: positions.len(),
    }];
    type Copy = (Vec<[f32; 3]>, Vec<[u32; 3]>);
    let copies: Vec<Copy> = places
        .par_iter()
        .map(|pl| {
            let tris = &base.tris[..pl.tris];
            // Only the vertices the kept triangles use, renumbered in first-use order.
            let mut remap = vec![u32::MAX; base.verts.len()];
            let mut verts = Vec::new();
            let faces = tris
                .iter()
                .map(|t| {
                    t.map(|i| {
                        let r = &mut remap[i as usize];
                        if *r == u32::MAX {
                            *r = verts.len() as u32;
                            verts.push(pl.vertex(base.verts[i as usize], base.displace).to_array());
                        }
                        *r
                    })
                })
                .collect();
            (verts, faces)
        })
        .collect();
    for (pl, (verts, faces)) in places.iter().zip(copies) {
        let b = positions.len() as u32;
        groups.push(Group {
            first_tri: indices.len(),
            tris: faces.len(),
            first_vertex: positions.len(),
            vertices: verts.len(),
        });
        positions.extend(verts);
        indices.extend(faces.into_iter().map(|f: [u32; 3]| f.map(|i| i + b)));
        material_ids.extend(std::iter::repeat_n(3 + pl.material, pl.tris));
    }
    Ok(Generated {
        positions,
        indices,
        material_ids,
        materials,
        copies: places.len(),
        groups,
    })
}

/// The instancing benchmark: the room, then (group 1) one object of exactly `p.triangles`
/// triangles in its own space (the unit sphere, displaced like the copies' first), and
/// `instances` placements of it, as [`generate`] would place that many copies.
pub fn generate_instanced(
    p: &GenParams,
    instances: usize,
) -> Result<(Generated, Vec<Affine3A>), Error> {
    if p.triangles == 0 || p.triangles > u32::MAX as usize / 2 {
        return Err(Error::Setting(SettingError::new(
            "triangles",
            p.triangles,
            format!("must be 1 to {} (the instanced object's)", u32::MAX / 2),
        )));
    }
    if instances == 0 || instances > 1 << 24 {
        return Err(Error::Setting(SettingError::new(
            "instances",
            instances,
            "must be 1 to 16777216",
        )));
    }
    let base = match p.base.as_ref() {
        Some(_) => Base::new(p.base.as_ref())
            .map_err(|rule| Error::Setting(SettingError::new("base", "mesh", rule)))?,
        None => {
            // Subdivided until it has enough triangles (20 * 4^level).
            let level = (0..12u32)
                .find(|&l| 20usize << (2 * l) >= p.triangles)
                .unwrap_or(12);
            let (verts, tris) = icosphere(level);
            Base {
                verts,
                tris,
                displace: true,
            }
        }
    };
    if base.tris.len() < p.triangles {
        return Err(Error::Setting(SettingError::new(
            "triangles",
            p.triangles,
            format!("the base mesh has only {} triangles", base.tris.len()),
        )));
    }
    // Placed as that many copies of the whole object would be.
    let spread = GenParams {
        triangles: ROOM_TRIANGLES + instances * p.triangles,
        seed: p.seed,
        base: None,
    };
    let places = placements(&spread, p.triangles);
    let shape = Placement {
        center: Vec3::ZERO,
        rot: Quat::IDENTITY,
        scale: 1.0,
        ..places[0]
    };
    let (mut positions, mut indices, mut material_ids) = room();
    let first_vertex = positions.len();
    let tris = &base.tris[..p.triangles];
    let mut remap = vec![u32::MAX; base.verts.len()];
    for t in tris {
        indices.push(t.map(|i| {
            let r = &mut remap[i as usize];
            if *r == u32::MAX {
                *r = positions.len() as u32;
                positions.push(
                    shape
                        .vertex(base.verts[i as usize], base.displace)
                        .to_array(),
                );
            }
            *r
        }));
    }
    material_ids.extend(std::iter::repeat_n(3, p.triangles));
    let groups = vec![
        Group {
            first_tri: 0,
            tris: ROOM_TRIANGLES,
            first_vertex: 0,
            vertices: first_vertex,
        },
        Group {
            first_tri: ROOM_TRIANGLES,
            tris: p.triangles,
            first_vertex,
            vertices: positions.len() - first_vertex,
        },
    ];
    let to_world = places
        .iter()
        .map(|pl| {
            Affine3A::from_scale_rotation_translation(Vec3::splat(pl.scale), pl.rot, pl.center)
        })
        .collect();
    Ok((
        Generated {
            positions,
            indices,
            material_ids,
            materials: default_materials(),
            copies: instances,
            groups,
        },
        to_world,
    ))
}

/// The binary buffer of [`write_gltf`] with its buffer views and accessors.
#[derive(Default)]
struct GltfBuffer {
    bin: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl GltfBuffer {
    /// Appends `bytes` (4-byte aligned) as a view read by `accessor`; returns its index.
    fn add(&mut self, bytes: Vec<u8>, mut accessor: serde_json::Value) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.views.push(serde_json::json!({
            "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()
        }));
        self.bin.extend(bytes);
        accessor["bufferView"] = (self.views.len() - 1).into();
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// The vertices of group `gr` as a `VEC3` float accessor (with the bounds glTF asks for).
    fn positions(&mut self, positions: &[[f32; 3]], gr: Group) -> usize {
        let vs = &positions[gr.first_vertex..gr.first_vertex + gr.vertices];
        let mut b = Aabb::EMPTY;
        vs.iter().for_each(|p| b.grow(Vec3::from(*p)));
        let bytes = vs.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        self.add(
            bytes,
            serde_json::json!({"componentType": 5126, "type": "VEC3", "count": vs.len(),
                "min": b.min.to_array(), "max": b.max.to_array()}),
        )
    }

    /// Group `gr`'s triangles as one primitive per material, indices relative to the group's
    /// first vertex, positions from accessor `pos`.
    fn primitives(&mut self, g: &Generated, gr: Group, pos: usize) -> Vec<serde_json::Value> {
        let mut out = Vec::new();
        for m in 0..g.materials.len() as u32 {
            let idx: Vec<u32> = (gr.first_tri..gr.first_tri + gr.tris)
                .filter(|&t| g.material_ids[t] == m)
                .flat_map(|t| g.indices[t].map(|i| i - gr.first_vertex as u32))
                .collect();
            if idx.is_empty() {
                continue;
            }
            let bytes = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
            let a = self.add(
                bytes,
                serde_json::json!({"componentType": 5125, "type": "SCALAR", "count": idx.len()}),
            );
            out.push(
                serde_json::json!({"attributes": {"POSITION": pos}, "indices": a, "material": m}),
            );
        }
        out
    }
}

/// Writes the instancing benchmark of [`generate_instanced`] as `gltf_path` (glTF 2.0 JSON)
/// with its buffer in `NAME.bin` and the camera sidecar `NAME.toml` beside it: mesh 0 the
/// room (a primitive per material, the light emitting through
/// `KHR_materials_emissive_strength`), mesh 1 the object, one node for the room and one per
/// placement. Each file goes through a temporary file renamed into place.
pub fn write_gltf(g: &Generated, to_world: &[Affine3A], gltf_path: &Path) -> Result<(), Error> {
    let stem = gltf_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| Error::File {
            path: gltf_path.to_path_buf(),
            message: "not a file name".into(),
        })?;
    let [room, object] = [g.groups[0], g.groups[1]];
    let mut out = GltfBuffer::default();
    let room_pos = out.positions(&g.positions, room);
    let object_pos = out.positions(&g.positions, object);
    let room_prims = out.primitives(g, room, room_pos);
    let object_prims = out.primitives(g, object, object_pos);
    let GltfBuffer {
        bin,
        views,
        accessors,
    } = out;
    let materials: Vec<serde_json::Value> = g
        .materials
        .iter()
        .map(|(name, kd, ke)| {
            let strength = ke.iter().copied().fold(0.0f32, f32::max);
            let mut m = serde_json::json!({"name": name, "pbrMetallicRoughness": {
                "baseColorFactor": [kd[0], kd[1], kd[2], 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}});
            if strength > 0.0 {
                m["emissiveFactor"] = serde_json::json!(ke.map(|x| x / strength));
                m["extensions"] = serde_json::json!({"KHR_materials_emissive_strength": {"emissiveStrength": strength}});
            }
            m
        })
        .collect();
    let mut nodes = vec![serde_json::json!({"name": "room", "mesh": 0})];
    nodes.extend(to_world.iter().enumerate().map(|(i, a)| {
        let m = glam::Mat4::from(*a).to_cols_array();
        serde_json::json!({"name": format!("object{i}"), "mesh": 1, "matrix": m})
    }));
    let doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": "clustray gen-scene --instances"},
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": [{"name": "room", "primitives": room_prims}, {"name": "object", "primitives": object_prims}],
        "materials": materials,
        "buffers": [{"uri": format!("{stem}.bin"), "byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": accessors,
    });
    write_atomic(&gltf_path.with_extension("bin"), |w| w.write_all(&bin))?;
    write_camera(&gltf_path.with_extension("toml"))?;
    write_atomic(gltf_path, |w| {
        serde_json::to_writer(&mut *w, &doc).map_err(std::io::Error::other)
    })
}

/// Writes the camera sidecar (inside the room, looking at the objects).
fn write_camera(toml_path: &Path) -> Result<(), Error> {
    write_atomic(toml_path, |w| {
        writeln!(
            w,
            "# clustray gen-scene camera: inside the room, looking at the objects"
        )?;
        writeln!(
            w,
            "width = 640\nheight = 480\nenvironment = [0.0, 0.0, 0.0]\n"
        )?;
        writeln!(w, "[camera]")?;
        writeln!(w, "position = [5.0, 2.2, 0.4]")?;
        writeln!(w, "target = [5.0, 1.4, 6.0]")?;
        writeln!(w, "up = [0.0, 1.0, 0.0]")?;
        writeln!(w, "fov = 70.0")
    })
}

fn io_err(path: &Path, e: std::io::Error) -> Error {
    Error::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Error> {
    let tmp = PathBuf::from(format!("{}.tmp", path.display()));
    let file = std::fs::File::create(&tmp).map_err(|e| io_err(&tmp, e))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
    f(&mut w)
        .and_then(|_| w.flush())
        .map_err(|e| io_err(&tmp, e))?;
    drop(w);
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

/// Writes `g` as `obj_path` plus the MTL and `.toml` sidecar beside it (each via temp file +
/// rename). Objects are formatted in parallel chunks.
pub fn write_scene(g: &Generated, obj_path: &Path) -> Result<(), Error> {
    let stem = obj_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| Error::File {
            path: obj_path.to_path_buf(),
            message: "not a file name".into(),
        })?;
    let mtl_path = obj_path.with_extension("mtl");
    let toml_path = obj_path.with_extension("toml");
    write_atomic(&mtl_path, |w| {
        writeln!(w, "# clustray gen-scene materials")?;
        for (name, kd, ke) in &g.materials {
            writeln!(w, "newmtl {name}")?;
            writeln!(w, "Kd {} {} {}", kd[0], kd[1], kd[2])?;
            if ke.iter().any(|&x| x > 0.0) {
                writeln!(w, "Ke {} {} {}", ke[0], ke[1], ke[2])?;
            }
            writeln!(w)?;
        }
        Ok(())
    })?;
    write_camera(&toml_path)?;
    // Each group (room, then one per object) is formatted into its own buffer, in parallel;
    // face indices are global (OBJ numbers vertices across the whole file).
    let chunks: Vec<Vec<u8>> = g
        .groups
        .par_iter()
        .enumerate()
        .map(|(gi, gr)| {
            let mut s: Vec<u8> = Vec::with_capacity(gr.tris * 64);
            let (v0, v1) = (gr.first_vertex, gr.first_vertex + gr.vertices);
            let (first, count) = (gr.first_tri, gr.tris);
            let name = if gi == 0 {
                "room".to_string()
            } else {
                format!("object{}", gi - 1)
            };
            let _ = writeln!(s, "o {name}");
            for p in &g.positions[v0..v1] {
                let _ = writeln!(s, "v {:.5} {:.5} {:.5}", p[0], p[1], p[2]);
            }
            let mut cur = u32::MAX;
            for t in first..first + count {
                let m = g.material_ids[t];
                if m != cur {
                    let _ = writeln!(s, "usemtl {}", g.materials[m as usize].0);
                    cur = m;
                }
                let [a, b, c] = g.indices[t];
                let _ = writeln!(s, "f {} {} {}", a + 1, b + 1, c + 1);
            }
            s
        })
        .collect();
    write_atomic(obj_path, |w| {
        writeln!(
            w,
            "# clustray gen-scene: {} triangles, {} objects",
            g.indices.len(),
            g.copies
        )?;
        writeln!(w, "mtllib {stem}.mtl")?;
        for c in &chunks {
            w.write_all(c)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_count_and_deterministic() {
        for n in [15, 5120 + 14, 12_345] {
            let p = GenParams {
                triangles: n,
                seed: 7,
                base: None,
            };
            let a = generate(&p).unwrap();
            assert_eq!(a.indices.len(), n);
            assert_eq!(a.material_ids.len(), n);
            assert_eq!(a, generate(&p).unwrap());
            assert!(a.positions.iter().flatten().all(|x| x.is_finite()));
        }
        assert!(generate(&GenParams {
            triangles: 14,
            seed: 0,
            base: None
        })
        .is_err());
    }

    #[test]
    fn icosphere_counts() {
        let (v, f) = icosphere(2);
        assert_eq!(f.len(), 320);
        assert_eq!(v.len(), 162);
    }
}
