//! The `clustray` command-line renderer.
fn main() {
    println!("clustray");
}
