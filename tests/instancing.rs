//! Instancing: a prototype placed by rotations, non-uniform scales and a mirror traces and
//! renders as the same triangles copied into scene space (the independent reference), on both
//! backends; every order gives the same bits; a glTF mesh several nodes use is stored once.

#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use clustray::backend::bvh::{BvhBackend, BvhMode};
use clustray::backend::embree::EmbreeMode;
use clustray::backend::{build, Backend, BackendChoice, BuildQuality, StreamKind};
use clustray::cluster::Order;
use clustray::ray::{Ray, RayHit, INVALID_ID};
use clustray::render::{render, Control, RenderSettings};
use clustray::scene::{load_scene, Instance, Instancing, LoadOptions, Mesh, Scene};
use common::gltf_write::{write, Bin, Form};
use glam::{Affine3A, Quat, Vec3};
use serde_json::json;

/// A closed box of 12 triangles, `[-1, 1]^3` in object space, outward winding, material `m`.
fn cube(mesh: &mut Mesh, m: u32) {
    let base = mesh.positions.len() as u32;
    for i in 0..8u32 {
        let c = |b: u32| if i & b == 0 { -1.0 } else { 1.0 };
        mesh.positions.push([c(1), c(2), c(4)]);
    }
    // Faces as corner quads (counter-clockwise seen from outside).
    for q in [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ] {
        mesh.indices.push([base + q[0], base + q[1], base + q[2]]);
        mesh.indices.push([base + q[0], base + q[2], base + q[3]]);
        mesh.material_ids.extend([m, m]);
    }
}

/// The Cornell box's room (millimetres) from a unit room: x, z in [-1, 1], y in [0, 2].
fn room() -> Affine3A {
    Affine3A::from_scale_rotation_translation(
        Vec3::splat(270.0),
        Quat::IDENTITY,
        Vec3::new(278.0, 0.0, 280.0),
    )
}

/// Placements of the cube inside the Cornell box.
fn placements() -> Vec<Affine3A> {
    let local = vec![
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(0.2),
            Quat::from_rotation_y(0.5),
            Vec3::new(-0.5, 0.2, 0.3),
        ),
        Affine3A::from_scale_rotation_translation(
            Vec3::new(0.15, 0.4, 0.1),
            Quat::from_euler(glam::EulerRot::XYZ, 0.3, 1.1, -0.2),
            Vec3::new(0.45, 0.4, -0.3),
        ),
        // A mirror: keeps the cube's outside out.
        Affine3A::from_scale_rotation_translation(
            Vec3::new(-0.25, 0.1, 0.25),
            Quat::from_rotation_z(0.2),
            Vec3::new(0.0, 0.5, -0.5),
        ),
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(0.12),
            Quat::from_rotation_x(0.8),
            Vec3::new(0.3, 1.2, 0.4),
        ),
    ];
    local.into_iter().map(|a| room() * a).collect()
}

/// The Cornell box with cubes instanced (`instanced`) or copied into scene space, and the
/// first triangle of the prototype.
fn cornell_with_cubes(instanced: bool) -> (Scene, u32) {
    let mut scene = common::cornell();
    // Glass: which side is inside matters (a mirroring placement must keep it).
    let m = scene.materials.len() as u32;
    let mut glass = clustray::scene::Material::default_grey();
    glass.kind = clustray::scene::MaterialKind::Dielectric;
    glass.ior = 1.5;
    glass.transmission = Vec3::ONE;
    scene.materials.push(glass);
    let world = scene.mesh.triangle_count() as u32;
    if instanced {
        cube(&mut scene.mesh, m);
        let total = scene.mesh.triangle_count() as u32;
        scene.mesh.instancing = Instancing {
            prototypes: std::iter::once(world..total).collect(),
            instances: placements()
                .into_iter()
                .map(|a| Instance::new(0, a).expect("invertible"))
                .collect(),
        };
        scene
            .mesh
            .instancing
            .check(scene.mesh.triangle_count())
            .expect("layout");
    } else {
        for a in placements() {
            let mut one = Mesh::default();
            cube(&mut one, m);
            let base = scene.mesh.positions.len() as u32;
            scene.mesh.positions.extend(
                one.positions
                    .iter()
                    .map(|p| a.transform_point3(Vec3::from(*p)).to_array()),
            );
            let mirrors = a.matrix3.determinant() < 0.0;
            scene.mesh.indices.extend(one.indices.iter().map(|t| {
                let t = t.map(|i| i + base);
                if mirrors {
                    [t[0], t[2], t[1]]
                } else {
                    t
                }
            }));
            scene.mesh.material_ids.extend(one.material_ids);
            // Copies have no vertex normals; the box's are kept for its own vertices.
            if let Some(n) = scene.mesh.normals.as_mut() {
                n.resize(scene.mesh.positions.len(), [0.0; 3]);
            }
            if let Some(t) = scene.mesh.uvs.as_mut() {
                t.resize(scene.mesh.positions.len(), [0.0; 2]);
            }
        }
    }
    if let Some(n) = scene.mesh.normals.as_mut() {
        n.resize(scene.mesh.positions.len(), [0.0; 3]);
    }
    if let Some(t) = scene.mesh.uvs.as_mut() {
        t.resize(scene.mesh.positions.len(), [0.0; 2]);
    }
    (scene, world)
}

