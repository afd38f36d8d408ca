//! glTF 2.0 loading: checked against the OBJ loader on the same geometry (written back as glTF
//! in each of the three forms), against closed-form transforms and cameras, and on bad files.

#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use cli_support::{clustray, tmpdir};
use clustray::backend::embree::EmbreeMode;
use clustray::cluster::Order;
use clustray::render::{render, Control, RenderSettings};
use clustray::scene::{
    load_obj, load_scene, LoadOptions, MaterialKind, Scene, SceneError, WarningKind,
};
use common::gltf_write::{write, write_scene, Bin, Form};
use glam::Vec3;
use serde_json::json;
use std::path::{Path, PathBuf};

fn load(path: &Path) -> Result<Scene, SceneError> {
    load_scene(path, &LoadOptions::default())
}

fn image_of(scene: &Scene) -> Vec<Vec3> {
    let be = common::embree(scene, EmbreeMode::Auto);
    let s = RenderSettings {
        width: 40,
        height: 40,
        spp: 4,
        max_depth: 4,
        order: Order::Clustered,
        ..Default::default()
    };
    render(scene, &be, &s, &mut Control::default())
        .expect("render")
        .0
        .beauty_mean()
}

/// The bundled OBJ scene `name` and the same written as glTF in `form`, loaded back, with the
/// OBJ's camera and sky (the glTF has neither).
fn obj_and_gltf(name: &str, form: Form) -> (Scene, Scene) {
    let obj = load_obj(
        &common::root().join(format!("scenes/{name}.obj")),
        &LoadOptions::default(),
    )
    .expect("bundled scene");
    let dir = tmpdir(&format!("gltf_{name}_{form:?}"));
    let ext = if form == Form::Glb { "glb" } else { "gltf" };
    let path = dir.join(format!("{name}.{ext}"));
    write_scene(&obj, &path, form);
    let mut g = load(&path).unwrap_or_else(|e| panic!("{e}"));
    g.camera = obj.camera;
    g.sky = obj.sky.clone();
    (obj, g)
}

#[test]
fn the_cornell_box_as_gltf_in_every_form_renders_the_objs_image_bit_for_bit() {
    for form in [Form::External, Form::DataUri, Form::Glb] {
        let (obj, g) = obj_and_gltf("cornell-box", form);
        assert_eq!(g.mesh.positions, obj.mesh.positions, "{form:?}");
        assert_eq!(g.mesh.indices, obj.mesh.indices, "{form:?}");
        assert_eq!(g.mesh.material_ids, obj.mesh.material_ids, "{form:?}");
        // (Both loaders end the list with their default grey.)
        let named = obj.materials.len() - 1;
        for (a, b) in g.materials.iter().zip(&obj.materials).take(named) {
            assert_eq!(a.kind, MaterialKind::MetallicRoughness);
            assert_eq!(
                (a.diffuse, a.emission),
                (b.diffuse, b.emission),
                "{}",
                b.name
            );
            assert_eq!((a.metallic, a.specular_weight), (0.0, 0.0));
        }
        assert!(
            image_of(&g) == image_of(&obj),
            "{form:?}: the images differ"
        );
    }
}

#[test]
fn the_textured_cornell_box_as_gltf_keeps_its_colour_map_and_cut_out() {
    let (obj, g) = obj_and_gltf("cornell-textured", Form::External);
    assert_eq!(g.mesh.indices, obj.mesh.indices);
    let checker = g
        .materials
        .iter()
        .find(|m| m.name == "checker")
        .expect("checker");
    assert!(checker.textures.diffuse.is_some());
    let leaf = g.materials.iter().find(|m| m.name == "leaf").expect("leaf");
    assert!(
        leaf.textures.alpha.is_some(),
        "alphaMode MASK makes a cut-out"
    );
    // glTF's v runs down the image: flipped on the way in, the OBJ's coordinates come back.
    let (a, b) = (g.mesh.uvs.as_ref().unwrap(), obj.mesh.uvs.as_ref().unwrap());
    for (p, q) in a.iter().zip(b) {
        assert!(
            (p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6,
            "{p:?} {q:?}"
        );
    }
    let (ig, io) = (image_of(&g), image_of(&obj));
    let worst = ig
        .iter()
        .zip(&io)
        .map(|(x, y)| (*x - *y).abs().max_element() / y.max_element().max(1e-3))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "largest relative pixel difference {worst}");
}

