//! glTF 2.0 loading (`.gltf` with external or data-URI buffers and images, `.glb`) into the
//! same [`Scene`] the OBJ loader makes.
//!
//! What is read:
//! - the default scene (else scene 0; a file without scenes: every root node), its node
//!   hierarchy with the transforms multiplied down; a mesh one node uses is copied into the
//!   scene's mesh in world space, a mesh several nodes use is stored once in its own space and
//!   instanced by each of them ([`super::instance`]; memory and build time grow with the
//!   unique triangles), except where its material emits (copied per node: each emitting
//!   triangle is a light);
//! - triangle primitives (`TRIANGLES`, `TRIANGLE_STRIP`, `TRIANGLE_FAN`), indexed or not, with
//!   indices of any width, `POSITION`, `NORMAL` and the texture coordinate set the material's
//!   textures use (`TEXCOORD_0`, or `TEXCOORD_1` where a texture asks for it). Points and lines
//!   are an error naming mesh and primitive. Transforms with a negative determinant keep the
//!   triangles' facing (their winding is reversed). Zero-area triangles are dropped with one
//!   warning, as in OBJ files;
//! - the cameras: perspective ones, placed by their node; `LoadOptions::camera` picks one by
//!   name or index, else the first in node order is used. The file's aspect ratio is not: the
//!   image's width and height are. Orthographic cameras cannot be used (a warning; asking for
//!   one is an error);
//! - materials: glTF's metallic-roughness model ([`MaterialKind::MetallicRoughness`]: GGX
//!   over Lambert, base colour, metallic, roughness, `KHR_materials_ior`, and
//!   `KHR_materials_specular`'s factor and colour);
//!   `KHR_materials_transmission` >= 0.5 is a smooth dielectric of that index tinted by the
//!   base colour, whatever its roughness (a warning: no rough dielectric yet);
//!   * the base colour texture times `baseColorFactor` (sRGB-decoded, as glTF says); the
//!     metallic-roughness texture (linear: green x `roughnessFactor`, blue x
//!     `metallicFactor`); occlusion textures are not needed by a path tracer and are not read;
//!   * emission: `emissiveFactor` times `KHR_materials_emissive_strength`; an emissive
//!     texture is reduced to its mean (a warning: clustray's emitters are uniform);
//!   * `alphaMode` MASK: a cut-out at `alphaCutoff` (the texture's alpha is scaled so that
//!     clustray's fixed cut-off of 0.5 falls at the file's); BLEND is approximated by the same
//!     cut-out at 0.5 (a warning); `doubleSided` needs nothing: clustray's surfaces are
//!     two-sided, its emitters one-sided;
//!   * normal textures (tangent space, `scale` multiplying the decoded x and y);
//!   * `KHR_texture_transform`: the base colour texture's transform is applied to the
//!     texture coordinates of the primitives using the material (its other textures are
//!     expected to share it; a warning where they do not);
//! - `KHR_lights_punctual` lights: points, spots (glTF's cone falloff) and directional lights,
//!   placed by their nodes, their photometric intensities (cd, lux) divided by
//!   [`LUMENS_PER_WATT`] into clustray's W/sr and W/m^2; `range` is ignored (physical
//!   inverse-square falloff, as the extension allows).
//!
//! An extension the file *requires* that is not read is an error naming it; one it only uses
//! is a warning. Other problems (bad JSON, out-of-range indices, buffers that cannot be read)
//! are errors that name the file and what is wrong where.

use super::load::{finish_scene, triangle_limit};
use super::texture::{MapOptions, MaterialTextures, Texture, TextureMap};
use super::texture_name::find_texture;
use super::{CameraDesc, LoadOptions, Material, MaterialKind, Mesh, Scene, SceneError};
use super::{Instance, Instancing, PunctualKind, PunctualLight};
use super::{Warning, WarningKind};
use glam::{Affine3A, Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The extensions this loader reads (fully or as the module docs say).
const READ_EXTENSIONS: &[&str] = &[
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_texture_transform",
    "KHR_lights_punctual",
];

/// True if `path` names a glTF file: extension `.gltf` or `.glb` (any case), or a binary glTF
/// header.
pub fn is_gltf(path: &Path) -> bool {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("gltf" | "glb")) {
        return true;
    }
    let mut magic = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok()
        && &magic == b"glTF"
}

