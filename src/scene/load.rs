//! Wavefront OBJ + MTL loading into one [`super::Mesh`], its materials and their textures.
//!
//! The OBJ is parsed in parallel by `obj/` (errors name `file:line` and the offending
//! token), its material libraries by `obj/mtl.rs`, and each texture file they name is decoded
//! once ([`Texture`], shared by every material using it).
//!
//! Policy (strict by default, [`LoadOptions::lenient`] to forgive):
//! - **errors** (strict) / **skipped with a warning** (lenient): bad numbers (`1.0e`,
//!   `3.1+e2`), non-finite (`nan`, `inf`) or enormous (|x| > 1e18) coordinates, vertex
//!   weight 0, zero or out-of-range face indices, malformed face vertices, binary garbage.
//!   Lenient mode replaces a bad vertex by a placeholder and drops the faces using it, so the
//!   numbering of the rest of the file is unchanged;
//! - **errors always**: UTF-16/UTF-32 text, no triangles at all (empty file, only lines or
//!   points, all faces degenerate), a scene too large for the memory available;
//! - **warnings always**: missing or unreadable MTL (default grey), unknown `usemtl` names,
//!   MTL lines with typos (only that line is dropped), unsupported OBJ/MTL statements and
//!   texture options (once per kind), missing or unreadable textures (once per file: the
//!   materials keep their constants), non-UTF-8 bytes (read as Latin-1), faces with fewer
//!   than three vertices, degenerate (zero-area) triangles
//!   (dropped), negative emission (clamped), no light in the scene.
//!
//! Polygons with more than three vertices are triangulated correctly, concave ones by ear
//! clipping. Negative (relative) indices are supported. `usemtl` names are looked up in all
//! the file's material libraries, wherever its `mtllib` lines are.

use super::obj::chunk::NO_MATERIAL;
use super::obj::mtl::{parse_mtl, MapSlot, MapStatement, MtlFile, MtlMaterial};
use super::obj::{parse_obj, ObjParse};
use super::texture::{MaterialTextures, Texture, TextureMap};
use super::texture_name::find_texture;
use super::{
    CameraDesc, Material, MaterialKind, ParseError, Scene, Sidecar, SidecarError, Warning,
    WarningKind,
};
use crate::sky::{Sky, SkyError};
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Memory budget per triangle used to refuse scenes too large for the machine: mesh, the
/// parser's intermediate buffers, BVH and per-triangle tables together.
pub const BYTES_PER_TRIANGLE: u64 = 200;

/// Options for [`load_obj`].
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Do not read the `.toml` sidecar next to the OBJ.
    pub ignore_sidecar: bool,
    /// Skip bad lines and faces (with a warning per kind of problem) instead of failing; see
    /// the module docs for what counts as bad.
    pub lenient: bool,
    /// Refuse scenes with more triangles than this. `None`: derived from the memory available
    /// (`MemAvailable` in `/proc/meminfo` / `BYTES_PER_TRIANGLE`).
    pub max_triangles: Option<u64>,
    /// The sky to use instead of the one the sidecar describes (the CLI builds it from the
    /// sidecar and its flags). `None`: built from the sidecar (black without one).
    pub sky: Option<Sky>,
    /// The camera of the file to use, by name or index (glTF; `render --camera`). `None`: the
    /// file's first camera. A file without cameras (OBJ) refuses a name.
    pub camera: Option<String>,
}

/// Why a scene could not be loaded. Every message begins with the file's path, followed by
/// `:LINE` when a line is known.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The OBJ cannot be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The OBJ is malformed.
    #[error(transparent)]
    Parse(ParseError),
    /// The file is not UTF-8 (or Latin-1) text: UTF-16, UTF-32.
    #[error("{path}: {message}")]
    Encoding {
        /// The file.
        path: PathBuf,
        /// What was found and what to do.
        message: String,
    },
    /// The OBJ holds no triangle.
    #[error("{path}: no triangles ({reason})")]
    Empty {
        /// The file.
        path: PathBuf,
        /// Why: no faces at all, only lines/points, all faces degenerate...
        reason: String,
    },
    /// The scene would not fit in memory.
    #[error("{path}{}: scene too large: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The line where the limit was passed, when known.
        line: Option<usize>,
        /// Sizes and limit.
        message: String,
    },
    /// The sidecar is malformed.
    #[error(transparent)]
    Sidecar(#[from] SidecarError),
    /// A glTF file is malformed or uses what clustray cannot render (the message says what,
    /// and where: mesh, primitive, material, camera).
    #[error("{path}: {message}")]
    Gltf {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where in the file.
        message: String,
    },
    /// The sky the sidecar describes cannot be built (e.g. its envmap cannot be read).
    #[error("{sidecar}: {source}")]
    Sky {
        /// The sidecar.
        sidecar: PathBuf,
        /// Cause (names the envmap file where there is one).
        source: SkyError,
    },
}

