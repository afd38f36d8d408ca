//! The C99 host `examples/c/host.c` compiles against `include/clustray.h` with
//! `gcc -std=c99 -Wall -Werror -pedantic` and runs a tiny trace against this build's library;
//! the header also compiles as C++ with every warning on.

mod capi_support;

use capi_support::{root, stage};

#[test]
fn c99_host_compiles_pedantically_and_runs() {
    let stage = stage("c");
    let exe = stage.compile(
        "gcc",
        &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        &root().join("examples/c/host.c"),
        "host-c",
    );
    let out = stage.run(&[], &exe, &[]);
    assert!(out.contains("hit primitive 0 at t = 1"), "{out}");
}

#[test]
fn header_is_self_contained_in_c_and_cpp() {
    let stage = stage("header");
    let src = stage.dir.join("only_header.c");
    std::fs::write(
        &src,
        "#include <clustray.h>\nint main(void) { return CLUSTRAY_OK; }\n",
    )
    .unwrap();
    for (compiler, std) in [("gcc", "-std=c99"), ("g++", "-std=c++11")] {
        let out = std::process::Command::new(compiler)
            .args([
                std,
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-fsyntax-only",
            ])
            .args(if compiler == "g++" {
                &["-x", "c++"][..]
            } else {
                &[][..]
            })
            .arg(format!("-I{}", root().join("include").display()))
            .arg(&src)
            .output()
            .expect("compiler runs");
        assert!(
            out.status.success(),
            "{compiler} {std}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