fn err(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError::Gltf {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// "mesh 'Name' (index 3)" or "mesh 3".
fn label(kind: &str, name: Option<&str>, index: usize) -> String {
    match name {
        Some(n) => format!("{kind} '{n}' (index {index})"),
        None => format!("{kind} {index}"),
    }
}

/// Loads a glTF 2.0 file (see the module docs).
pub fn load_gltf(path: &Path, opts: &LoadOptions) -> Result<Scene, SceneError> {
    let bytes = super::load::read_scene_file(path)?;
    let invalid = |e: gltf::Error| err(path, format!("not valid glTF: {e}"));
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(invalid)?;
    drop(bytes);
    // Required extensions first (validation would refuse them with a vaguer message), then
    // the rest of the validation (index ranges, accessor types...).
    for ext in document.extensions_required() {
        if !READ_EXTENSIONS.contains(&ext) {
            return Err(err(
                path,
                format!("requires extension {ext}, which clustray does not read"),
            ));
        }
    }
    let document = gltf::Document::from_json(document.into_json()).map_err(invalid)?;
    let mut warnings = Vec::new();
    let warn = |warnings: &mut Vec<Warning>, kind, message: String| {
        warnings.push(Warning::new(kind, path, None, message));
    };
    let unread: Vec<&str> = document
        .extensions_used()
        .filter(|e| !READ_EXTENSIONS.contains(e))
        .collect();
    if !unread.is_empty() {
        warn(
            &mut warnings,
            WarningKind::UnsupportedStatement,
            format!(
                "extension{} not read (optional in this file): {}",
                if unread.len() == 1 { "" } else { "s" },
                unread.join(", ")
            ),
        );
    }
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let buffers = gltf::import_buffers(&document, Some(&dir), blob)
        .map_err(|e| err(path, format!("cannot read its buffers: {e}")))?;

    let (mut materials, material_uv) =
        convert_materials(path, &document, &buffers, &dir, &mut warnings);
    let default_id = materials.len() as u32;
    materials.push(Material::default_grey());

    // The scene's nodes with their world transforms, depth first in file order.
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let roots: Vec<gltf::Node> = match &scene {
        Some(s) => s.nodes().collect(),
        None => {
            let mut is_child = vec![false; document.nodes().len()];
            for n in document.nodes() {
                for c in n.children() {
                    is_child[c.index()] = true;
                }
            }
            document.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };
    let mut placed: Vec<(gltf::Node, Mat4)> = Vec::new();
    let mut stack: Vec<(gltf::Node, Mat4, usize)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Mat4::IDENTITY, 0))
        .collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > 1024 {
            return Err(err(path, "node hierarchy deeper than 1024 (a cycle?)"));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        for c in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((c, world, depth + 1));
        }
        placed.push((node, world));
    }

    let limit = triangle_limit(opts);
    let mut mesh = Mesh::default();
    // Per vertex, zero where a primitive has none (kept only if some primitive has them).
    let (mut all_normals, mut all_uvs): (Vec<[f32; 3]>, Vec<[f32; 2]>) = (Vec::new(), Vec::new());
    let (mut any_normals, mut any_uvs) = (false, false);
    let mut degenerate = 0u64;
    type VertexKey = (
        usize,
        Option<usize>,
        Option<usize>,
        Option<(usize, [u32; 6])>,
    );
    let mut shared_vertices: HashMap<VertexKey, u32> = HashMap::new();
    let (mut skinned, mut morphed) = (0usize, 0usize);
    let mut punctual = Vec::new();
    for (node, world) in &placed {
        if let Some(light) = node.light() {
            punctual.push(punctual_light(path, &document, &light, world)?);
        }
        if node.mesh().is_some() && node.skin().is_some() {
            skinned += 1;
        }
    }
    let jobs = mesh_jobs(&placed, &materials);
    let mut instancing = Instancing::default();
    let mut singular = 0usize;
    for job in &jobs {
        let (m, world) = (&job.mesh, &job.world);
        let first = mesh.indices.len() as u32;
        let normal_matrix = Mat3::from_mat4(*world).inverse().transpose();
        let flip = world.determinant() < 0.0;
        let mesh_name = label("mesh", m.name(), m.index());
        for prim in m.primitives() {
            let where_ = || format!("{mesh_name}, primitive {}", prim.index());
            if prim.morph_targets().next().is_some() {
                morphed += 1;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| err(path, format!("{}: no POSITION attribute", where_())))?
                .collect();
            let count = positions.len();
            let corner_indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..count as u32).collect(),
            };
            if let Some(&bad) = corner_indices.iter().find(|&&i| i as usize >= count) {
                return Err(err(
                    path,
                    format!("{}: index {bad} out of range ({count} vertices)", where_()),
                ));
            }
            let triangles: Vec<[u32; 3]> = match prim.mode() {
                Mode::Triangles => corner_indices
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect(),
                Mode::TriangleStrip => (2..corner_indices.len())
                    .map(|i| {
                        let [a, b, c] = [
                            corner_indices[i - 2],
                            corner_indices[i - 1],
                            corner_indices[i],
                        ];
                        if i % 2 == 0 {
                            [a, b, c]
                        } else {
                            [b, a, c]
                        }
                    })
                    .collect(),
                Mode::TriangleFan => (2..corner_indices.len())
                    .map(|i| {
                        [
                            corner_indices[0],
                            corner_indices[i - 1],
                            corner_indices[i],
                        ]
                    })
                    .collect(),
                other => {
                    return Err(err(
                        path,
                        format!(
                            "{}: mode {other:?} is not triangles (clustray renders triangle primitives only)",
                            where_()
                        ),
                    ))
                }
            };
            if (mesh.indices.len() + triangles.len()) as u64 > limit {
                return Err(SceneError::TooLarge {
                    path: path.to_path_buf(),
                    line: None,
                    message: format!(
                        "more than {limit} triangles (at {}; a mesh several nodes place counts once)",
                        where_()
                    ),
                });
            }
            let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(|n| n.collect());
            let mat = prim.material();
            let uv_set = mat.index().map_or(0, |i| material_uv[i].set);
            let uvs: Option<Vec<[f32; 2]>> = reader
                .read_tex_coords(uv_set)
                .map(|t| t.into_f32().collect());
            for (what, len) in [
                ("NORMAL", normals.as_ref().map(Vec::len)),
                ("TEXCOORD", uvs.as_ref().map(Vec::len)),
            ] {
                if let Some(len) = len.filter(|&l| l != count) {
                    return Err(err(
                        path,
                        format!(
                            "{}: {what} has {len} values for {count} positions",
                            where_()
                        ),
                    ));
                }
            }
            // Primitives of one node that share their vertex accessors (and material's
            // texture coordinate use) share their vertices.
            let attr = |name: gltf::Semantic| prim.get(&name).map(|a| a.index());
            let key = (
                job.key,
                attr(gltf::Semantic::Positions),
                attr(gltf::Semantic::Normals),
                uvs.as_ref()
                    .and(attr(gltf::Semantic::TexCoords(uv_set)))
                    .map(|a| {
                        (
                            a,
                            mat.index().map_or(UvUse::PLAIN, |i| material_uv[i]).bits(),
                        )
                    }),
            );
            if let Some(&base) = shared_vertices.get(&key) {
                add_triangles(
                    &mut mesh,
                    base,
                    &triangles,
                    flip,
                    mat.index().map_or(default_id, |i| i as u32),
                    &mut degenerate,
                );
                continue;
            }
            let base = mesh.positions.len() as u32;
            shared_vertices.insert(key, base);
            for (i, p) in positions.iter().enumerate() {
                let wp = world.transform_point3(Vec3::from(*p));
                if !wp.is_finite() {
                    return Err(err(
                        path,
                        format!("{}: vertex {i} has a non-finite position", where_()),
                    ));
                }
                mesh.positions.push(wp.to_array());
                let n = normals
                    .as_ref()
                    .and_then(|n| (normal_matrix * Vec3::from(n[i])).try_normalize())
                    .unwrap_or(Vec3::ZERO);
                all_normals.push(n.to_array());
                let uv = match &uvs {
                    Some(t) => {
                        let g = Vec2::from(t[i]);
                        let g = mat.index().map_or(g, |mi| material_uv[mi].transform(g));
                        // glTF's v = 0 is the top of the image, clustray's (OBJ's) the bottom.
                        [g.x, 1.0 - g.y]
                    }
                    None => [0.0, 0.0],
                };
                all_uvs.push(uv);
            }
            any_normals |= normals.is_some();
            any_uvs |= uvs.is_some();
            let material_id = mat.index().map_or(default_id, |i| i as u32);
            add_triangles(
                &mut mesh,
                base,
                &triangles,
                flip,
                material_id,
                &mut degenerate,
            );
        }
        let end = mesh.indices.len() as u32;
        if !job.placements.is_empty() && end > first {
            let prototype = instancing.prototypes.len() as u32;
            instancing.prototypes.push(first..end);
            for w in &job.placements {
                match Instance::new(prototype, Affine3A::from_mat4(*w)) {
                    Some(i) => instancing.instances.push(i),
                    None => singular += 1,
                }
            }
        }
    }
    if singular > 0 {
        warn(
            &mut warnings,
            WarningKind::DegenerateTriangle,
            format!("{singular} instance(s) with a singular transform dropped"),
        );
    }
    mesh.instancing = instancing;
    mesh.normals = any_normals.then_some(all_normals);
    mesh.uvs = any_uvs.then_some(all_uvs);
    if degenerate > 0 {
        warn(
            &mut warnings,
            WarningKind::DegenerateTriangle,
            format!("{degenerate} zero-area triangle(s) dropped"),
        );
    }
    if skinned > 0 || morphed > 0 {
        warn(
            &mut warnings,
            WarningKind::UnsupportedStatement,
            format!(
                "skins ({skinned} node(s)) and morph targets ({morphed} primitive(s)) are not applied: meshes render in their bind pose and base shape"
            ),
        );
    }
    if mesh.indices.is_empty() {
        return Err(SceneError::Empty {
            path: path.to_path_buf(),
            reason: if degenerate > 0 {
                format!("all {degenerate} triangles are degenerate (zero area)")
            } else {
                "its scene's nodes place no triangle primitive".to_string()
            },
        });
    }
    let camera = pick_camera(path, &placed, opts.camera.as_deref(), &mut warnings)?;
    finish_scene(path, mesh, materials, camera, punctual, warnings, opts)
}