impl SceneError {
    /// The 1-based line the error points at, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            SceneError::Parse(e) | SceneError::Sidecar(SidecarError::Parse(e)) => e.line,
            SceneError::TooLarge { line, .. } => *line,
            _ => None,
        }
    }
}

/// Largest material library read (a real MTL is kilobytes; this stops `mtllib /dev/zero`).
const MAX_MTL_BYTES: u64 = 64 << 20;

/// Reads an MTL file: only regular files, at most [`MAX_MTL_BYTES`].
fn read_material_library(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind, Read};
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    if meta.len() > MAX_MTL_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!(
                "{} bytes, more than the {MAX_MTL_BYTES}-byte limit",
                meta.len()
            ),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?
        .take(MAX_MTL_BYTES)
        .read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// The triangle limit for `opts` (never above `u32::MAX`: indices are 32-bit).
pub fn triangle_limit(opts: &LoadOptions) -> u64 {
    opts.max_triangles
        .or_else(|| crate::memory::mem_available().map(|m| m / BYTES_PER_TRIANGLE))
        .unwrap_or(u64::MAX)
        .min(u64::from(u32::MAX))
}

/// The files one `mtllib` line names: the whole argument if such a file exists (names may
/// contain spaces), else its whitespace-separated parts.
fn mtllib_files(dir: &Path, arg: &str) -> Vec<PathBuf> {
    let whole = dir.join(arg);
    if whole.is_file() || !arg.contains(char::is_whitespace) {
        vec![whole]
    } else {
        arg.split_whitespace().map(|a| dir.join(a)).collect()
    }
}

/// Reads and parses the material libraries named by `mtllib` lines, each file once, in order.
fn load_mtllibs(
    obj: &Path,
    mtllibs: &[(String, usize)],
    warnings: &mut Vec<Warning>,
) -> Vec<(PathBuf, MtlFile)> {
    let dir = obj.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut args_seen: Vec<&str> = Vec::new();
    let mut out: Vec<(PathBuf, MtlFile)> = Vec::new();
    for (arg, line) in mtllibs {
        if args_seen.contains(&arg.as_str()) {
            continue;
        }
        args_seen.push(arg);
        for file in mtllib_files(&dir, arg) {
            if out.iter().any(|(f, _)| *f == file) {
                continue;
            }
            match read_material_library(&file) {
                Err(e) => warnings.push(Warning::new(
                    WarningKind::MissingMaterialLibrary,
                    &file,
                    None,
                    format!(
                        "cannot read material library ({e}; mtllib at {}:{line}); its materials are default grey",
                        obj.display()
                    ),
                )),
                Ok(bytes) => match parse_mtl(&file, &bytes) {
                    Err(e) => {
                        let why = match e {
                            SceneError::Encoding { message, .. } => message,
                            e => e.to_string(),
                        };
                        warnings.push(Warning::new(
                            WarningKind::MaterialLibraryNotText,
                            &file,
                            None,
                            format!(
                                "{why}; material library ignored, its materials are default grey"
                            ),
                        ));
                    }
                    Ok(m) => {
                        warnings.extend(m.warnings.iter().cloned());
                        out.push((file, m));
                    }
                },
            }
        }
    }
    out
}

/// Largest texture file read.
const MAX_TEXTURE_BYTES: u64 = 1 << 30;

/// Decodes one texture file: only regular files of at most [`MAX_TEXTURE_BYTES`].
pub(super) fn open_texture(path: &Path) -> Result<Texture, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".to_string());
    }
    if meta.len() > MAX_TEXTURE_BYTES {
        return Err(format!(
            "{} bytes, more than the {MAX_TEXTURE_BYTES}-byte limit",
            meta.len()
        ));
    }
    Texture::open(path).map_err(|e| e.to_string())
}

/// One use of a texture file: material, statement, the MTL it is in.
struct TextureUse<'a> {
    material: usize,
    statement: &'a MapStatement,
    mtl: &'a Path,
}

