//! Renders checked against closed forms and against the path classification:
//! a white furnace, and mirror / glass spheres in the Cornell box.

mod common;

use clustray::backend::embree::EmbreeMode;
use clustray::cluster::Order;
use clustray::render::{render, Control, Film, Layer, RenderSettings};
use clustray::scene::{CameraDesc, Material, MaterialKind, Mesh, Scene};
use glam::Vec3;

/// An icosphere of `subdiv` subdivisions; `inward` chooses the winding normal's side.
fn icosphere(
    center: Vec3,
    radius: f32,
    subdiv: u32,
    inward: bool,
) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let (v, mut f) = clustray::scene::generate::icosphere(subdiv);
    // The base winding faces outward; flip for inward.
    let [a, b, c] = f[0].map(|i| v[i as usize]);
    assert!(
        (b - a).cross(c - a).dot(a) > 0.0,
        "icosphere winding changed"
    );
    if inward {
        for tri in &mut f {
            tri.swap(1, 2);
        }
    }
    (
        v.iter()
            .map(|p| (center + *p * radius).to_array())
            .collect(),
        f,
    )
}

/// The film of `scene` rendered with `settings` on Embree.
fn render_embree(scene: &Scene, settings: &RenderSettings) -> Film {
    let be = common::embree(scene, EmbreeMode::Auto);
    render(scene, &be, settings, &mut Control::default())
        .unwrap()
        .0
}

fn append(mesh: &mut Mesh, (v, f): (Vec<[f32; 3]>, Vec<[u32; 3]>), material: u32) {
    let base = mesh.positions.len() as u32;
    mesh.positions.extend(v);
    for t in f {
        mesh.indices.push([t[0] + base, t[1] + base, t[2] + base]);
        mesh.material_ids.push(material);
    }
}

#[test]
fn white_furnace_converges_to_closed_form() {
    // Inside a closed sphere that emits Le and reflects diffusely with albedo a, the radiance
    // everywhere is Le / (1 - a) (with unlimited depth).
    let (albedo, le) = (0.5f32, 1.0f32);
    let mut mesh = Mesh::default();
    append(&mut mesh, icosphere(Vec3::ZERO, 1.0, 3, true), 0);
    let mut m = Material::diffuse("furnace", Vec3::splat(albedo));
    m.emission = Vec3::splat(le);
    let scene = Scene {
        mesh,
        materials: vec![m],
        camera: CameraDesc {
            position: Vec3::ZERO,
            target: Vec3::Z,
            up: Vec3::Y,
            fov_y_deg: 60.0,
        },
        sky: clustray::sky::Sky::black(),
        punctual_lights: vec![],
        warnings: vec![],
    };
    let s = RenderSettings {
        width: 16,
        height: 16,
        spp: 64,
        max_depth: 64,
        order: Order::Clustered,
        ..Default::default()
    };
    let film = render_embree(&scene, &s);
    let img = film.beauty_mean();
    let mean: f32 = img.iter().map(|p| p.x).sum::<f32>() / img.len() as f32;
    let expect = le / (1.0 - albedo) * (1.0 - albedo.powi(65));
    assert!(
        (mean - expect).abs() / expect < 0.01,
        "furnace {mean} vs {expect}"
    );
    // Gray in, gray out.
    assert!(img
        .iter()
        .all(|p| (p.x - p.y).abs() < 1e-6 && (p.y - p.z).abs() < 1e-6));
}

/// The Cornell box with one sphere of `kind` standing on the floor.
fn cornell_with_sphere(kind: MaterialKind) -> (Scene, Vec3, f32) {
    let mut scene = common::cornell();
    // Remove the two blocks (they would hide the sphere's caustic).
    let keep: Vec<usize> = (0..scene.mesh.triangle_count())
        .filter(|&t| {
            let [a, b, c] = scene.mesh.triangle(t);
            let centroid = (a + b + c) / 3.0;
            // Keep the walls, floor and ceiling; the blocks stand away from them.
            centroid.x < 1.0
                || centroid.x > 549.0
                || centroid.z > 558.0
                || centroid.y < 1.0
                || centroid.y > 548.0
        })
        .collect();
    scene.mesh.indices = keep.iter().map(|&t| scene.mesh.indices[t]).collect();
    scene.mesh.material_ids = keep.iter().map(|&t| scene.mesh.material_ids[t]).collect();
    let mut m = Material::diffuse("sphere", Vec3::ONE);
    m.kind = kind;
    m.specular = Vec3::splat(0.95);
    m.ior = 1.5;
    let id = scene.materials.len() as u32;
    scene.materials.push(m);
    let (c, r) = (Vec3::new(278.0, 120.0, 280.0), 120.0);
    append(&mut scene.mesh, icosphere(c, r, 4, false), id);
    (scene, c, r)
}