/// Lumens per watt: KHR_lights_punctual's photometric units (candela for points and spots,
/// lux for directional lights) to clustray's radiometric ones (W/sr, W/m^2), the conversion
/// Blender's glTF importer makes by default.
pub const LUMENS_PER_WATT: f32 = 683.0;

/// A `KHR_lights_punctual` light placed by its node's world transform (it shines along the
/// node's -z).
fn punctual_light(
    path: &Path,
    doc: &gltf::Document,
    light: &gltf::khr_lights_punctual::Light,
    world: &Mat4,
) -> Result<PunctualLight, SceneError> {
    use gltf::json::extensions::scene::khr_lights_punctual::Type;
    use gltf::json::validation::Checked;
    let what = label("light", light.name(), light.index());
    // The crate's `kind()` unwraps these two: checked here first.
    let raw = doc
        .as_json()
        .extensions
        .as_ref()
        .and_then(|e| e.khr_lights_punctual.as_ref())
        .and_then(|l| l.lights.get(light.index()));
    match raw.map(|r| (&r.type_, r.spot.is_some())) {
        Some((Checked::Valid(Type::Spot), false)) => {
            return Err(err(
                path,
                format!("{what}: a spot without its 'spot' cone angles"),
            ))
        }
        Some((Checked::Valid(_), _)) => {}
        _ => return Err(err(path, format!("{what}: no valid 'type'"))),
    }
    let intensity = light.intensity();
    if !(intensity.is_finite() && intensity >= 0.0) {
        return Err(err(
            path,
            format!("{what}: intensity {intensity} must be finite and >= 0"),
        ));
    }
    let color = Vec3::from(light.color()).max(Vec3::ZERO);
    let radiometric = color * (intensity / LUMENS_PER_WATT);
    let position = world.transform_point3(Vec3::ZERO);
    let axis = world.transform_vector3(-Vec3::Z).normalize_or_zero();
    if axis == Vec3::ZERO && !matches!(light.kind(), gltf::khr_lights_punctual::Kind::Point) {
        return Err(err(
            path,
            format!("{what}: its node's transform is singular"),
        ));
    }
    let kind = match light.kind() {
        gltf::khr_lights_punctual::Kind::Point => PunctualKind::Point { position },
        gltf::khr_lights_punctual::Kind::Directional => {
            PunctualKind::Directional { towards: -axis }
        }
        gltf::khr_lights_punctual::Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => {
            let outer = outer_cone_angle.clamp(0.0, std::f32::consts::FRAC_PI_2);
            let inner = inner_cone_angle.clamp(0.0, outer);
            PunctualKind::Spot {
                position,
                direction: axis,
                cos_inner: inner.cos(),
                cos_outer: outer.cos(),
            }
        }
    };
    Ok(PunctualLight {
        kind,
        intensity: radiometric,
    })
}

