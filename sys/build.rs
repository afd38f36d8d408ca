//! Generates raw bindings to the system Embree 3 (`embree3/rtcore.h`) and OpenEXR 3.1 C API
//! (`openexr.h`, library `OpenEXRCore`) with bindgen.
//!
//! Debian ships no pkg-config file for Embree 3, so the headers are looked for in the standard
//! include directory unless `EMBREE_INCLUDE_DIR` / `EMBREE_LIB_DIR` (and `OPENEXR_INCLUDE_DIR` /
//! `OPENEXR_LIB_DIR`) point elsewhere.

use std::env;
use std::path::{Path, PathBuf};

const INCLUDE_CANDIDATES: &[&str] = &["/usr/include", "/usr/local/include"];

fn find_header(env_var: &str, relative: &str, package: &str) -> PathBuf {
    println!("cargo:rerun-if-env-changed={env_var}");
    if let Ok(dir) = env::var(env_var) {
        let dir = PathBuf::from(dir);
        if dir.join(relative).is_file() {
            return dir;
        }
        fail(&format!(
            "{env_var}={} does not contain {relative}; install the Debian package {package} or fix {env_var}",
            dir.display()
        ));
    }
    for dir in INCLUDE_CANDIDATES {
        if Path::new(dir).join(relative).is_file() {
            return PathBuf::from(dir);
        }
    }
    fail(&format!(
        "{relative} not found: install the Debian package {package} (apt-get install {package}) or set {env_var}"
    ));
}

fn fail(message: &str) -> ! {
    // One clear line; cargo shows it as the build script's error.
    eprintln!("error: clustray-sys: {message}");
    std::process::exit(1);
}

fn link(lib_env: &str, lib: &str) {
    println!("cargo:rerun-if-env-changed={lib_env}");
    if let Ok(dir) = env::var(lib_env) {
        println!("cargo:rustc-link-search=native={dir}");
    }
    println!("cargo:rustc-link-lib=dylib={lib}");
}

fn check_library(lib_env: &str, file: &str, package: &str) {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Ok(dir) = env::var(lib_env) {
        dirs.push(dir.into());
    } else {
        dirs.extend(
            [
                "/usr/lib/x86_64-linux-gnu",
                "/usr/lib/aarch64-linux-gnu",
                "/usr/lib64",
                "/usr/lib",
                "/usr/local/lib",
            ]
            .iter()
            .map(PathBuf::from),
        );
    }
    if !dirs.iter().any(|d| d.join(file).exists()) {
        fail(&format!(
            "{file} not found: install the Debian package {package} (apt-get install {package}) or set {lib_env}"
        ));
    }
}

fn main() {
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));

    let embree_inc = find_header("EMBREE_INCLUDE_DIR", "embree3/rtcore.h", "libembree-dev");
    check_library("EMBREE_LIB_DIR", "libembree3.so", "libembree-dev");
    link("EMBREE_LIB_DIR", "embree3");

    let exr_inc_root = find_header("OPENEXR_INCLUDE_DIR", "OpenEXR/openexr.h", "libopenexr-dev");
    check_library("OPENEXR_LIB_DIR", "libOpenEXRCore.so", "libopenexr-dev");
    link("OPENEXR_LIB_DIR", "OpenEXRCore");

    let embree = bindgen::Builder::default()
        .header(embree_inc.join("embree3/rtcore.h").to_string_lossy())
        .clang_arg(format!("-I{}", embree_inc.display()))
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .derive_default(true)
        .layout_tests(true)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on embree3/rtcore.h: {e}")));
    embree
        .write_to_file(out.join("embree.rs"))
        .unwrap_or_else(|e| fail(&format!("cannot write embree bindings: {e}")));

    let exr_inc = exr_inc_root.join("OpenEXR");
    let openexr = bindgen::Builder::default()
        .header(exr_inc.join("openexr.h").to_string_lossy())
        .clang_arg(format!("-I{}", exr_inc.display()))
        .allowlist_function("exr_.*")
        .allowlist_type("exr_.*|_priv_exr.*")
        .allowlist_var("EXR_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .derive_default(true)
        .layout_tests(true)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on OpenEXR/openexr.h: {e}")));
    openexr
        .write_to_file(out.join("openexr.rs"))
        .unwrap_or_else(|e| fail(&format!("cannot write openexr bindings: {e}")));

    println!("cargo:rerun-if-changed=build.rs");
}