/// A document of one triangle in the z = 0 plane (normal +z) used by `nodes`, plus `extra`.
fn triangle_doc(
    dir: &Path,
    name: &str,
    nodes: serde_json::Value,
    extra: serde_json::Value,
) -> PathBuf {
    let mut bin = Bin::default();
    let pos = bin.vec3(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let mut doc = json!({
        "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": pos}, "material": 0}]}],
        "materials": [{"name": "lamp", "emissiveFactor": [1.0, 1.0, 1.0]}],
    });
    for (k, v) in extra.as_object().unwrap() {
        doc[k] = v.clone();
    }
    let path = dir.join(name);
    write(&path, doc, bin, Form::External);
    path
}

#[test]
fn node_transforms_compose_parent_first_as_in_the_closed_form() {
    let dir = tmpdir("gltf_nodes");
    // Parent: translate (10, 0, 0). Child: scale 2, then rotate 90 degrees about +y
    // (quaternion (0, sin 45, 0, cos 45)). Vertex (1, 0, 0): scaled (2, 0, 0), rotated
    // (0, 0, -2), translated (10, 0, -2). The same mesh under a second node with a matrix
    // (translate (0, 5, 0)) is a second copy.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let path = triangle_doc(
        &dir,
        "nodes.gltf",
        json!([
            {"translation": [10.0, 0.0, 0.0], "children": [1, 2]},
            {"mesh": 0, "scale": [2.0, 2.0, 2.0], "rotation": [0.0, h, 0.0, h]},
            {"mesh": 0, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,5,0,1]}
        ]),
        json!({}),
    );
    let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.mesh.triangle_count(),
        2,
        "an emitting mesh is copied per node"
    );
    let [a, b, c] = s.mesh.triangle(0);
    let close = |p: Vec3, q: Vec3| (p - q).length() < 1e-5;
    assert!(close(a, Vec3::new(10.0, 0.0, 0.0)), "{a}");
    assert!(close(b, Vec3::new(10.0, 0.0, -2.0)), "{b}");
    assert!(close(c, Vec3::new(10.0, 2.0, 0.0)), "{c}");
    let [a, b, _] = s.mesh.triangle(1);
    assert!(
        close(a, Vec3::new(10.0, 5.0, 0.0)) && close(b, Vec3::new(11.0, 5.0, 0.0)),
        "{a} {b}"
    );
}

#[test]
fn a_mirroring_transform_keeps_the_triangles_facing() {
    let dir = tmpdir("gltf_mirror");
    for (sx, name) in [(1.0f32, "plain.gltf"), (-1.0, "mirrored.gltf")] {
        let path = triangle_doc(
            &dir,
            name,
            json!([{"mesh": 0, "scale": [sx, 1.0, 1.0]}]),
            json!({}),
        );
        let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
        let [a, b, c] = s.mesh.triangle(0);
        // The front (counter-clockwise) side stays towards +z, mirrored or not.
        assert!(
            (b - a).cross(c - a).z > 0.0,
            "{name}: the triangle turned around"
        );
    }
}