/// b² - (|o - c|² - `r2`) of the camera rays through the four corners of pixel (`x`, `y`):
/// positive where the ray meets the sphere of centre `c` and squared radius `r2`.
fn corner_discriminants(
    scene: &Scene,
    (w, h): (u32, u32),
    (x, y): (u32, u32),
    c: Vec3,
    r2: f32,
) -> [f32; 4] {
    let cam = clustray::render::camera::Camera::new(&scene.camera, w, h);
    [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)].map(|(jx, jy)| {
        let d = cam.direction(x, y, jx, jy);
        let oc = cam.origin() - c;
        let b = oc.dot(d);
        b * b - (oc.length_squared() - r2)
    })
}

fn pixel_center_hits_sphere(
    scene: &Scene,
    w: u32,
    h: u32,
    x: u32,
    y: u32,
    c: Vec3,
    r: f32,
) -> bool {
    // All four corners must see the sphere (robust to jitter).
    corner_discriminants(scene, (w, h), (x, y), c, r * r * 0.95)
        .iter()
        .all(|&d| d > 0.0)
}

fn pixel_misses_sphere(scene: &Scene, w: u32, h: u32, x: u32, y: u32, c: Vec3, r: f32) -> bool {
    corner_discriminants(scene, (w, h), (x, y), c, r * r * 1.1)
        .iter()
        .all(|&d| d < 0.0)
}

fn check_specular_scene(kind: MaterialKind) -> (Vec<Vec3>, Vec<Vec3>, Vec<bool>) {
    let (scene, c, r) = cornell_with_sphere(kind);
    let s = RenderSettings {
        width: 40,
        height: 40,
        spp: 32,
        max_depth: 6,
        ..Default::default()
    };
    let film = render_embree(&scene, &s);
    let spec = film.layer_mean(Layer::Specular);
    let direct = film.layer_mean(Layer::Direct);
    let indirect = film.layer_mean(Layer::Indirect);
    let caustics = film.layer_mean(Layer::Caustics);
    let mut on_sphere = vec![false; film.pixels()];
    let (mut n_on, mut n_off, mut n_lit) = (0, 0, 0);
    for y in 0..s.height {
        for x in 0..s.width {
            let i = (y * s.width + x) as usize;
            if pixel_center_hits_sphere(&scene, s.width, s.height, x, y, c, r) {
                on_sphere[i] = true;
                n_on += 1;
                // Seen through the sphere: everything is specular.
                assert_eq!(
                    direct[i] + indirect[i] + caustics[i],
                    Vec3::ZERO,
                    "pixel {x},{y}"
                );
                // (A mirror pixel may reflect the open front of the box: black is fine.)
                if spec[i].max_element() > 0.0 {
                    n_lit += 1;
                }
            } else if pixel_misses_sphere(&scene, s.width, s.height, x, y, c, r) {
                n_off += 1;
                assert_eq!(
                    spec[i],
                    Vec3::ZERO,
                    "pixel {x},{y}: specular light off the sphere"
                );
            }
        }
    }
    assert!(n_on > 50 && n_off > 500, "{n_on} {n_off}");
    assert!(
        n_lit * 2 > n_on,
        "only {n_lit} of {n_on} sphere pixels carry specular light"
    );
    (caustics, direct, on_sphere)
}

#[test]
fn mirror_sphere_puts_energy_in_specular_and_caustics() {
    let (caustics, _, _) = check_specular_scene(MaterialKind::Mirror);
    let total: f32 = caustics.iter().map(|v| v.element_sum()).sum();
    assert!(total > 0.0, "no caustics from the mirror sphere");
}

#[test]
fn glass_sphere_focuses_a_caustic_on_the_floor() {
    let (caustics, direct, on_sphere) = check_specular_scene(MaterialKind::Dielectric);
    let total: f32 = caustics.iter().map(|v| v.element_sum()).sum();
    let total_direct: f32 = direct.iter().map(|v| v.element_sum()).sum();
    assert!(
        total > 0.0 && total < total_direct,
        "caustics {total} direct {total_direct}"
    );
    // The caustic lies on the floor just around the sphere's foot, not on the far walls:
    // compare the caustic energy in the bottom third of the image to the top third.
    let w = 40usize;
    let row_sum = |y0: usize, y1: usize| -> f32 {
        (y0 * w..y1 * w)
            .filter(|&i| !on_sphere[i])
            .map(|i| caustics[i].element_sum())
            .sum()
    };
    assert!(row_sum(27, 40) > row_sum(0, 13), "caustic not on the floor");
}
