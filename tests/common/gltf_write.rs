//! A small glTF 2.0 writer for the tests: a [`Scene`] loaded from OBJ written back as glTF, so
//! that the glTF loader can be checked against the OBJ loader on the same geometry, and
//! hand-made documents for the cases OBJ cannot say (node hierarchies, cameras, modes).

use clustray::scene::Scene;
use serde_json::{json, Value};
use std::path::Path;

/// How the binary data travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// `NAME.gltf` beside `NAME.bin`.
    External,
    /// One `.gltf` with the buffer as a base64 data URI.
    DataUri,
    /// One binary `.glb`.
    Glb,
}

/// Standard base64 with padding (the tests' data URIs).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= c.len() {
                s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Binary data of a document being written, with its buffer views and accessors.
#[derive(Default)]
pub struct Bin {
    /// The bytes.
    pub bytes: Vec<u8>,
    /// `bufferViews`.
    pub views: Vec<Value>,
    /// `accessors`.
    pub accessors: Vec<Value>,
}

impl Bin {
    /// Appends `data` (4-byte aligned) as a view and an accessor; returns the accessor index.
    pub fn accessor(
        &mut self,
        data: &[u8],
        component: u32,
        ty: &str,
        count: usize,
        minmax: Option<(Vec<f32>, Vec<f32>)>,
    ) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        self.views
            .push(json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()}));
        self.bytes.extend_from_slice(data);
        let mut a = json!({"bufferView": self.views.len() - 1, "componentType": component, "type": ty, "count": count});
        if let Some((min, max)) = minmax {
            a["min"] = json!(min);
            a["max"] = json!(max);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Float VEC3s (with min and max, as glTF requires for POSITION).
    pub fn vec3(&mut self, v: &[[f32; 3]]) -> usize {
        let mut min = vec![f32::INFINITY; 3];
        let mut max = vec![f32::NEG_INFINITY; 3];
        let mut b = Vec::new();
        for p in v {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
                b.extend_from_slice(&p[k].to_le_bytes());
            }
        }
        self.accessor(&b, 5126, "VEC3", v.len(), Some((min, max)))
    }

    /// Float VEC2s.
    pub fn vec2(&mut self, v: &[[f32; 2]]) -> usize {
        let b: Vec<u8> = v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        self.accessor(&b, 5126, "VEC2", v.len(), None)
    }

    /// Unsigned 32-bit indices.
    pub fn indices_u32(&mut self, v: &[u32]) -> usize {
        let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.accessor(&b, 5125, "SCALAR", v.len(), None)
    }

    /// Unsigned 16-bit indices.
    pub fn indices_u16(&mut self, v: &[u16]) -> usize {
        let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.accessor(&b, 5123, "SCALAR", v.len(), None)
    }
}

/// Writes `doc` (without `buffers`, `bufferViews`, `accessors`) with `bin`'s data to `path` in
/// `form` (`path`'s extension should be `.glb` for [`Form::Glb`]).
pub fn write(path: &Path, mut doc: Value, bin: Bin, form: Form) {
    doc["asset"] = json!({"version": "2.0", "generator": "clustray tests"});
    doc["bufferViews"] = json!(bin.views);
    doc["accessors"] = json!(bin.accessors);
    let mut bytes = bin.bytes;
    while !bytes.len().is_multiple_of(4) {
        bytes.push(0);
    }
    match form {
        Form::External => {
            let bin_name = path.with_extension("bin");
            std::fs::write(&bin_name, &bytes).unwrap();
            doc["buffers"] = json!([{"byteLength": bytes.len(), "uri": bin_name.file_name().unwrap().to_str().unwrap()}]);
            std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
        }
        Form::DataUri => {
            doc["buffers"] = json!([{"byteLength": bytes.len(), "uri": format!("data:application/octet-stream;base64,{}", base64(&bytes))}]);
            std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
        }
        Form::Glb => {
            doc["buffers"] = json!([{"byteLength": bytes.len()}]);
            let mut js = serde_json::to_vec(&doc).unwrap();
            while !js.len().is_multiple_of(4) {
                js.push(b' ');
            }
            let total = 12 + 8 + js.len() + 8 + bytes.len();
            let mut out = Vec::with_capacity(total);
            out.extend_from_slice(b"glTF");
            out.extend_from_slice(&2u32.to_le_bytes());
            out.extend_from_slice(&(total as u32).to_le_bytes());
            out.extend_from_slice(&(js.len() as u32).to_le_bytes());
            out.extend_from_slice(b"JSON");
            out.extend_from_slice(&js);
            out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(&bytes);
            std::fs::write(path, out).unwrap();
        }
    }
}