/// Decodes every texture the materials name (each file once, in parallel) and gives each
/// material its maps. A file that cannot be used gets one warning (naming the first material
/// using it); its materials keep their constants.
fn load_textures(
    libs: &[(PathBuf, MtlFile)],
    materials: &[&MtlMaterial],
    warnings: &mut Vec<Warning>,
) -> Vec<MaterialTextures> {
    // Each file once: its path, whether it was found only by ignoring case, its uses.
    let mut uses: Vec<(PathBuf, Vec<TextureUse>)> = Vec::new();
    let mut case_found: Vec<(usize, String)> = Vec::new();
    let mut by_key: HashMap<PathBuf, usize> = HashMap::new();
    let mut mi = 0usize;
    for (mtl, lib) in libs {
        let dir = mtl.parent().map(Path::to_path_buf).unwrap_or_default();
        for m in &lib.materials {
            for st in &m.maps {
                let found = find_texture(&dir, &st.file);
                let path = found.path;
                let key = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
                let k = *by_key.entry(key).or_insert_with(|| {
                    uses.push((path, Vec::new()));
                    uses.len() - 1
                });
                if found.case_differs && !case_found.iter().any(|(i, _)| *i == k) {
                    case_found.push((k, st.file.clone()));
                }
                uses[k].1.push(TextureUse {
                    material: mi,
                    statement: st,
                    mtl,
                });
            }
            mi += 1;
        }
    }
    for (k, written) in case_found {
        let (path, users) = &uses[k];
        let u = &users[0];
        warnings.push(Warning::new(
            WarningKind::TextureNameCase,
            u.mtl,
            Some(u.statement.line),
            format!(
                "texture '{written}' (material '{}') is not on disk in that letter case; using '{}'",
                materials[u.material].name,
                path.display()
            ),
        ));
    }
    let decoded: Vec<Result<Arc<Texture>, String>> = uses
        .par_iter()
        .map(|(path, _)| open_texture(path).map(Arc::new))
        .collect();
    let mut out = vec![MaterialTextures::default(); materials.len()];
    for ((path, users), tex) in uses.iter().zip(decoded) {
        match tex {
            Err(e) => {
                let u = &users[0];
                let more = users.len() - 1;
                warnings.push(Warning::new(
                    WarningKind::MissingTexture,
                    u.mtl,
                    Some(u.statement.line),
                    format!(
                    "cannot use texture '{}' ({e}) for {} of material '{}'{}; the material {}",
                    path.display(),
                    u.statement.keyword,
                    materials[u.material].name,
                    if more > 0 {
                        format!(" (and {more} more use{} of it, whose materials fall back the same way)", if more == 1 { "" } else { "s" })
                    } else {
                        String::new()
                    },
                    u.statement.slot.fallback(),
                )));
            }
            Ok(t) => {
                for u in users {
                    let o = u.statement.options;
                    let tm = &mut out[u.material];
                    let t = t.clone();
                    match u.statement.slot {
                        MapSlot::Diffuse => tm.diffuse = Some(TextureMap::color_map(t, o)),
                        MapSlot::Specular => tm.specular = Some(TextureMap::color_map(t, o)),
                        MapSlot::Alpha => tm.alpha = Some(TextureMap::alpha_map(t, o)),
                        MapSlot::Bump => tm.bump = Some(TextureMap::bump_map(t, o)),
                        MapSlot::Normal => tm.normal = Some(TextureMap::normal_map(t, o)),
                    }
                }
            }
        }
    }
    out
}

/// Maps MTL statements and the textures that could be read to a [`Material`].
fn convert_material(m: &MtlMaterial, textures: MaterialTextures) -> Material {
    let dissolve = m.d.or(m.tr.map(|t| 1.0 - t)).unwrap_or(1.0);
    let kd = m.kd.unwrap_or(Vec3::splat(0.5));
    // A diffuse texture replaces Kd: `Kd 0` beside one does not make a mirror.
    let kd_kind = if textures.diffuse.is_some() {
        Vec3::ONE
    } else {
        kd
    };
    let mut mat = Material::from_mtl(
        &m.name,
        kd_kind,
        m.ks.unwrap_or(Vec3::ZERO),
        m.ns.unwrap_or(1.0),
        m.ke.unwrap_or(Vec3::ZERO),
        m.ni.unwrap_or(1.5),
        dissolve,
        m.illum,
        m.tf,
    );
    mat.diffuse = kd.clamp(Vec3::ZERO, Vec3::ONE);
    // The PBR extension (`Pr`, `Pm`): glTF's metallic-roughness model, the one clustray has
    // for both formats, over `Kd` (and `map_Kd`) as the base colour, `Ni` its index. Glass
    // (`illum` 4, 6, 7 or `d` < 1) stays glass.
    if (m.pr.is_some() || m.pm.is_some()) && mat.kind != MaterialKind::Dielectric {
        let emission = mat.emission;
        mat = Material::metallic_roughness(
            &m.name,
            mat.diffuse,
            m.pm.unwrap_or(0.0),
            m.pr.unwrap_or(0.5),
            m.ni.unwrap_or(1.5),
        );
        mat.emission = emission;
    }
    mat.textures = textures;
    mat
}