/// One glTF mesh to add: placed in scene space by `world` (a node of its own), or, with
/// `placements`, stored once in object space (`world` the identity) as a prototype that each
/// placement instances.
struct MeshJob<'a> {
    /// Vertex-sharing key: the node's index, or `usize::MAX - mesh index` for a prototype.
    key: usize,
    mesh: gltf::Mesh<'a>,
    world: Mat4,
    placements: Vec<Mat4>,
}

/// The meshes of the placed nodes, in node order, then (in mesh order) each mesh that two or
/// more nodes place, once, as a prototype with those nodes' transforms. A mesh whose material
/// emits is copied per node instead: each emitting triangle is a light of its own
/// ([`super::instance`]).
fn mesh_jobs<'a>(placed: &[(gltf::Node<'a>, Mat4)], materials: &[Material]) -> Vec<MeshJob<'a>> {
    let mut uses: HashMap<usize, Vec<Mat4>> = HashMap::new();
    for (node, world) in placed {
        if let Some(m) = node.mesh() {
            uses.entry(m.index()).or_default().push(*world);
        }
    }
    let emits = |m: &gltf::Mesh| {
        m.primitives().any(|p| {
            p.material()
                .index()
                .and_then(|i| materials.get(i))
                .is_some_and(|mat| mat.emission.max_element() > 0.0)
        })
    };
    let instanced = |m: &gltf::Mesh| uses.get(&m.index()).is_some_and(|u| u.len() > 1) && !emits(m);
    let mut jobs: Vec<MeshJob> = placed
        .iter()
        .filter_map(|(node, world)| {
            let m = node.mesh()?;
            (!instanced(&m)).then(|| MeshJob {
                key: node.index(),
                mesh: m,
                world: *world,
                placements: Vec::new(),
            })
        })
        .collect();
    let mut shared: Vec<gltf::Mesh> = Vec::new();
    for (node, _) in placed {
        if let Some(m) = node.mesh() {
            if instanced(&m) && !shared.iter().any(|s| s.index() == m.index()) {
                shared.push(m);
            }
        }
    }
    shared.sort_by_key(|m| m.index());
    for m in shared {
        let placements = uses.get(&m.index()).cloned().unwrap_or_default();
        jobs.push(MeshJob {
            key: usize::MAX - m.index(),
            mesh: m,
            world: Mat4::IDENTITY,
            placements,
        });
    }
    jobs
}

