//! clustray against an independent renderer on textures and alpha cut-outs: Mitsuba 3's image
//! of `scenes/cornell-textured.obj` (`scripts/mitsuba_textured.py`, 64x64, 8192 spp, committed
//! as `tests/data/reference/cornell-textured-mitsuba.exr`): a checker `map_Kd` floor with
//! repeat wrap and an alpha-cut (`map_d`) leaf card, both backends building with the scene's
//! alpha mask as the command line does. Tolerance: `common::reference`'s, per 8x8 block.

mod common;

use clustray::scene::AlphaMask;

#[test]
fn textured_cornell_box_matches_mitsuba_per_8x8_block_on_both_backends() {
    let (w, h) = (64u32, 64u32);
    let scene = common::load(&common::root().join("scenes/cornell-textured.obj"));
    assert!(
        AlphaMask::of_scene(&scene).is_some(),
        "the scene has a cut-out"
    );
    let backends = common::alpha_backends(&scene);
    for (_, be) in &backends {
        let runs = common::reference::seed_runs(&scene, be.as_ref(), w, h);
        eprintln!("{}:", be.name());
        common::reference::assert_matches_reference(
            &runs,
            w,
            h,
            &common::root().join("tests/data/reference/cornell-textured-mitsuba.exr"),
        );
    }
}
