//! Wavefront OBJ + MTL loading with tobj, merged into one [`Mesh`].
//!
//! Errors name the file, and the line where it can be found: tobj reports only the kind of
//! error, so on failure the file is re-read to find the first line of that kind that does not
//! parse.

use super::{CameraDesc, Material, Mesh, Scene, Sidecar, SidecarError};
use glam::Vec3;
use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Options for [`load_obj`].
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Do not read the `.toml` sidecar next to the OBJ.
    pub ignore_sidecar: bool,
}

/// Why a scene could not be loaded.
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
    #[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The OBJ holds no triangle.
    #[error("{path}: no triangles (the file has no usable faces)")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The sidecar is malformed.
    #[error(transparent)]
    Sidecar(#[from] SidecarError),
}

/// Loads an OBJ (and its MTL and optional sidecar) into a [`Scene`].
pub fn load_obj(path: &Path, opts: &LoadOptions) -> Result<Scene, SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mtl_warnings: std::cell::RefCell<Vec<String>> = Default::default();
    let tobj_opts = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mtl_loader = |mtl: &Path| {
        let mtl_path = dir.join(mtl);
        match std::fs::File::open(&mtl_path) {
            Ok(f) => {
                let res = tobj::load_mtl_buf(&mut BufReader::new(f));
                if let Err(e) = &res {
                    mtl_warnings.borrow_mut().push(format!(
                        "{}: {e}; faces using its materials are default grey",
                        mtl_path.display()
                    ));
                }
                res
            }
            Err(e) => {
                mtl_warnings.borrow_mut().push(format!(
                    "{}: cannot read material library ({e}); using default grey",
                    mtl_path.display()
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let (models, materials) =
        tobj::load_obj_buf(&mut &bytes[..], &tobj_opts, mtl_loader).map_err(|e| {
            SceneError::Parse {
                path: path.to_path_buf(),
                line: locate_error(&bytes, e),
                message: e.to_string(),
            }
        })?;
    let tmats = materials.unwrap_or_default();
    let mut warnings = mtl_warnings.into_inner();

    let mut mats: Vec<Material> = tmats
        .iter()
        .map(|m| convert_material(m, &mut warnings))
        .collect();
    let default_id = mats.len() as u32;
    mats.push(Material::default_grey());

    let mut mesh = Mesh::default();
    let any_normals = models.iter().any(|m| !m.mesh.normals.is_empty());
    let mut normals: Vec<[f32; 3]> = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let nverts = m.positions.len() / 3;
        mesh.positions
            .extend(m.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
        if any_normals {
            if m.normals.len() == m.positions.len() {
                normals.extend(m.normals.chunks_exact(3).map(|n| [n[0], n[1], n[2]]));
            } else {
                // No normals for this model: zero normals make shading fall back to the
                // geometric normal.
                normals.extend(std::iter::repeat_n([0.0; 3], nverts));
            }
        }
        let mat = match m.material_id {
            Some(id) if id < tmats.len() => id as u32,
            _ => default_id,
        };
        for tri in m.indices.chunks_exact(3) {
            if tri.iter().any(|&i| i as usize >= nverts) {
                return Err(SceneError::Parse {
                    path: path.to_path_buf(),
                    line: None,
                    message: format!("face index out of range in object '{}'", model.name),
                });
            }
            mesh.indices
                .push([tri[0] + base, tri[1] + base, tri[2] + base]);
            mesh.material_ids.push(mat);
        }
    }
    if any_normals {
        mesh.normals = Some(normals);
    }
    if let Some(i) = mesh
        .positions
        .iter()
        .position(|p| p.iter().any(|x| !x.is_finite()))
    {
        return Err(SceneError::Parse {
            path: path.to_path_buf(),
            line: nth_line_starting(&bytes, "v ", i),
            message: format!("vertex {} has a non-finite coordinate", i + 1),
        });
    }
    if mesh.indices.is_empty() {
        return Err(SceneError::Empty {
            path: path.to_path_buf(),
        });
    }

    let bounds = mesh.bounds();
    let mut camera = CameraDesc::framing(&bounds);
    let mut environment = Vec3::ZERO;
    if !opts.ignore_sidecar {
        if let Some(sc) = Sidecar::load(&Sidecar::path_for(path))? {
            if let Some(c) = sc.camera {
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
            if let Some(e) = sc.environment {
                environment = Vec3::from(e);
            }
        }
    }
    Ok(Scene {
        mesh,
        materials: mats,
        camera,
        environment,
        warnings,
    })
}

fn parse_vec3(s: &str) -> Option<Vec3> {
    let v: Vec<f32> = s
        .split_whitespace()
        .map(str::parse::<f32>)
        .collect::<Result<_, _>>()
        .ok()?;
    match v.as_slice() {
        [x, y, z] => Some(Vec3::new(*x, *y, *z)),
        [x] => Some(Vec3::splat(*x)),
        _ => None,
    }
}

fn convert_material(m: &tobj::Material, warnings: &mut Vec<String>) -> Material {
    let v3 = |a: Option<[f32; 3]>| a.map(Vec3::from);
    let mut unsupported: BTreeSet<&str> = BTreeSet::new();
    if m.diffuse_texture.is_some() {
        unsupported.insert("map_Kd");
    }
    if m.ambient_texture.is_some() {
        unsupported.insert("map_Ka");
    }
    if m.specular_texture.is_some() {
        unsupported.insert("map_Ks");
    }
    if m.normal_texture.is_some() {
        unsupported.insert("norm/bump");
    }
    if m.shininess_texture.is_some() {
        unsupported.insert("map_Ns");
    }
    if m.dissolve_texture.is_some() {
        unsupported.insert("map_d");
    }
    let mut tf = None;
    let mut ke = v3(m.emissive);
    for (k, v) in &m.unknown_param {
        match k.as_str() {
            "Tf" => tf = parse_vec3(v),
            "Ke" if ke.is_none() => ke = parse_vec3(v),
            "Tr" => {}
            _ => {
                unsupported.insert(k.as_str());
            }
        }
    }
    if !unsupported.is_empty() {
        warnings.push(format!(
            "material '{}': unsupported MTL statements ignored: {}",
            m.name,
            unsupported.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    let dissolve = m
        .dissolve
        .or_else(|| {
            m.unknown_param
                .get("Tr")
                .and_then(|t| t.trim().parse::<f32>().ok())
                .map(|t| 1.0 - t)
        })
        .unwrap_or(1.0);
    Material::from_mtl(
        &m.name,
        v3(m.diffuse).unwrap_or(Vec3::splat(0.5)),
        v3(m.specular).unwrap_or(Vec3::ZERO),
        m.shininess.unwrap_or(1.0),
        ke.unwrap_or(Vec3::ZERO),
        m.optical_density.unwrap_or(1.5),
        dissolve,
        m.illumination_model,
        tf,
    )
}

/// 1-based line number of the `n`-th (0-based) line that starts with `prefix`.
fn nth_line_starting(bytes: &[u8], prefix: &str, n: usize) -> Option<usize> {
    String::from_utf8_lossy(bytes)
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with(prefix))
        .nth(n)
        .map(|(i, _)| i + 1)
}

/// Finds the first line that explains a tobj error, by re-checking lines of the failing kind.
fn locate_error(bytes: &[u8], err: tobj::LoadError) -> Option<usize> {
    use tobj::LoadError as E;
    let text = String::from_utf8_lossy(bytes);
    let nums_ok = |rest: &str, min: usize, max: usize| {
        let parts: Vec<&str> = rest.split_whitespace().collect();
        parts.len() >= min && parts.len() <= max && parts.iter().all(|p| p.parse::<f32>().is_ok())
    };
    let mut nverts = 0i64;
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        let (head, rest) = l.split_once(char::is_whitespace).unwrap_or((l, ""));
        let bad = match (err, head) {
            (E::PositionParseError, "v") => !nums_ok(rest, 3, 7),
            (E::NormalParseError, "vn") => !nums_ok(rest, 3, 3),
            (E::TexcoordParseError, "vt") => !nums_ok(rest, 1, 3),
            (E::FaceParseError | E::InvalidPolygon | E::FaceVertexOutOfBounds, "f") => {
                let idx: Vec<Option<i64>> = rest
                    .split_whitespace()
                    .map(|c| c.split('/').next().and_then(|s| s.parse::<i64>().ok()))
                    .collect();
                idx.len() < 3
                    || idx.iter().any(|v| match v {
                        None | Some(0) => true,
                        Some(k) if *k > 0 => *k > nverts,
                        Some(k) => -*k > nverts,
                    })
            }
            _ => false,
        };
        if head == "v" {
            nverts += 1;
        }
        if bad {
            return Some(i + 1);
        }
    }
    None
}