/// Appends `triangles` (indices relative to vertex `base`) of material `material_id`, reversed
/// where the transform mirrors, dropping (and counting) those of zero area.
fn add_triangles(
    mesh: &mut Mesh,
    base: u32,
    triangles: &[[u32; 3]],
    flip: bool,
    material_id: u32,
    degenerate: &mut u64,
) {
    for &t in triangles {
        let [a, b, c] = t.map(|i| Vec3::from(mesh.positions[(base + i) as usize]));
        if (b - a).cross(c - a).length_squared() <= 0.0 {
            *degenerate += 1;
            continue;
        }
        let t = if flip { [t[0], t[2], t[1]] } else { t };
        mesh.indices.push(t.map(|i| base + i));
        mesh.material_ids.push(material_id);
    }
}

/// The camera `wanted` names (a name, else an index into the file's cameras), or the first
/// perspective camera placed in the scene; `None` when there is none (the bounds are framed).
fn pick_camera(
    path: &Path,
    placed: &[(gltf::Node, Mat4)],
    wanted: Option<&str>,
    warnings: &mut Vec<Warning>,
) -> Result<Option<CameraDesc>, SceneError> {
    let cameras: Vec<(gltf::camera::Camera, Mat4)> = placed
        .iter()
        .filter_map(|(n, w)| n.camera().map(|c| (c, *w)))
        .collect();
    let describe = || {
        let names: Vec<String> = cameras
            .iter()
            .map(|(c, _)| label("camera", c.name(), c.index()))
            .collect();
        if names.is_empty() {
            "the scene places no camera".to_string()
        } else {
            format!("its cameras: {}", names.join(", "))
        }
    };
    let chosen = match wanted {
        Some(w) => Some(
            cameras
                .iter()
                .find(|(c, _)| c.name() == Some(w))
                .or_else(|| {
                    w.parse::<usize>()
                        .ok()
                        .and_then(|i| cameras.iter().find(|(c, _)| c.index() == i))
                })
                .ok_or_else(|| err(path, format!("no camera '{w}' ({})", describe())))?,
        ),
        None => cameras
            .iter()
            .find(|(c, _)| matches!(c.projection(), gltf::camera::Projection::Perspective(_))),
    };
    let Some((cam, world)) = chosen else {
        if !cameras.is_empty() {
            warnings.push(Warning::new(
                WarningKind::UnsupportedStatement,
                path,
                None,
                "only orthographic cameras, which clustray cannot use: the bounds are framed instead",
            ));
        }
        return Ok(None);
    };
    let gltf::camera::Projection::Perspective(p) = cam.projection() else {
        return Err(err(
            path,
            format!(
                "{} is orthographic; clustray's camera is a pinhole",
                label("camera", cam.name(), cam.index())
            ),
        ));
    };
    // glTF cameras look down their node's -z with +y up.
    let position = world.transform_point3(Vec3::ZERO);
    let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
    let up = world.transform_vector3(Vec3::Y).normalize_or_zero();
    if forward == Vec3::ZERO || up == Vec3::ZERO {
        return Err(err(
            path,
            format!(
                "{}: its node's transform is singular",
                label("camera", cam.name(), cam.index())
            ),
        ));
    }
    Ok(Some(CameraDesc {
        position,
        target: position + forward,
        up,
        fov_y_deg: p.yfov().to_degrees(),
    }))
}

