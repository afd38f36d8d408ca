//! The committed C header `include/clustray.h` is what cbindgen makes of `src/capi/` today.
//!
//! Regenerates it with the cbindgen library and `cbindgen.toml`, and fails with a diff hint
//! when it differs. `CLUSTRAY_BLESS=1 cargo test --test capi_header` rewrites it.

use std::path::Path;

fn generate() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/capi/mod.rs"))
        .generate()
        .expect("cbindgen could not generate the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("header is UTF-8")
}

#[test]
fn committed_header_is_up_to_date() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("include/clustray.h");
    let fresh = generate();
    if std::env::var_os("CLUSTRAY_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &fresh).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (generate it with CLUSTRAY_BLESS=1)",
            path.display()
        )
    });
    if committed != fresh {
        let first = committed
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(fresh.lines().count()));
        panic!(
            "{} is out of date with src/capi/ (first difference at line {}).\n\
             committed: {:?}\ngenerated: {:?}\n\
             Regenerate with: CLUSTRAY_BLESS=1 cargo test --test capi_header",
            path.display(),
            first + 1,
            committed.lines().nth(first).unwrap_or("<end of file>"),
            fresh.lines().nth(first).unwrap_or("<end of file>"),
        );
    }
}

#[test]
fn header_has_no_rust_types() {
    let h = generate();
    for bad in [
        "Arc", "Vec<", "Box<", "Option<", "&mut", "Result<", "RayHit",
    ] {
        assert!(!h.contains(bad), "header mentions the Rust type {bad:?}");
    }
}