/// The materials of the libraries (in order) plus the default grey at the end, and each
/// `usemtl` name's material (the last definition of a name counts; unknown names get the
/// default, with a warning).
fn build_materials(
    obj_path: &Path,
    obj: &ObjParse,
    libs: &[(PathBuf, MtlFile)],
    warnings: &mut Vec<Warning>,
) -> (Vec<Material>, Vec<u32>) {
    let all: Vec<&MtlMaterial> = libs.iter().flat_map(|(_, l)| &l.materials).collect();
    let textures = load_textures(libs, &all, warnings);
    let mut mats: Vec<Material> = all
        .iter()
        .zip(textures)
        .map(|(m, t)| convert_material(m, t))
        .collect();
    let default_id = mats.len() as u32;
    mats.push(Material::default_grey());
    let by_name: HashMap<&str, u32> = all
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name.as_str(), i as u32))
        .collect();
    let ids = obj
        .materials
        .iter()
        .map(|(name, line)| match by_name.get(name.as_str()) {
            Some(&i) => i,
            None => {
                warnings.push(Warning::new(
                    WarningKind::UnknownMaterial,
                    obj_path,
                    Some(*line),
                    format!(
                        "usemtl '{name}': no such material in the material libraries; its faces are default grey"
                    ),
                ));
                default_id
            }
        })
        .collect();
    (mats, ids)
}

/// True if some triangle of non-zero area emits (what [`Scene::emissive_triangles`] finds).
fn has_emitter(scene: &Scene) -> bool {
    let emits: Vec<bool> = scene
        .materials
        .iter()
        .map(|m| m.emission.max_element() > 0.0)
        .collect();
    let m = &scene.mesh;
    (0..m.world_triangles())
        .into_par_iter()
        .any(|t| emits[m.material_ids[t] as usize] && m.triangle_area(t) > 0.0)
}

/// The bytes of scene file `path` (OBJ, glTF): a file, not a directory, whose text and the
/// loader's buffers (about four times its size) fit in the memory available.
pub(super) fn read_scene_file(path: &Path) -> Result<Vec<u8>, SceneError> {
    let io = |source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "is a directory",
        )));
    }
    // The text and the parser's buffers must fit.
    if let Some(avail) = crate::memory::mem_available() {
        if meta.len().saturating_mul(4) > avail {
            return Err(SceneError::TooLarge {
                path: path.to_path_buf(),
                line: None,
                message: format!(
                    "the file has {} MB, loading it needs about {} MB and only {} MB are available",
                    meta.len() >> 20,
                    meta.len().saturating_mul(4) >> 20,
                    avail >> 20
                ),
            });
        }
    }
    std::fs::read(path).map_err(io)
}

/// Loads a scene file of any format clustray reads: glTF 2.0 (`.gltf`, `.glb`, or a binary
/// glTF header; [`super::gltf`]) or else Wavefront OBJ ([`load_obj`]).
pub fn load_scene(path: &Path, opts: &LoadOptions) -> Result<Scene, SceneError> {
    if super::gltf::is_gltf(path) {
        super::gltf::load_gltf(path, opts)
    } else {
        load_obj(path, opts)
    }
}

