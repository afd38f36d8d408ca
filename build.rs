//! Root build script: the system libraries are linked by `clustray-sys`; here only the shared
//! library's SONAME is set, so C and C++ hosts link against `libclustray.so.0` (the ABI
//! version, `CLUSTRAY_ABI_VERSION` in `include/clustray.h`).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os == "linux" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libclustray.so.0");
    }
}