/// `scene` (as the OBJ loader made it: Lambertian or metallic-roughness (MTL `Pr`, `Pm`),
/// emissive, colour and alpha maps) as a glTF
/// document at `path`: one mesh, one primitive per run of triangles of one material (so the
/// loader's triangle order is the OBJ's), texture coordinates flipped to glTF's v-down, each
/// texture file copied beside the document. Lambertian materials are metallic 0 with
/// `KHR_materials_specular`'s factor 0 (glTF's only exact Lambert). Emission is written as a
/// factor times
/// `KHR_materials_emissive_strength` 32 (a power of two: the product is exact).
pub fn write_scene(scene: &Scene, path: &Path, form: Form) {
    let dir = path.parent().unwrap();
    let m = &scene.mesh;
    let mut bin = Bin::default();
    let pos = bin.vec3(&m.positions);
    let uv = m.uvs.as_ref().map(|uvs| {
        let flipped: Vec<[f32; 2]> = uvs.iter().map(|[u, v]| [*u, 1.0 - v]).collect();
        bin.vec2(&flipped)
    });
    let nrm = m.normals.as_ref().map(|n| bin.vec3(n));
    let mut prims = Vec::new();
    let mut t = 0;
    while t < m.triangle_count() {
        let mat = m.material_ids[t];
        let mut idx = Vec::new();
        while t < m.triangle_count() && m.material_ids[t] == mat {
            idx.extend_from_slice(&m.indices[t]);
            t += 1;
        }
        let mut attributes = json!({"POSITION": pos});
        if let Some(uv) = uv {
            attributes["TEXCOORD_0"] = json!(uv);
        }
        if let Some(n) = nrm {
            attributes["NORMAL"] = json!(n);
        }
        prims.push(
            json!({"attributes": attributes, "indices": bin.indices_u32(&idx), "material": mat}),
        );
    }
    let mut images = Vec::new();
    let mut materials = Vec::new();
    for (i, mat) in scene.materials.iter().enumerate() {
        let mut pbr = json!({"metallicFactor": 0.0, "roughnessFactor": 1.0});
        let d = mat.diffuse;
        pbr["baseColorFactor"] = json!([d.x, d.y, d.z, 1.0]);
        let mut out = json!({"name": mat.name});
        let tex = &mat.textures;
        if let Some(map) = &tex.diffuse {
            let file = map.texture.path();
            let name = format!("tex{i}_{}", file.file_name().unwrap().to_str().unwrap());
            std::fs::copy(file, dir.join(&name)).unwrap();
            images.push(json!({"uri": name}));
            pbr["baseColorTexture"] = json!({"index": images.len() - 1});
            pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, 1.0]);
        } else if let Some(map) = &tex.alpha {
            // Colour Kd from the factor; alpha from a white image with the map's alpha.
            let t = &map.texture;
            let mut img = image::RgbaImage::new(t.width(), t.height());
            for (x, y, p) in img.enumerate_pixels_mut() {
                let a = t
                    .texel(x, y, clustray::scene::texture::ColorSpace::Linear)
                    .w;
                *p = image::Rgba([255, 255, 255, (a * 255.0).round() as u8]);
            }
            let name = format!("alpha{i}.png");
            img.save(dir.join(&name)).unwrap();
            images.push(json!({"uri": name}));
            pbr["baseColorTexture"] = json!({"index": images.len() - 1});
            out["alphaMode"] = json!("MASK");
        }
        if mat.kind == clustray::scene::MaterialKind::MetallicRoughness {
            pbr["metallicFactor"] = json!(mat.metallic);
            pbr["roughnessFactor"] = json!(mat.roughness);
            out["extensions"] = json!({
                "KHR_materials_specular": {"specularFactor": mat.specular_weight},
                "KHR_materials_ior": {"ior": mat.ior},
            });
        } else {
            // Lambertian: no specular reflection on the dielectric (KHR_materials_specular 0).
            out["extensions"] = json!({"KHR_materials_specular": {"specularFactor": 0.0}});
        }
        out["pbrMetallicRoughness"] = pbr;
        let e = mat.emission;
        if e.max_element() > 0.0 {
            out["emissiveFactor"] = json!([e.x / 32.0, e.y / 32.0, e.z / 32.0]);
            out["extensions"]["KHR_materials_emissive_strength"] =
                json!({"emissiveStrength": 32.0});
        }
        materials.push(out);
    }
    // The OBJ loader's default grey is the last material: the glTF loader adds its own.
    materials.pop();
    let textures: Vec<Value> = (0..images.len()).map(|i| json!({"source": i})).collect();
    let doc = json!({
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_specular", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "root"}],
        "meshes": [{"name": "scene", "primitives": prims}],
        "materials": materials,
        "images": images,
        "textures": textures,
    });
    write(path, doc, bin, form);
}