/// Loads an OBJ (and its MTL, textures and optional sidecar) into a [`Scene`]; see the module
/// docs for what is an error and what a warning. Warnings go to [`Scene::warnings`].
pub fn load_obj(path: &Path, opts: &LoadOptions) -> Result<Scene, SceneError> {
    if let Some(c) = &opts.camera {
        return Err(SceneError::Parse(ParseError {
            path: path.to_path_buf(),
            line: None,
            message: format!("camera '{c}' asked for, but an OBJ file has no cameras"),
        }));
    }
    let bytes = read_scene_file(path)?;
    let limit = triangle_limit(opts);
    let obj = parse_obj(path, &bytes, opts.lenient, limit)?;
    drop(bytes);
    let mut warnings = obj.warnings.clone();
    let libs = load_mtllibs(path, &obj.mtllibs, &mut warnings);
    let (mats, name_to_mat) = build_materials(path, &obj, &libs, &mut warnings);
    let default_id = mats.len() as u32 - 1;
    let material_of = |name: u32| {
        if name == NO_MATERIAL {
            default_id
        } else {
            name_to_mat[name as usize]
        }
    };

    let degenerate_emissive: u64 = obj
        .degenerate
        .iter()
        .filter(|(name, _)| mats[material_of(*name) as usize].emission.max_element() > 0.0)
        .map(|(_, n)| n)
        .sum();
    let degenerate = obj.degenerate_total();
    // Degenerate triangles were reported with their lines by the parser; add what only the
    // materials tell.
    if degenerate_emissive > 0 {
        warnings.push(Warning::new(
            WarningKind::DegenerateEmitter,
            path,
            None,
            format!(
                "{degenerate_emissive} emissive triangle{} of zero area dropped (zero-area emitters emit nothing)",
                if degenerate_emissive == 1 { "" } else { "s" },
            ),
        ));
    }
    if obj.huge_area > 0 {
        warnings.push(Warning::new(
            WarningKind::HugeTriangle,
            path,
            None,
            format!(
                "{} triangle(s) too large for their area to be represented in f32; light sampling on them fails",
                obj.huge_area
            ),
        ));
    }
    let ObjParse {
        mut mesh,
        lines_points,
        faces_skipped,
        first_problem,
        ..
    } = obj;
    mesh.material_ids
        .par_iter_mut()
        .for_each(|m| *m = material_of(*m));
    if let Some(i) = mesh
        .positions
        .par_iter()
        .position_first(|p| p.iter().any(|x| !x.is_finite()))
    {
        return Err(SceneError::Parse(ParseError {
            path: path.to_path_buf(),
            line: None,
            message: format!("vertex {} has a non-finite coordinate", i + 1),
        }));
    }
    if mesh.indices.is_empty() {
        let reason = if degenerate > 0 {
            format!("all {degenerate} triangles are degenerate (zero area)")
        } else if lines_points > 0 {
            format!("only lines and points ({lines_points}), no faces")
        } else if faces_skipped > 0 || first_problem.is_some() {
            let first = match &first_problem {
                Some((line, msg)) => format!("; first problem: line {line}: {msg}"),
                None => String::new(),
            };
            format!(
                "every face was skipped as bad ({faces_skipped} face{}){first}",
                if faces_skipped == 1 { "" } else { "s" }
            )
        } else {
            "the file has no faces".to_string()
        };
        return Err(SceneError::Empty {
            path: path.to_path_buf(),
            reason,
        });
    }
    finish_scene(path, mesh, mats, None, Vec::new(), warnings, opts)
}

/// The steps every scene format ends with, so that one rule holds for all: the camera (the
/// file's own, else one framing the bounds) with the sidecar's keys over it, the sky (the
/// caller's, else the sidecar's), the file's punctual lights, and the no-light warning.
pub(super) fn finish_scene(
    path: &Path,
    mesh: super::Mesh,
    materials: Vec<Material>,
    file_camera: Option<CameraDesc>,
    punctual_lights: Vec<super::PunctualLight>,
    warnings: Vec<Warning>,
    opts: &LoadOptions,
) -> Result<Scene, SceneError> {
    let mut camera = file_camera.unwrap_or_else(|| CameraDesc::framing(&mesh.bounds()));
    let mut sky = opts.sky.clone();
    if !opts.ignore_sidecar {
        let sidecar_path = Sidecar::path_for(path);
        if let Some(sc) = Sidecar::load(&sidecar_path)? {
            if let Some(c) = &sc.camera {
                if let Some(p) = c.position {
                    camera.position = Vec3::from(p);
                }
                if let Some(t) = c.target {
                    camera.target = Vec3::from(t);
                }
                if let Some(u) = c.up {
                    camera.up = Vec3::from(u);
                }
                if let Some(f) = c.fov {
                    camera.fov_y_deg = f;
                }
            }
            if sky.is_none() {
                sky =
                    Some(
                        sc.sky_spec(&sidecar_path)
                            .build()
                            .map_err(|source| SceneError::Sky {
                                sidecar: sidecar_path.clone(),
                                source,
                            })?,
                    );
            }
        }
    }
    let mut scene = Scene {
        mesh,
        materials,
        camera,
        sky: sky.unwrap_or_default(),
        punctual_lights,
        warnings,
    };
    scene.prepare_mips();
    if scene.sky.is_black() && scene.punctual_lights.is_empty() && !has_emitter(&scene) {
        scene.warnings.push(Warning::new(
            WarningKind::NoLight,
            path,
            None,
            "no light: no emissive triangle (non-zero emission and area) and a black sky (no environment, envmap or sun); the image will be black",
        ));
    }
    Ok(scene)
}
