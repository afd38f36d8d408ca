//! Root build script: the system libraries are linked by `clustray-sys`; here only the Embree
//! generation it found is passed on as `cfg(embree3)` / `cfg(embree4)` (for the safe layer in
//! `src/embree/` alone) and the shared library's SONAME is set, `libclustray.so.<ABI>`, so C and C++ hosts link against the ABI
//! version. The ABI version is read from `CLUSTRAY_ABI_VERSION` in `include/clustray.h`
//! (generated from `src/capi/types.rs`), the same place `make install` reads it from, so the
//! SONAME and the installed `libclustray.so.<ABI>` link cannot disagree.
use std::path::Path;

const HEADER: &str = "include/clustray.h";
const DEFINE: &str = "#define CLUSTRAY_ABI_VERSION ";

fn abi_version(header: &Path) -> u32 {
    let text = std::fs::read_to_string(header).unwrap_or_else(|e| {
        eprintln!("error: cannot read {}: {e}", header.display());
        std::process::exit(1);
    });
    let value = text
        .lines()
        .find_map(|line| line.strip_prefix(DEFINE))
        .map(str::trim);
    match value.map(str::parse::<u32>) {
        Some(Ok(abi)) => abi,
        _ => {
            eprintln!(
                "error: {} has no line `{DEFINE}<integer>` (found {value:?})",
                header.display()
            );
            std::process::exit(1);
        }
    }
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(embree3)");
    println!("cargo::rustc-check-cfg=cfg(embree4)");
    // `clustray-sys` (links = "embree") prints `cargo:major=N`.
    match std::env::var("DEP_EMBREE_MAJOR").as_deref() {
        Ok(major @ ("3" | "4")) => println!("cargo:rustc-cfg=embree{major}"),
        other => {
            eprintln!(
                "error: clustray-sys gave no Embree major version (DEP_EMBREE_MAJOR={other:?})"
            );
            std::process::exit(1);
        }
    }
    println!("cargo:rerun-if-changed={HEADER}");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os == "linux" {
        let abi = abi_version(Path::new(HEADER));
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libclustray.so.{abi}");
    }
}
