//! Fuzz target `scene_obj`: arbitrary bytes as an OBJ scene, with an MTL beside it and a
//! `.toml` sidecar, loaded by `clustray::scene::load_obj` in strict and lenient mode.
//!
//! Input layout: `OBJ [\0MTL\0 MTL] [\0TOML\0 TOML]` (see `clustray_fuzz::scene::split`);
//! without the markers the whole input is the OBJ. Property: never panic, never hang; the
//! result is an `Err` naming the file or a `Scene` whose indices are all in range and whose
//! vertices are all finite (`clustray_fuzz::scene::check_scene`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("clustray-fuzz-{}", std::process::id()));
    clustray_fuzz::scene::run(data, &dir);
});