#[test]
fn cameras_are_placed_by_their_nodes_and_picked_by_name_or_index() {
    let dir = tmpdir("gltf_cameras");
    let h = std::f32::consts::FRAC_1_SQRT_2;
    // "side" at (0, 1, 5) turned 90 degrees about +y looks along -x; "front" at the origin.
    let path = triangle_doc(
        &dir,
        "cams.gltf",
        json!([
            {"mesh": 0, "children": [1, 2]},
            {"camera": 0, "translation": [0.0, 1.0, 5.0], "rotation": [0.0, h, 0.0, h]},
            {"camera": 1, "translation": [0.0, 0.0, 3.0]}
        ]),
        json!({"cameras": [
            {"name": "side", "type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}},
            {"name": "front", "type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.1}}
        ]}),
    );
    let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
    let c = s.camera;
    assert!(
        (c.position - Vec3::new(0.0, 1.0, 5.0)).length() < 1e-5,
        "{:?}",
        c
    );
    let fwd = (c.target - c.position).normalize();
    assert!((fwd - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-5, "{fwd}");
    assert!((c.up - Vec3::Y).length() < 1e-5);
    assert!((c.fov_y_deg - 0.5f32.to_degrees()).abs() < 1e-4);
    for pick in ["front", "1"] {
        let opts = LoadOptions {
            camera: Some(pick.into()),
            ..LoadOptions::default()
        };
        let c = load_scene(&path, &opts).unwrap().camera;
        assert!(
            (c.position - Vec3::new(0.0, 0.0, 3.0)).length() < 1e-5,
            "{pick}"
        );
        assert!((c.fov_y_deg - 1.0f32.to_degrees()).abs() < 1e-4, "{pick}");
    }
    let opts = LoadOptions {
        camera: Some("top".into()),
        ..LoadOptions::default()
    };
    let e = load_scene(&path, &opts).unwrap_err().to_string();
    assert!(
        e.contains("no camera 'top'") && e.contains("camera 'side' (index 0)"),
        "{e}"
    );
    let e = load_obj(&common::root().join("scenes/cornell-box.obj"), &opts).unwrap_err();
    assert!(e.to_string().contains("has no cameras"), "{e}");
}

#[test]
fn strips_fans_short_indices_and_unindexed_primitives_give_the_same_quad() {
    let dir = tmpdir("gltf_modes");
    let quad = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let area = |s: &Scene| {
        (0..s.mesh.triangle_count())
            .map(|t| s.mesh.triangle_area(t))
            .sum::<f32>()
    };
    type Primitive<'a> = Box<dyn Fn(&mut Bin) -> serde_json::Value + 'a>;
    let cases: Vec<(&str, Primitive)> = vec![
        (
            "triangles_u16",
            Box::new(|b: &mut Bin| {
                let p = b.vec3(&quad);
                json!({"attributes": {"POSITION": p}, "indices": b.indices_u16(&[0, 1, 2, 0, 2, 3])})
            }),
        ),
        (
            "strip",
            Box::new(|b: &mut Bin| {
                let p = b.vec3(&quad);
                json!({"attributes": {"POSITION": p}, "indices": b.indices_u32(&[0, 1, 3, 2]), "mode": 5})
            }),
        ),
        (
            "fan",
            Box::new(|b: &mut Bin| {
                let p = b.vec3(&quad);
                json!({"attributes": {"POSITION": p}, "mode": 6})
            }),
        ),
        (
            "unindexed",
            Box::new(|b: &mut Bin| {
                let p = b.vec3(&[quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]]);
                json!({"attributes": {"POSITION": p}})
            }),
        ),
    ];
    for (name, prim) in cases {
        let mut bin = Bin::default();
        let p = prim(&mut bin);
        let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}], "meshes": [{"primitives": [p]}]});
        let path = dir.join(format!("{name}.gltf"));
        write(&path, doc, bin, Form::External);
        let s = load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.mesh.triangle_count(), 2, "{name}");
        assert!((area(&s) - 1.0).abs() < 1e-6, "{name}: area {}", area(&s));
        for t in 0..2 {
            let [a, b, c] = s.mesh.triangle(t);
            assert!(
                (b - a).cross(c - a).z > 0.0,
                "{name}: triangle {t} faces away"
            );
        }
        assert_eq!(s.materials.last().unwrap().kind, MaterialKind::Diffuse);
        assert!(
            s.warnings.iter().any(|w| w.kind == WarningKind::NoLight),
            "{name}"
        );
    }
}

