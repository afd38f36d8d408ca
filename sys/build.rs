//! Generates raw bindings to the system Embree (`embree4/rtcore.h` or `embree3/rtcore.h`) and
//! OpenEXR 3.1 C API (`openexr.h`, library `OpenEXRCore`) with bindgen.
//!
//! Which Embree: Embree 4 where `embree4/rtcore.h` is found (Debian 13, Ubuntu 24.04), else
//! Embree 3 (Debian 12); `CLUSTRAY_EMBREE=3` or `=4` forces one (the build fails, naming the
//! header, if that one is not there). The choice reaches Rust as `cfg(embree4)` / `cfg(embree3)`
//! here and, through the `links` metadata (`DEP_EMBREE_MAJOR`), in the `clustray` crate's own
//! build script; `clustray --version` reports it.
//!
//! Debian ships no pkg-config file for Embree, so the headers are looked for in the standard
//! include directory unless `EMBREE_INCLUDE_DIR` / `EMBREE_LIB_DIR` (and `OPENEXR_INCLUDE_DIR` /
//! `OPENEXR_LIB_DIR`) point elsewhere.

use std::env;
use std::path::PathBuf;

const INCLUDE_CANDIDATES: &[&str] = &["/usr/include", "/usr/local/include"];

/// The directory holding `relative`: `env_var`'s if set, else the first standard one.
fn try_header(env_var: &str, relative: &str) -> Option<PathBuf> {
    println!("cargo:rerun-if-env-changed={env_var}");
    if let Ok(dir) = env::var(env_var) {
        let dir = PathBuf::from(dir);
        return dir.join(relative).is_file().then_some(dir);
    }
    INCLUDE_CANDIDATES
        .iter()
        .map(PathBuf::from)
        .find(|dir| dir.join(relative).is_file())
}

fn find_header(env_var: &str, relative: &str, package: &str) -> PathBuf {
    try_header(env_var, relative).unwrap_or_else(|| match env::var(env_var) {
        Ok(dir) => fail(&format!(
            "{env_var}={dir} does not contain {relative}; install the Debian package {package} or fix {env_var}"
        )),
        Err(_) => fail(&format!(
            "{relative} not found: install the Debian package {package} (apt-get install {package}) or set {env_var}"
        )),
    })
}

/// The Embree generation to bind (3 or 4) and its include directory.
fn choose_embree() -> (u32, PathBuf) {
    const FORCE: &str = "CLUSTRAY_EMBREE";
    println!("cargo:rerun-if-env-changed={FORCE}");
    let header = |major: u32| format!("embree{major}/rtcore.h");
    match env::var(FORCE).as_deref() {
        Ok("3") => (3, find_header("EMBREE_INCLUDE_DIR", &header(3), "libembree-dev")),
        Ok("4") => (4, find_header("EMBREE_INCLUDE_DIR", &header(4), "libembree-dev")),
        Ok(other) => fail(&format!("{FORCE}={other}: must be 3 or 4 (or unset: Embree 4 if found, else 3)")),
        Err(_) => match try_header("EMBREE_INCLUDE_DIR", &header(4)) {
            Some(dir) => (4, dir),
            None => match try_header("EMBREE_INCLUDE_DIR", &header(3)) {
                Some(dir) => (3, dir),
                None => fail(&format!(
                    "neither embree4/rtcore.h nor embree3/rtcore.h found{}: install the Debian package libembree-dev (apt-get install libembree-dev) or set EMBREE_INCLUDE_DIR",
                    env::var("EMBREE_INCLUDE_DIR").map(|d| format!(" in EMBREE_INCLUDE_DIR={d}")).unwrap_or_default()
                )),
            },
        },
    }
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

    let (major, embree_inc) = choose_embree();
    let lib = format!("embree{major}");
    check_library("EMBREE_LIB_DIR", &format!("lib{lib}.so"), "libembree-dev");
    link("EMBREE_LIB_DIR", &lib);
    println!("cargo::rustc-check-cfg=cfg(embree3)");
    println!("cargo::rustc-check-cfg=cfg(embree4)");
    println!("cargo:rustc-cfg=embree{major}");
    // `DEP_EMBREE_MAJOR` for the build scripts of crates that depend on this one.
    println!("cargo:major={major}");

    let exr_inc_root = find_header("OPENEXR_INCLUDE_DIR", "OpenEXR/openexr.h", "libopenexr-dev");
    check_library("OPENEXR_LIB_DIR", "libOpenEXRCore.so", "libopenexr-dev");
    link("OPENEXR_LIB_DIR", "OpenEXRCore");

    let embree = bindgen::Builder::default()
        .header(embree_inc.join(format!("{lib}/rtcore.h")).to_string_lossy())
        .clang_arg(format!("-I{}", embree_inc.display()))
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .derive_default(true)
        .layout_tests(true)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen failed on {lib}/rtcore.h: {e}")));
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