/// Rays from around the room towards the cubes (a few thousand, fixed seed).
fn rays(n: usize) -> Vec<RayHit> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut f = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32
    };
    (0..n)
        .map(|i| {
            let org = room().transform_point3(Vec3::new(
                f() * 1.8 - 0.9,
                f() * 1.8 + 0.1,
                f() * 1.8 - 0.9,
            ));
            let target = placements()[i % 4].transform_point3(Vec3::new(
                f() * 2.4 - 1.2,
                f() * 2.4 - 1.2,
                f() * 2.4 - 1.2,
            ));
            RayHit {
                ray: Ray::new(org, target - org, 0.0, f32::INFINITY, i as u32),
                hit: clustray::ray::Hit::NONE,
            }
        })
        .collect()
}

fn backends(scene: &Scene) -> Vec<(String, Box<dyn Backend>)> {
    let mut v: Vec<(String, Box<dyn Backend>)> = Vec::new();
    // Every Embree mode the linked Embree has (the coherent stream is replaced on instanced
    // scenes: it did not return on them).
    let device = clustray::embree::Device::new().expect("device");
    for mode in EmbreeMode::ALL.into_iter().filter(|m| m.available()) {
        let e = clustray::backend::embree::EmbreeBackend::new(&device, &scene.mesh, mode)
            .expect("embree");
        v.push((format!("embree-{}", mode.as_str()), Box::new(e)));
    }
    for mode in [BvhMode::Cluster, BvhMode::Single] {
        v.push((
            format!("bvh-{}", mode.as_str()),
            Box::new(BvhBackend::new(&scene.mesh, mode)),
        ));
    }
    v
}

/// The triangle of the copied scene that instance hit `(inst, prim)` stands for.
fn copied_prim(world: u32, inst: u32, prim: u32) -> u32 {
    if inst == INVALID_ID {
        prim
    } else {
        world + inst * 12 + (prim - world)
    }
}