#[test]
fn bad_files_are_errors_naming_the_file_and_what_is_wrong_where() {
    let dir = tmpdir("gltf_bad");
    let one = |name: &str, doc: serde_json::Value, prim: &dyn Fn(&mut Bin) -> serde_json::Value| {
        let mut bin = Bin::default();
        let p = prim(&mut bin);
        let mut doc = doc;
        doc["meshes"] = json!([{"name": "thing", "primitives": [p]}]);
        let path = dir.join(name);
        write(&path, doc, bin, Form::External);
        let e = match load(&path) {
            Ok(_) => String::new(),
            Err(e) => e.to_string(),
        };
        (path, e)
    };
    let tri = |b: &mut Bin| {
        let p = b.vec3(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        json!({"attributes": {"POSITION": p}})
    };
    let base = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}]});

    let mut doc = base.clone();
    doc["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    doc["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    let (p, e) = one("draco.gltf", doc, &tri);
    assert!(e.starts_with(&p.display().to_string()), "{e}");
    assert!(
        e.contains("requires extension KHR_draco_mesh_compression"),
        "{e}"
    );

    let (_, e) = one("lines.gltf", base.clone(), &|b: &mut Bin| {
        let p = b.vec3(&[[0.0; 3], [1.0, 0.0, 0.0]]);
        json!({"attributes": {"POSITION": p}, "mode": 1})
    });
    assert!(
        e.contains("mesh 'thing' (index 0), primitive 0") && e.contains("Lines"),
        "{e}"
    );

    let (_, e) = one("range.gltf", base.clone(), &|b: &mut Bin| {
        let p = b.vec3(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        json!({"attributes": {"POSITION": p}, "indices": b.indices_u32(&[0, 1, 7])})
    });
    assert!(
        e.contains("primitive 0: index 7 out of range (3 vertices)"),
        "{e}"
    );

    let bad_json = dir.join("broken.gltf");
    std::fs::write(
        &bad_json,
        "{\"asset\": {\"version\": \"2.0\"},\n \"nodes\": [}",
    )
    .unwrap();
    let e = load(&bad_json).unwrap_err().to_string();
    assert!(
        e.starts_with(&bad_json.display().to_string()) && e.contains("line 2"),
        "{e}"
    );

    let (p, e) = one("nobin.gltf", base.clone(), &tri);
    assert_eq!(e, "", "a good file");
    std::fs::remove_file(p.with_extension("bin")).unwrap();
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("cannot read its buffers"), "{e}");

    let (_, e) = one(
        "empty_scene.gltf",
        json!({"scenes": [{"nodes": []}], "nodes": [{"mesh": 0}]}),
        &tri,
    );
    assert!(e.contains("no triangles"), "{e}");
}

#[test]
fn the_command_line_renders_a_gltf_through_its_camera_and_refuses_one_an_obj_lacks() {
    let dir = tmpdir("gltf_cli");
    let (obj, _) = obj_and_gltf("cornell-box", Form::Glb);
    let path = dir.join("box.glb");
    write_scene(&obj, &path, Form::Glb);
    let png = dir.join("box.png");
    let out = clustray(&[
        "render",
        path.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1",
        "--quiet",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(png.is_file());
    let out = clustray(&[
        "render",
        &cli_support::cornell(),
        "--camera",
        "main",
        "--out",
        dir.join("x.png").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("camera 'main' asked for, but an OBJ file has no cameras"),
        "{err}"
    );
    assert!(!dir.join("x.png").exists());
}

#[test]
fn an_mtl_with_pbr_statements_renders_as_the_same_gltf_bit_for_bit() {
    // The Cornell box with metallic-roughness walls (MTL's PBR extension): white plastic of
    // roughness 0.35 and index 1.6, a red metal of roughness 0.5.
    let dir = tmpdir("gltf_mtl_pbr");
    let root = common::root();
    std::fs::copy(root.join("scenes/cornell-box.obj"), dir.join("box.obj")).unwrap();
    let mtl = std::fs::read_to_string(root.join("scenes/cornell-box.mtl"))
        .unwrap()
        .replace("newmtl white\n", "newmtl white\nPr 0.35\nNi 1.6\n")
        .replace("newmtl red\n", "newmtl red\nPm 1\nPr 0.5\n");
    std::fs::write(dir.join("cornell-box.mtl"), mtl).unwrap();
    let mut obj = load_obj(&dir.join("box.obj"), &LoadOptions::default()).unwrap();
    obj.camera = common::cornell().camera;
    let white = obj.materials.iter().find(|m| m.name == "white").unwrap();
    assert_eq!(white.kind, MaterialKind::MetallicRoughness);
    assert_eq!(
        (white.metallic, white.roughness, white.ior),
        (0.0, 0.35, 1.6)
    );
    let red = obj.materials.iter().find(|m| m.name == "red").unwrap();
    assert_eq!(
        (red.kind, red.metallic, red.roughness),
        (MaterialKind::MetallicRoughness, 1.0, 0.5)
    );
    let path = dir.join("box.gltf");
    write_scene(&obj, &path, Form::External);
    let mut g = load(&path).unwrap_or_else(|e| panic!("{e}"));
    g.camera = obj.camera;
    let (ig, io) = (image_of(&g), image_of(&obj));
    assert!(ig == io, "the images differ");
    // And the glossy walls do change the picture (the test can fail).
    assert!(io != image_of(&common::cornell()));
}

/// A 20 x 20 plane at z = 0 (Lambertian, albedo 0.5: metallic 0, specular factor 0), a camera
/// at (0, 0, 3) looking down, and `light` (a KHR_lights_punctual light) on a node placed by
/// `node`.
fn lit_plane(dir: &Path, name: &str, light: serde_json::Value, node: serde_json::Value) -> PathBuf {
    let mut bin = Bin::default();
    let pos = bin.vec3(&[
        [-10.0, -10.0, 0.0],
        [10.0, -10.0, 0.0],
        [10.0, 10.0, 0.0],
        [-10.0, 10.0, 0.0],
    ]);
    let idx = bin.indices_u32(&[0, 1, 2, 0, 2, 3]);
    let mut light_node = node;
    light_node["extensions"] = json!({"KHR_lights_punctual": {"light": 0}});
    let doc = json!({
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_specular"],
        "extensions": {"KHR_lights_punctual": {"lights": [light]}},
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"mesh": 0},
            {"camera": 0, "translation": [0.0, 0.0, 3.0]},
            light_node
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx, "material": 0}]}],
        "materials": [{
            "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0},
            "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}
        }],
    });
    let path = dir.join(name);
    write(&path, doc, bin, Form::External);
    path
}

