//! Fuzz target `mtl_sidecar`: arbitrary text as a scene sidecar (`SCENE.toml`) through
//! `clustray::scene::Sidecar::parse`; see `clustray_fuzz::sidecar::run` for the properties.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() > 64 * 1024 {
        return;
    }
    if let Ok(text) = std::str::from_utf8(data) {
        clustray_fuzz::sidecar::run(text);
    }
});