/// How a material's primitives read their texture coordinates: the set and the
/// `KHR_texture_transform` of its base colour texture (else of its first texture).
#[derive(Clone, Copy, Debug)]
struct UvUse {
    set: u32,
    offset: Vec2,
    rotation: f32,
    scale: Vec2,
}

impl UvUse {
    const PLAIN: UvUse = UvUse {
        set: 0,
        offset: Vec2::ZERO,
        rotation: 0.0,
        scale: Vec2::ONE,
    };

    fn of(info: &gltf::texture::Info) -> UvUse {
        match info.texture_transform() {
            Some(t) => UvUse {
                set: t.tex_coord().unwrap_or(info.tex_coord()),
                offset: Vec2::from(t.offset()),
                rotation: t.rotation(),
                scale: Vec2::from(t.scale()),
            },
            None => UvUse {
                set: info.tex_coord(),
                ..UvUse::PLAIN
            },
        }
    }

    /// `KHR_texture_transform`: scale, then rotate (counter-clockwise in the image, which is
    /// clockwise in (u, v) with v down), then offset. The rotation's sign is the one Babylon,
    /// three.js, Blender's importer and exporter and the TextureTransformTest sample model
    /// agree on; the GLSL listing in the extension's text has the opposite one
    /// (KhronosGroup/glTF issue 1563, open).
    fn transform(&self, uv: Vec2) -> Vec2 {
        let s = uv * self.scale;
        let (sin, cos) = self.rotation.sin_cos();
        Vec2::new(cos * s.x + sin * s.y, -sin * s.x + cos * s.y) + self.offset
    }

    /// The use as bits, to key vertices by.
    fn bits(&self) -> [u32; 6] {
        [
            self.set,
            self.offset.x.to_bits(),
            self.offset.y.to_bits(),
            self.rotation.to_bits(),
            self.scale.x.to_bits(),
            self.scale.y.to_bits(),
        ]
    }

    fn same(&self, o: &UvUse) -> bool {
        self.set == o.set
            && self.offset == o.offset
            && self.rotation == o.rotation
            && self.scale == o.scale
    }
}

