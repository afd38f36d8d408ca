//! Textures in shading and alpha cut-outs, against closed forms, on both backends and in every
//! ray order. The scenes are written as OBJ + MTL + PNG files and loaded like any other.

mod common;

use clustray::backend::bvh::BvhMode;
use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
use clustray::backend::{build, Backend, BackendChoice, BuildQuality, StreamKind};
use clustray::cluster::Order;
use clustray::embree::Device;
use clustray::ray::{Ray, RayHit};
use clustray::render::{render, Control, Film, RenderSettings};
use clustray::scene::{load_obj, AlphaMask, LoadOptions, Scene};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Renders `scene` with `settings(order, max_depth, spp)` on each of
/// [`common::alpha_backends`] in every ray order, generation order first; calls
/// `check(backend, order, film)` on each film, and asserts that the other orders give the
/// generation order's image to the bit.
fn render_in_every_order(
    scene: &Scene,
    max_depth: u32,
    spp: u32,
    mut check: impl FnMut(&str, Order, &Film),
) {
    for (name, be) in common::alpha_backends(scene) {
        let mut first: Option<Vec<Vec3>> = None;
        for order in [Order::Generation, Order::Random, Order::Clustered] {
            let (film, _) = render(
                scene,
                be.as_ref(),
                &settings(order, max_depth, spp),
                &mut Control::default(),
            )
            .unwrap();
            check(name, order, &film);
            let img = film.beauty_mean();
            match &first {
                None => first = Some(img),
                Some(f) => {
                    let same = f.iter().zip(&img).all(|(a, b)| {
                        a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)
                    });
                    assert!(same, "{name}: {order:?} differs from generation order");
                }
            }
        }
    }
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("clustray_tex_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes an 8x8 RGBA PNG whose four quadrants (top-left, top-right, bottom-left,
/// bottom-right of the image) have the given texels.
fn quadrant_png(path: &Path, q: [[u8; 4]; 4]) {
    let mut px = Vec::new();
    for y in 0..8 {
        for x in 0..8 {
            px.extend_from_slice(&q[(y / 4) * 2 + x / 4]);
        }
    }
    image::RgbaImage::from_raw(8, 8, px)
        .unwrap()
        .save(path)
        .unwrap();
}

/// A square of side 4 at height `z`, facing +z, with texture coordinates 0..1 over it.
fn quad_obj(z: f32, first_vertex: usize, material: &str) -> String {
    let n = first_vertex;
    format!(
        "v -2 -2 {z}\nv 2 -2 {z}\nv 2 2 {z}\nv -2 2 {z}\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
         usemtl {material}\nf {a}/{a} {b}/{b} {c}/{c} {d}/{d}\n",
        a = n + 1,
        b = n + 2,
        c = n + 3,
        d = n + 4
    )
}

/// The sRGB decoding curve, written out from the standard (IEC 61966-2-1).
fn srgb(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn settings(order: Order, max_depth: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width: 32,
        height: 32,
        spp,
        max_depth,
        order,
        ..Default::default()
    }
}

/// Mean of the pixels whose centres fall in the image rectangle [x0, x1) x [y0, y1) (in
/// fractions of the width and height, y down).
fn block_mean(img: &[Vec3], w: usize, (x0, x1, y0, y1): (f32, f32, f32, f32)) -> Vec3 {
    let h = img.len() / w;
    let (mut s, mut n) = (Vec3::ZERO, 0);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = ((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
            if fx >= x0 && fx < x1 && fy >= y0 && fy < y1 {
                s += img[y * w + x];
                n += 1;
            }
        }
    }
    assert!(n > 0);
    s / n as f32
}

/// The inner part of each quadrant of the image, away from the bilinear blend at the
/// texture's quadrant edges: top-left, top-right, bottom-left, bottom-right.
/// (Texel centres are 1/8 apart in u and v; the view spans u, v in [0.23, 0.77]: these blocks
/// keep pixel footprints inside the texels of one quadrant.)
const QUADRANTS: [(f32, f32, f32, f32); 4] = [
    (0.15, 0.35, 0.15, 0.35),
    (0.65, 0.85, 0.15, 0.35),
    (0.15, 0.35, 0.65, 0.85),
    (0.65, 0.85, 0.65, 0.85),
];

/// Camera 3 units in front of the quad, looking at it: the quad (side 4) fills the view
/// (half-width 3 tan 20 deg = 1.09), the image's quadrants are the texture's.
const CAMERA: &str = "width = 32\nheight = 32\n[camera]\nposition = [0.0, 0.0, 3.0]\n\
                      target = [0.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nfov = 40.0\n";

#[test]
fn a_plane_under_a_constant_sky_returns_its_textures_albedo_in_every_order_on_both_backends() {
    let dir = tmpdir("albedo");
    let texels = [
        [200, 60, 30, 255],
        [30, 160, 90, 255],
        [90, 90, 220, 255],
        [128, 128, 128, 255],
    ];
    quadrant_png(&dir.join("albedo map.png"), texels);
    // `Kd` 0.8 beside the map: the map replaces it (it would scale the result if multiplied).
    std::fs::write(
        dir.join("plane.mtl"),
        "newmtl tex\nKd 0.8 0.8 0.8\nmap_Kd albedo map.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("plane.obj"),
        format!("mtllib plane.mtl\n{}", quad_obj(0.0, 0, "tex")),
    )
    .unwrap();
    let sky = 0.75;
    std::fs::write(
        dir.join("plane.toml"),
        format!("environment = [{sky}, {sky}, {sky}]\n{CAMERA}"),
    )
    .unwrap();
    let scene = load_obj(&dir.join("plane.obj"), &LoadOptions::default()).unwrap();
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    render_in_every_order(&scene, 3, 16, |name, order, film| {
        if order != Order::Generation {
            return;
        }
        let img = film.beauty_mean();
        // Lambert under a constant sky of radiance L seen over the whole
        // hemisphere: L_o = albedo * L.
        for (q, t) in QUADRANTS.iter().zip(texels) {
            let want = Vec3::new(srgb(t[0]), srgb(t[1]), srgb(t[2])) * sky;
            let got = block_mean(&img, 32, *q);
            // 2% of the value, or 1e-3 for the darkest channels (path noise).
            let tol = (want * 0.02).max(Vec3::splat(1e-3));
            assert!(
                (got - want).abs().cmple(tol).all(),
                "{name}: quadrant {q:?}: {got} vs {want}"
            );
        }
        // The albedo AOV is the texture's, noise-free.
        let alb = film.albedo_mean();
        let (q, t) = (QUADRANTS[0], texels[0]);
        let want = Vec3::new(srgb(t[0]), srgb(t[1]), srgb(t[2]));
        let got = block_mean(&alb, 32, q);
        assert!((got - want).abs().max_element() < 1e-4, "{got} vs {want}");
    });
}

/// A quad with holes (`map_d`: alpha 0 in the image's left half) at z = 0 in front of a quad
/// at z = -1; both emit (green in front, red behind).
fn cutout_scene(dir: &Path) -> Scene {
    let (hole, solid) = ([255, 255, 255, 0], [255, 255, 255, 255]);
    quadrant_png(&dir.join("leaf.png"), [hole, solid, hole, solid]);
    std::fs::write(
        dir.join("cut.mtl"),
        "newmtl leaf\nKd 0.5 0.5 0.5\nKe 0 1 0\nmap_d leaf.png\n\
         newmtl back\nKd 0.5 0.5 0.5\nKe 1 0 0\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("cut.obj"),
        format!(
            "mtllib cut.mtl\n{}{}",
            quad_obj(0.0, 0, "leaf"),
            quad_obj(-1.0, 4, "back")
        ),
    )
    .unwrap();
    std::fs::write(dir.join("cut.toml"), CAMERA).unwrap();
    let scene = load_obj(&dir.join("cut.obj"), &LoadOptions::default()).unwrap();
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    scene
}

#[test]
fn an_alpha_cut_quad_shows_the_back_quad_through_its_holes_on_both_backends() {
    let scene = cutout_scene(&tmpdir("cutout"));
    // Depth 0: the camera sees emission only, no noise.
    render_in_every_order(&scene, 0, 2, |name, order, film| {
        let img = film.beauty_mean();
        for (i, q) in QUADRANTS.iter().enumerate() {
            let want = if i % 2 == 0 { Vec3::X } else { Vec3::Y };
            let got = block_mean(&img, 32, *q);
            assert!(
                (got - want).abs().max_element() < 1e-5,
                "{name} {order:?}: quadrant {q:?}: {got} vs {want}"
            );
        }
    });
}

#[test]
fn cut_out_holes_let_closest_hit_and_shadow_rays_through_in_every_query_kind() {
    let scene = cutout_scene(&tmpdir("queries"));
    let dev = Device::new().unwrap();
    let alpha = AlphaMask::hit_filter(&scene);
    let mut engines: Vec<(String, Box<dyn Backend>)> = Vec::new();
    for mode in EmbreeMode::available_modes() {
        engines.push((
            format!("embree {mode:?}"),
            Box::new(
                EmbreeBackend::with_filter(
                    &dev,
                    &scene.mesh,
                    mode,
                    clustray::embree::BuildQuality::Medium,
                    alpha.clone(),
                )
                .unwrap(),
            ),
        ));
    }
    // The BVH as every front end builds it: the factory, with the scene's alpha mask and the
    // instruction set `CLUSTRAY_ISA` names now.
    for mode in [BvhMode::Single, BvhMode::Cluster] {
        let choice = BackendChoice::Bvh(mode);
        if !choice.available() {
            continue;
        }
        let built = build(&scene, choice, BuildQuality::Low).expect("bvh backend");
        engines.push((format!("bvh {mode:?}"), built.backend));
    }
    // Rays straight down -z on a grid over the quads: x < 0 is the holes' half.
    let mut rays = Vec::new();
    for i in 0..16 {
        for j in 0..16 {
            let x = -1.9 + 3.8 * (i as f32 + 0.5) / 16.0;
            let y = -1.9 + 3.8 * (j as f32 + 0.5) / 16.0;
            if x.abs() > 0.3 {
                rays.push((x, y));
            }
        }
    }
    let front = |x: f32| x > 0.0;
    for (name, be) in &engines {
        let mut hits: Vec<RayHit> = rays
            .iter()
            .enumerate()
            .map(|(k, &(x, y))| {
                RayHit::new(Ray::new(
                    Vec3::new(x, y, 1.0),
                    -Vec3::Z,
                    0.0,
                    f32::INFINITY,
                    k as u32,
                ))
            })
            .collect();
        for kind in [
            StreamKind::Primary,
            StreamKind::Cluster,
            StreamKind::Unordered,
        ] {
            let mut h = hits.clone();
            be.intersect(&mut h, kind);
            for (r, &(x, _)) in h.iter().zip(&rays) {
                assert!(r.is_hit(), "{name} {kind:?}: ray at x = {x} missed");
                let want_t = if front(x) { 1.0 } else { 2.0 };
                assert!(
                    (r.ray.tfar - want_t).abs() < 1e-5,
                    "{name} {kind:?}: x = {x}: t = {}",
                    r.ray.tfar
                );
                // Triangles 0-1 are the leaf, 2-3 the back quad.
                assert_eq!(r.hit.prim_id < 2, front(x), "{name} {kind:?}: x = {x}");
            }
            // Shadow rays ending between the quads: blocked only by the solid half.
            let mut s: Vec<Ray> = h.iter().map(|r| Ray { tfar: 1.5, ..r.ray }).collect();
            be.occluded(&mut s, kind);
            for (r, &(x, _)) in s.iter().zip(&rays) {
                assert_eq!(
                    r.is_occluded(),
                    front(x),
                    "{name} {kind:?}: shadow ray at x = {x}"
                );
            }
        }
        hits.clear();
    }
}

#[test]
fn bump_and_normal_maps_tilt_the_shading_normal_as_the_closed_form_says() {
    let dir = tmpdir("bump");
    // A height ramp along u: grey level x in column x of 256, so h = bm * (256 u - 0.5) / 255.
    let mut ramp = Vec::new();
    for _y in 0..4 {
        for x in 0..256u32 {
            ramp.extend_from_slice(&[x as u8, x as u8, x as u8, 255]);
        }
    }
    image::RgbaImage::from_raw(256, 4, ramp)
        .unwrap()
        .save(dir.join("ramp.png"))
        .unwrap();
    let texel = [166u8, 102, 246, 255];
    quadrant_png(&dir.join("nmap.png"), [texel; 4]);
    let bm = 0.5f32;
    for (name, statement, want) in [
        (
            "bump",
            format!("bump -bm {bm} ramp.png"),
            // (dp/du + h_u n) x (dp/dv + h_v n) with dp/du = (4, 0, 0), dp/dv = (0, 4, 0).
            Vec3::new(-bm * 256.0 / 255.0, 0.0, 4.0).normalize(),
        ),
        (
            "norm",
            "norm nmap.png".to_string(),
            // Tangent frame = world axes here: the decoded texel itself.
            Vec3::new(166.0, 102.0, 246.0)
                .map(|c| 2.0 * c / 255.0 - 1.0)
                .normalize(),
        ),
    ] {
        std::fs::write(
            dir.join(format!("{name}.mtl")),
            format!("newmtl m\nKd 0.5 0.5 0.5\n{statement}\n"),
        )
        .unwrap();
        std::fs::write(
            dir.join(format!("{name}.obj")),
            format!("mtllib {name}.mtl\n{}", quad_obj(0.0, 0, "m")),
        )
        .unwrap();
        std::fs::write(
            dir.join(format!("{name}.toml")),
            format!("environment = [1.0, 1.0, 1.0]\n{CAMERA}"),
        )
        .unwrap();
        let scene = load_obj(&dir.join(format!("{name}.obj")), &LoadOptions::default()).unwrap();
        assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
        let (_, be) = common::alpha_backends(&scene).remove(0);
        let (film, _) = render(
            &scene,
            be.as_ref(),
            &settings(Order::Clustered, 1, 2),
            &mut Control::default(),
        )
        .unwrap();
        let normals = film.normal_mean();
        let got = block_mean(&normals, 32, (0.2, 0.8, 0.2, 0.8));
        assert!(
            (got - want).abs().max_element() < 2e-3,
            "{name}: normal {got} vs {want}"
        );
    }
}

#[test]
fn texture_names_written_on_windows_in_another_case_are_found_with_a_warning() {
    // McGuire's Sponza names `SP_LUK.JPG` for `sp_luk.JPG`, some MTLs `Maps\X.png` for maps/x.png.
    let dir = tmpdir("windows_names");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    let texels = [[200, 60, 30, 255]; 4];
    quadrant_png(&dir.join("maps/albedo.png"), texels);
    std::fs::write(
        dir.join("plane.mtl"),
        "newmtl tex\nKd 0.8 0.8 0.8\nmap_Kd MAPS\\Albedo.PNG\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("plane.obj"),
        format!("mtllib plane.mtl\n{}", quad_obj(0.0, 0, "tex")),
    )
    .unwrap();
    std::fs::write(dir.join("plane.toml"), "environment = [1.0, 1.0, 1.0]\n").unwrap();
    let scene = load_obj(&dir.join("plane.obj"), &LoadOptions::default()).unwrap();
    let w: Vec<_> = scene.warnings.iter().collect();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].kind, clustray::scene::WarningKind::TextureNameCase);
    assert_eq!(w[0].line, Some(3));
    assert!(w[0].file.ends_with("plane.mtl"), "{}", w[0]);
    assert!(w[0].message.contains("MAPS\\Albedo.PNG"), "{}", w[0]);
    assert!(w[0].message.contains("maps/albedo.png"), "{}", w[0]);
    let m = scene.materials.iter().find(|m| m.name == "tex").unwrap();
    assert!(m.textures.diffuse.is_some(), "the colour map is used");
    // A name that matches nothing, in any case, is still a missing texture.
    std::fs::write(
        dir.join("plane.mtl"),
        "newmtl tex\nKd 0.8 0.8 0.8\nmap_Kd MAPS\\Other.PNG\n",
    )
    .unwrap();
    let scene = load_obj(&dir.join("plane.obj"), &LoadOptions::default()).unwrap();
    let kinds: Vec<_> = scene.warnings.iter().map(|w| w.kind).collect();
    assert_eq!(kinds, [clustray::scene::WarningKind::MissingTexture]);
    std::fs::remove_dir_all(&dir).unwrap();
}