#[test]
fn instances_trace_as_their_copies_on_both_backends() {
    let (inst_scene, world) = cornell_with_cubes(true);
    let (copy_scene, _) = cornell_with_cubes(false);
    assert_eq!(inst_scene.mesh.triangle_count() as u32, world + 12);
    assert_eq!(inst_scene.mesh.placed_triangle_count(), (world + 48) as u64);
    // Bounds of the placed scene are those of the copies.
    let (bi, bc) = (inst_scene.mesh.bounds(), copy_scene.mesh.bounds());
    assert!(
        (bi.min - bc.min).abs().max_element() < 1e-5
            && (bi.max - bc.max).abs().max_element() < 1e-5
    );

    let reference = {
        let mut r = rays(4000);
        build(
            &copy_scene,
            BackendChoice::Embree(EmbreeMode::Auto),
            BuildQuality::High,
        )
        .expect("embree")
        .backend
        .intersect(&mut r, StreamKind::Unordered);
        r
    };
    let on_cubes = reference
        .iter()
        .filter(|r| r.hit.prim_id >= world && r.is_hit())
        .count();
    assert!(on_cubes > 1000, "only {on_cubes} rays hit a cube");
    for (name, be) in backends(&inst_scene) {
        for kind in [StreamKind::Cluster, StreamKind::Unordered] {
            let mut r = rays(4000);
            be.intersect(&mut r, kind);
            let mut differ = 0;
            for (a, b) in r.iter().zip(&reference) {
                assert_eq!(a.is_hit(), b.is_hit(), "{name} {kind:?} ray {}", a.ray.id);
                if !a.is_hit() {
                    continue;
                }
                let t_ok = (a.ray.tfar - b.ray.tfar).abs() <= 1e-4 * b.ray.tfar.max(1.0);
                assert!(
                    t_ok,
                    "{name} {kind:?} ray {}: t {} vs {}",
                    a.ray.id, a.ray.tfar, b.ray.tfar
                );
                if copied_prim(world, a.hit.inst_id, a.hit.prim_id) != b.hit.prim_id {
                    differ += 1; // an edge shared by two triangles, split by rounding
                    continue;
                }
                // The geometric normal is in scene space, along the copy's (either sign:
                // Embree's Ng follows the winding, the mirror's copy has its own).
                let cos = a.hit.ng().normalize().dot(b.hit.ng().normalize());
                assert!(
                    cos.abs() > 0.999,
                    "{name} {kind:?} ray {}: ng {} vs {}",
                    a.ray.id,
                    a.hit.ng(),
                    b.hit.ng()
                );
            }
            assert!(
                differ < 8,
                "{name} {kind:?}: {differ} rays hit another triangle"
            );

            let mut shadows: Vec<Ray> = rays(4000)
                .iter()
                .zip(&reference)
                .map(|(r, h)| Ray {
                    tfar: if h.is_hit() { h.ray.tfar * 0.999 } else { 1e4 },
                    ..r.ray
                })
                .collect();
            be.occluded(&mut shadows, kind);
            let blocked = shadows.iter().filter(|r| r.is_occluded()).count();
            // Stopped just short of the first hit: nothing blocks them, except rays that
            // graze an edge first.
            assert!(
                blocked < 20,
                "{name} {kind:?}: {blocked} shadow rays blocked short of their hit"
            );
            let mut through: Vec<Ray> = rays(4000)
                .iter()
                .zip(&reference)
                .map(|(r, h)| Ray {
                    tfar: if h.is_hit() { h.ray.tfar * 1.001 } else { 1e4 },
                    ..r.ray
                })
                .collect();
            be.occluded(&mut through, kind);
            for (s, h) in through.iter().zip(&reference) {
                if h.is_hit() {
                    assert!(
                        s.is_occluded(),
                        "{name} {kind:?} ray {} passes its hit",
                        s.id
                    );
                }
            }
        }
    }
}

fn settings(order: Order) -> RenderSettings {
    RenderSettings {
        width: 24,
        height: 24,
        spp: 4,
        max_depth: 4,
        order,
        ..Default::default()
    }
}

fn image(scene: &Scene, be: &dyn Backend, order: Order) -> Vec<Vec3> {
    render(scene, be, &settings(order), &mut Control::default())
        .expect("render")
        .0
        .beauty_mean()
}

#[test]
fn instanced_cubes_render_as_copies_and_every_order_gives_the_same_bits() {
    let (inst_scene, _) = cornell_with_cubes(true);
    let (copy_scene, _) = cornell_with_cubes(false);
    for choice in [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ] {
        let be = build(&inst_scene, choice, BuildQuality::High)
            .expect("backend")
            .backend;
        let base = image(&inst_scene, be.as_ref(), Order::Generation);
        for order in [Order::Clustered, Order::Random] {
            assert!(
                image(&inst_scene, be.as_ref(), order) == base,
                "{}: {order:?} differs from generation order",
                choice.name()
            );
        }
        let cb = build(&copy_scene, choice, BuildQuality::High)
            .expect("backend")
            .backend;
        let copy = image(&copy_scene, cb.as_ref(), Order::Generation);
        let mean = |v: &[Vec3]| v.iter().map(|c| c.element_sum()).sum::<f32>() / v.len() as f32;
        let (a, b) = (mean(&base), mean(&copy));
        assert!(
            a > 0.0 && (a - b).abs() <= 0.01 * b,
            "{}: instanced {a}, copied {b}",
            choice.name()
        );
        // Pixel by pixel: paths split only where rounding moves a hit across an edge (a glass
        // cube whose mirroring placement turned it inside out failed 24 of 576 pixels).
        let close = base
            .iter()
            .zip(&copy)
            .filter(|(p, q)| (**p - **q).abs().max_element() <= 0.02 * q.max_element().max(0.05))
            .count();
        assert!(
            close * 100 >= base.len() * 99,
            "{}: only {close} of {} pixels agree",
            choice.name(),
            base.len()
        );
    }
}