/// The glTF materials as clustray materials (module docs), in file order, with each one's
/// texture coordinate use.
fn convert_materials(
    path: &Path,
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    dir: &Path,
    warnings: &mut Vec<Warning>,
) -> (Vec<Material>, Vec<UvUse>) {
    let mut images: HashMap<usize, Option<Arc<Texture>>> = HashMap::new();
    let mut image = |tex: gltf::texture::Texture, warnings: &mut Vec<Warning>, what: &str| {
        let img = tex.source();
        images
            .entry(img.index())
            .or_insert_with(|| match read_image(path, &img, buffers, dir, warnings) {
                Ok(t) => Some(Arc::new(t)),
                Err(e) => {
                    warnings.push(Warning::new(
                        WarningKind::MissingTexture,
                        path,
                        None,
                        format!(
                            "cannot use {} ({e}) for {what}; the material keeps its factor",
                            label("image", img.name(), img.index())
                        ),
                    ));
                    None
                }
            })
            .clone()
    };
    let options = |tex: &gltf::texture::Texture| {
        use gltf::texture::WrappingMode;
        let s = tex.sampler();
        MapOptions {
            clamp: s.wrap_s() == WrappingMode::ClampToEdge
                && s.wrap_t() == WrappingMode::ClampToEdge,
            ..MapOptions::default()
        }
    };
    let (mut approximated, mut emissive_textures, mut blend) = (0, 0, 0);
    let mut out = Vec::new();
    let mut uv_uses = Vec::new();
    for m in doc.materials() {
        let name = m
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("material {}", m.index().unwrap_or(0)));
        let pbr = m.pbr_metallic_roughness();
        let factor = Vec4::from(pbr.base_color_factor());
        let base = factor.truncate().clamp(Vec3::ZERO, Vec3::ONE);
        let metallic = pbr.metallic_factor().clamp(0.0, 1.0);
        let roughness = pbr.roughness_factor().clamp(0.0, 1.0);
        let ior = m.ior().filter(|i| *i >= 1.0).unwrap_or(1.5);
        let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor());
        let specular_factor = m.specular().map_or(1.0, |s| s.specular_factor());
        let uv = pbr
            .base_color_texture()
            .as_ref()
            .map(UvUse::of)
            .or_else(|| {
                m.normal_texture().map(|n| UvUse {
                    set: n.tex_coord(),
                    ..UvUse::PLAIN
                })
            })
            .unwrap_or(UvUse::PLAIN);
        let others: Vec<UvUse> = [pbr.metallic_roughness_texture(), m.emissive_texture()]
            .iter()
            .flatten()
            .map(UvUse::of)
            .chain(m.normal_texture().map(|n| UvUse {
                set: n.tex_coord(),
                offset: Vec2::ZERO,
                rotation: 0.0,
                scale: Vec2::ONE,
            }))
            .collect();
        if others.iter().any(|o| !o.same(&uv)) && pbr.base_color_texture().is_some() {
            warnings.push(Warning::new(
                WarningKind::UnsupportedOption,
                path,
                None,
                format!(
                    "material '{name}': its textures use different texture coordinates or transforms; all are read with the base colour texture's"
                ),
            ));
        }
        let specular_color = m
            .specular()
            .map_or(Vec3::ONE, |s| Vec3::from(s.specular_color_factor()));
        let mut mat = Material::metallic_roughness(&name, base, metallic, roughness, ior);
        mat.specular = specular_color.max(Vec3::ZERO);
        mat.specular_weight = specular_factor.clamp(0.0, 1.0);
        if transmission >= 0.5 {
            mat.kind = MaterialKind::Dielectric;
            mat.transmission = base;
            mat.diffuse = Vec3::ZERO;
            approximated += 1;
        }
        let strength = m.emissive_strength().unwrap_or(1.0).max(0.0);
        mat.emission = Vec3::from(m.emissive_factor()).max(Vec3::ZERO) * strength;
        let mut textures = MaterialTextures::default();
        let alpha_mode = m.alpha_mode();
        if alpha_mode == gltf::material::AlphaMode::Blend {
            blend += 1;
        }
        // The alpha factor that moves the file's cut-off onto clustray's fixed one.
        let cutoff = match alpha_mode {
            gltf::material::AlphaMode::Mask => m.alpha_cutoff().unwrap_or(0.5),
            gltf::material::AlphaMode::Blend => 0.5,
            gltf::material::AlphaMode::Opaque => 0.0,
        };
        let alpha_scale = if cutoff > 0.0 {
            super::AlphaMask::CUTOFF / cutoff
        } else {
            1.0
        };
        if let Some(info) = pbr.base_color_texture() {
            if let Some(t) = image(
                info.texture(),
                warnings,
                &format!("the base colour of material '{name}'"),
            ) {
                let o = MapOptions {
                    factor: factor * Vec4::new(1.0, 1.0, 1.0, alpha_scale),
                    ..options(&info.texture())
                };
                // The base colour (a smooth dielectric's tint stays the factor).
                if mat.kind != MaterialKind::Dielectric {
                    textures.diffuse = Some(TextureMap::color_map(t.clone(), o));
                }
                if cutoff > 0.0 && t.has_alpha() {
                    let mut a = TextureMap::alpha_map(t, o);
                    a.channel = super::texture::Channel::Alpha;
                    textures.alpha = Some(a);
                }
            }
        }
        if cutoff > 0.0 && textures.alpha.is_none() && factor.w < cutoff {
            // A constant alpha below the cut-off: the whole material is a hole.
            if let Some(hole) = Texture::from_rgba8(1, 1, vec![[0, 0, 0, 0]]) {
                let mut a = TextureMap::alpha_map(Arc::new(hole), MapOptions::default());
                a.channel = super::texture::Channel::Alpha;
                textures.alpha = Some(a);
            }
        }
        if let Some(n) = m.normal_texture() {
            if let Some(t) = image(
                n.texture(),
                warnings,
                &format!("the normal map of material '{name}'"),
            ) {
                // glTF's normal scale multiplies the decoded x and y (the map's multiplier).
                let opts = MapOptions {
                    bump_multiplier: n.scale(),
                    ..options(&n.texture())
                };
                textures.normal = Some(TextureMap::normal_map(t, opts));
            }
        }
        if let Some(info) = pbr.metallic_roughness_texture() {
            if let Some(t) = image(
                info.texture(),
                warnings,
                &format!("the metallic-roughness map of material '{name}'"),
            ) {
                // Data, not colour: linear; green x roughnessFactor, blue x metallicFactor.
                let o = MapOptions {
                    factor: Vec4::new(1.0, roughness, metallic, 1.0),
                    ..options(&info.texture())
                };
                let mut map = TextureMap::normal_map(t, o);
                map.channel = super::texture::Channel::G;
                textures.metallic_roughness = Some(map);
            }
        }
        if let Some(info) = m.emissive_texture() {
            emissive_textures += 1;
            if let Some(t) = image(
                info.texture(),
                warnings,
                &format!("the emission of material '{name}'"),
            ) {
                mat.emission *= mean_color(&t);
            }
        }
        mat.textures = textures;
        out.push(mat);
        uv_uses.push(uv);
    }
    if approximated > 0 {
        warnings.push(Warning::new(
            WarningKind::UnsupportedStatement,
            path,
            None,
            format!(
                "{approximated} transmissive material(s) (KHR_materials_transmission) rendered as smooth glass, whatever their roughness (clustray has no rough dielectric yet)"
            ),
        ));
    }
    if emissive_textures > 0 {
        warnings.push(Warning::new(
            WarningKind::UnsupportedOption,
            path,
            None,
            format!("{emissive_textures} emissive texture(s) reduced to their mean colour (clustray's emitters are uniform)"),
        ));
    }
    if blend > 0 {
        warnings.push(Warning::new(
            WarningKind::UnsupportedOption,
            path,
            None,
            format!("{blend} material(s) with alphaMode BLEND rendered as cut-outs at alpha 0.5"),
        ));
    }
    (out, uv_uses)
}

