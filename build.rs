//! Root build script: nothing to generate yet; the system libraries are linked by `clustray-sys`.
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
}
