//! clustray against an independent renderer: Mitsuba 3's image of the bundled Cornell box
//! (`scripts/mitsuba_reference.py`, 64x64, 8192 spp, committed as
//! `tests/data/reference/cornell-box-mitsuba.exr`).
//!
//! The tolerance is `common::reference`'s: per 8x8 block 6% or four standard errors of the mean
//! of eight renders with different seeds (128 spp each), whichever is wider; the blocks beside
//! the light, lit through a few bright paths, have about 8% noise at 1024 spp and get the wider
//! bound they need; blocks on the edge of the directly seen light (a 17x brighter emitter) 15%.

mod common;

use clustray::backend::embree::EmbreeMode;

#[test]
fn cornell_box_matches_mitsuba_per_8x8_block() {
    let (w, h) = (64u32, 64u32);
    let scene = common::cornell();
    let be = common::embree(&scene, EmbreeMode::Auto);
    let runs = common::reference::seed_runs(&scene, &be, w, h);
    common::reference::assert_matches_reference(
        &runs,
        w,
        h,
        &common::root().join("tests/data/reference/cornell-box-mitsuba.exr"),
    );
}

/// The Cornell box with rough white metal blocks (MTL `Pm 1`, `Pr` 0.3 and 0.6: glTF's GGX
/// conductor) against Mitsuba 3's `roughconductor` (GGX, material "none": Fresnel 1;
/// `scripts/mitsuba_metal.py`, 64x64, 16384 spp, committed as
/// `tests/data/reference/cornell-metal-mitsuba.exr`). Mitsuba's masking is
/// the separable Smith form, clustray's the height-correlated one: within the tolerance here.
#[test]
fn cornell_box_with_rough_metal_blocks_matches_mitsuba_per_8x8_block() {
    let (w, h) = (64u32, 64u32);
    let scene = common::load(&common::root().join("scenes/cornell-metal.obj"));
    assert!(scene
        .materials
        .iter()
        .any(|m| m.kind == clustray::scene::MaterialKind::MetallicRoughness));
    let be = common::embree(&scene, EmbreeMode::Auto);
    let runs = common::reference::seed_runs(&scene, &be, w, h);
    common::reference::assert_matches_reference(
        &runs,
        w,
        h,
        &common::root().join("tests/data/reference/cornell-metal-mitsuba.exr"),
    );
}