/// The mean linear colour of a texture (sRGB-decoded unless it is float).
fn mean_color(t: &Texture) -> Vec3 {
    let space = if t.is_float() {
        super::texture::ColorSpace::Linear
    } else {
        super::texture::ColorSpace::Srgb
    };
    let mut sum = glam::DVec3::ZERO;
    for y in 0..t.height() {
        for x in 0..t.width() {
            sum += t.texel(x, y, space).truncate().as_dvec3();
        }
    }
    (sum / (f64::from(t.width()) * f64::from(t.height()))).as_vec3()
}

/// Decodes one glTF image: from a buffer view, a data URI, or a file named relative to the
/// glTF's folder (percent-decoded, `\` read as `/`, letter case forgiven with a warning).
fn read_image(
    path: &Path,
    img: &gltf::image::Image,
    buffers: &[gltf::buffer::Data],
    dir: &Path,
    warnings: &mut Vec<Warning>,
) -> Result<Texture, String> {
    match img.source() {
        gltf::image::Source::View { view, mime_type } => {
            let data = buffers
                .get(view.buffer().index())
                .ok_or("its buffer view's buffer is missing")?;
            let bytes = data
                .0
                .get(view.offset()..view.offset() + view.length())
                .ok_or("its buffer view is outside the buffer")?;
            let ext = mime_type.rsplit('/').next().unwrap_or("png");
            let name = PathBuf::from(format!("{}#image{}.{ext}", path.display(), img.index()));
            Texture::decode_embedded(&name, bytes).map_err(|e| e.to_string())
        }
        gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
            let data = gltf::buffer::Data::from_source(gltf::buffer::Source::Uri(uri), None)
                .map_err(|e| format!("bad data URI: {e}"))?;
            let name = PathBuf::from(format!("{}#image{}", path.display(), img.index()));
            Texture::decode_embedded(&name, &data.0).map_err(|e| e.to_string())
        }
        gltf::image::Source::Uri { uri, .. } => {
            let name = percent_decode(uri);
            let found = find_texture(dir, &name);
            if found.case_differs {
                warnings.push(Warning::new(
                    WarningKind::TextureNameCase,
                    path,
                    None,
                    format!(
                        "image '{uri}' is not on disk in that letter case; using '{}'",
                        found.path.display()
                    ),
                ));
            }
            super::load::open_texture(&found.path)
                .map_err(|e| format!("'{}': {e}", found.path.display()))
        }
    }
}

/// `%XX` escapes of a URI decoded (invalid ones kept as written).
fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_escapes_decode_and_bad_ones_stay() {
        assert_eq!(percent_decode("a%20b.png"), "a b.png");
        assert_eq!(percent_decode("100%.png"), "100%.png");
        assert_eq!(percent_decode("x%2"), "x%2");
        assert_eq!(percent_decode("%C3%A9.png"), "é.png");
    }

    #[test]
    fn texture_transform_scales_rotates_then_offsets() {
        let t = UvUse {
            set: 0,
            offset: Vec2::new(0.5, 0.0),
            rotation: std::f32::consts::FRAC_PI_2,
            scale: Vec2::new(2.0, 2.0),
        };
        // (1, 0) scaled to (2, 0), rotated to (0, -2), offset to (0.5, -2).
        let r = t.transform(Vec2::new(1.0, 0.0));
        assert!((r - Vec2::new(0.5, -2.0)).length() < 1e-6, "{r}");
    }
}