/// A quad (two triangles, grey, not emitting) used by `nodes`, and an emitting quad above.
fn quads_doc(dir: &std::path::Path, name: &str, shared: bool) -> std::path::PathBuf {
    let mut bin = Bin::default();
    let pos = bin.vec3(&[
        [-1.0, 0.0, -1.0],
        [1.0, 0.0, -1.0],
        [1.0, 0.0, 1.0],
        [-1.0, 0.0, 1.0],
    ]);
    let idx = bin.indices_u32(&[0, 2, 1, 0, 3, 2]);
    // The lamp faces down (-y), the quads up.
    let lamp_idx = bin.indices_u32(&[0, 1, 2, 0, 2, 3]);
    let lamp = bin.vec3(&[
        [-0.5, 3.0, -0.5],
        [0.5, 3.0, -0.5],
        [0.5, 3.0, 0.5],
        [-0.5, 3.0, 0.5],
    ]);
    let prim = json!({"attributes": {"POSITION": pos}, "indices": idx, "material": 0});
    let placed = [[-2.0, 0.0, 0.0], [0.0, 0.5, 0.0], [2.0, 1.0, 0.0]];
    let mut nodes: Vec<serde_json::Value> = placed
        .iter()
        .enumerate()
        .map(|(i, t)| json!({"mesh": if shared { 0 } else { i }, "translation": t, "rotation": [0.0, 0.19866933, 0.0, 0.98006658]}))
        .collect();
    let lamp_mesh = 3;
    nodes.push(json!({"mesh": lamp_mesh}));
    let mut meshes: Vec<serde_json::Value> = (0..3)
        .map(|_| json!({"primitives": [prim.clone()]}))
        .collect();
    meshes.push(
        json!({"primitives": [{"attributes": {"POSITION": lamp}, "indices": lamp_idx, "material": 1}]}),
    );
    let doc = json!({
        "scenes": [{"nodes": [0, 1, 2, 3]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [
            {"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.6, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}},
            {"name": "lamp", "emissiveFactor": [1.0, 1.0, 1.0], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 8.0}}}
        ],
        "extensionsUsed": ["KHR_materials_emissive_strength"],
    });
    let path = dir.join(name);
    write(&path, doc, bin, Form::External);
    path
}

#[test]
fn a_gltf_mesh_several_nodes_use_is_stored_once_and_renders_as_copies() {
    let dir = cli_support::tmpdir("instancing_gltf");
    let load = |p: &std::path::Path| {
        load_scene(p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
    };
    let shared = load(&quads_doc(&dir, "shared.gltf", true));
    let copied = load(&quads_doc(&dir, "copied.gltf", false));
    // Shared: the lamp (2) in scene space, the quad once (2), placed three times.
    assert_eq!(shared.mesh.triangle_count(), 4);
    assert_eq!(shared.mesh.world_triangles(), 2);
    assert_eq!(shared.mesh.instancing.instances.len(), 3);
    assert_eq!(shared.mesh.placed_triangle_count(), 8);
    assert_eq!(copied.mesh.triangle_count(), 8);
    assert!(copied.mesh.instancing.is_empty());
    assert_eq!(shared.emissive_triangles().len(), 2);
    let b = (shared.mesh.bounds(), copied.mesh.bounds());
    assert!(
        (b.0.min - b.1.min).abs().max_element() < 1e-5
            && (b.0.max - b.1.max).abs().max_element() < 1e-5
    );
    for choice in [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ] {
        let mut copied = copied.clone();
        copied.camera = shared.camera;
        let a = image(
            &shared,
            build(&shared, choice, BuildQuality::High)
                .expect("be")
                .backend
                .as_ref(),
            Order::Clustered,
        );
        let c = image(
            &copied,
            build(&copied, choice, BuildQuality::High)
                .expect("be")
                .backend
                .as_ref(),
            Order::Clustered,
        );
        let mean = |v: &[Vec3]| v.iter().map(|c| c.element_sum()).sum::<f32>() / v.len() as f32;
        let (ma, mc) = (mean(&a), mean(&c));
        assert!(
            ma > 0.0 && (ma - mc).abs() <= 0.01 * mc,
            "{}: shared {ma}, copied {mc}",
            choice.name()
        );
    }
}