/// The plane point each pixel centre of a `n` x `n` image from `scene`'s camera sees.
fn plane_points(scene: &Scene, n: u32) -> Vec<Vec3> {
    let c = scene.camera;
    let half = (c.fov_y_deg.to_radians() * 0.5).tan();
    let mut out = Vec::new();
    for y in 0..n {
        for x in 0..n {
            // Camera at height 3 looking down -z with +y up: image x along +x, rows down -y.
            let sx = ((x as f32 + 0.5) / n as f32 * 2.0 - 1.0) * half;
            let sy = (1.0 - (y as f32 + 0.5) / n as f32 * 2.0) * half;
            out.push(Vec3::new(sx * 3.0, sy * 3.0, 0.0));
        }
    }
    out
}

#[test]
fn punctual_lights_light_a_plane_as_the_inverse_square_law_says() {
    use clustray::render::Layer;
    use clustray::scene::PunctualKind;
    let dir = tmpdir("gltf_punctual");
    let lpw = clustray::scene::gltf::LUMENS_PER_WATT;
    // Point: 2 W/sr (as 2 x 683 cd) at height 1. Spot: the same, cone 20-30 degrees, pointing
    // down. Directional: 3 W/m^2 (as lux) from 45 degrees (node turned about +x).
    let cases = [
        (
            "point.gltf",
            json!({"type": "point", "intensity": 2.0 * lpw}),
            json!({"translation": [0.0, 0.0, 1.0]}),
        ),
        (
            "spot.gltf",
            json!({"type": "spot", "intensity": 2.0 * lpw, "spot": {"innerConeAngle": 20f32.to_radians(), "outerConeAngle": 30f32.to_radians()}}),
            json!({"translation": [0.0, 0.0, 1.0]}),
        ),
        (
            "sun.gltf",
            json!({"type": "directional", "intensity": 3.0 * lpw}),
            json!({"rotation": [(std::f32::consts::PI / 8.0).sin(), 0.0, 0.0, (std::f32::consts::PI / 8.0).cos()]}),
        ),
    ];
    let n = 24u32;
    for (name, light, node) in cases {
        let s = load(&lit_plane(&dir, name, light, node)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.punctual_lights.len(), 1, "{name}");
        let l = s.punctual_lights[0];
        assert!(
            (l.intensity - Vec3::splat(if name == "sun.gltf" { 3.0 } else { 2.0 }))
                .abs()
                .max_element()
                < 1e-5
        );
        let be = common::embree(&s, EmbreeMode::Auto);
        let settings = RenderSettings {
            width: n,
            height: n,
            spp: 64,
            max_depth: 3,
            order: Order::Clustered,
            ..Default::default()
        };
        let film = render(&s, &be, &settings, &mut Control::default())
            .unwrap()
            .0;
        let direct = film.layer_mean(Layer::Direct);
        let beauty = film.beauty_mean();
        let mut checked = 0;
        for (i, p) in plane_points(&s, n).into_iter().enumerate() {
            // Irradiance E at p, then L = albedo / pi * E.
            let e = match l.kind {
                PunctualKind::Directional { towards } => 3.0 * towards.z.max(0.0),
                PunctualKind::Point { position } | PunctualKind::Spot { position, .. } => {
                    let d = position - p;
                    let i_dir = l.intensity_towards(-d.normalize()).x;
                    i_dir * d.z / d.length().powi(3)
                }
            };
            let want = 0.5 / std::f32::consts::PI * e;
            let got = direct[i].x;
            // Pixel jitter moves the point within its pixel (up to 5% change across one where
            // the light falls off fastest; the mean of 64 jittered samples is within 2%); the
            // spot's edge, where the fall-off is steep, is left out.
            let r = (p.x * p.x + p.y * p.y).sqrt();
            let on_edge = name == "spot.gltf"
                && (r > 20f32.to_radians().tan() * 0.95 && r < 30f32.to_radians().tan() * 1.05);
            if on_edge {
                continue;
            }
            checked += 1;
            assert!(
                (got - want).abs() <= 0.02 * want + 1e-4,
                "{name} pixel {i} at {p}: {got} vs {want}"
            );
            // Only the plane: all light is direct.
            assert!((beauty[i] - direct[i]).abs().max_element() < 1e-6);
        }
        assert!(checked > 300, "{name}: {checked} pixels checked");
    }
}

#[test]
fn a_metallic_roughness_texture_sets_roughness_and_metalness_per_texel() {
    let dir = tmpdir("gltf_mr_texture");
    // 2x1: left texel green 255 (rough), blue 0 (dielectric); right green 0, blue 255 (metal).
    let mut img = image::RgbaImage::new(2, 1);
    img.put_pixel(0, 0, image::Rgba([0, 255, 0, 255]));
    img.put_pixel(1, 0, image::Rgba([0, 0, 255, 255]));
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    let mut bin = Bin::default();
    let pos = bin.vec3(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let uv = bin.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    // The PNG embedded in the binary buffer: a buffer view, not a file.
    let png = png.into_inner();
    let view = bin.views.len();
    while !bin.bytes.len().is_multiple_of(4) {
        bin.bytes.push(0);
    }
    bin.views
        .push(json!({"buffer": 0, "byteOffset": bin.bytes.len(), "byteLength": png.len()}));
    bin.bytes.extend_from_slice(&png);
    let doc = json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": uv}, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {
            "metallicFactor": 0.5, "roughnessFactor": 0.8,
            "metallicRoughnessTexture": {"index": 0}
        }}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 33071, "wrapT": 33071}],
        "images": [{"bufferView": view, "mimeType": "image/png"}],
    });
    let path = dir.join("mr.glb");
    write(&path, doc, bin, Form::Glb);
    let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
    let m = &s.materials[0];
    assert!(m.textures.metallic_roughness.is_some() && m.has_color_textures());
    // Texel centres (u 0.25 and 0.75): no blending between the two.
    let rough = m.at_uv(glam::Vec2::new(0.25, 0.5), 0.0);
    assert!(
        (rough.roughness - 0.8).abs() < 1e-6 && rough.metallic.abs() < 1e-6,
        "{rough:?}"
    );
    let metal = m.at_uv(glam::Vec2::new(0.75, 0.5), 0.0);
    assert!(
        metal.roughness.abs() < 1e-6 && (metal.metallic - 0.5).abs() < 1e-6,
        "{metal:?}"
    );
    // The embedded image can be sent to another process as it was read (MPI broadcast).
    let t = &m.textures.metallic_roughness.as_ref().unwrap().texture;
    assert_eq!(t.encoded().unwrap(), png);
}
