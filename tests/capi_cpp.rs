//! The C++ host `examples/cpp/host.cpp`, compiled with g++ against `include/clustray.h` and
//! the `libclustray.so` of this build through `pkg-config --cflags --libs clustray`, then run
//! (its closed-form checks on a square, then the Cornell box); and run again, small, under
//! valgrind when it is installed.

mod capi_support;

use capi_support::{have, root, stage};

#[test]
fn cpp_host_builds_with_warnings_as_errors_and_passes() {
    let stage = stage("cpp");
    let exe = stage.compile(
        "g++",
        &["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pthread"],
        &root().join("examples/cpp/host.cpp"),
        "host-cpp",
    );
    let out = stage.run(&[], &exe, &["scenes/cornell-box.obj"]);
    assert!(out.contains("clustered == random == generation"), "{out}");
    assert!(out.contains("rendered 64x64"), "{out}");
    assert!(out.contains("all checks passed"), "{out}");

    // valgrind is part of the set-up (`make deps`): missing, it fails the test below; only an
    // explicit CLUSTRAY_SKIP_VALGRIND skips it.
    if std::env::var_os("CLUSTRAY_SKIP_VALGRIND").is_some() {
        eprintln!("valgrind not run (CLUSTRAY_SKIP_VALGRIND set)");
        return;
    }
    assert!(have("valgrind"), "valgrind is not installed (make deps)");
    // Definite leaks and memory errors fail; "still reachable" blocks of Embree's and TBB's
    // process-lifetime pools are not errors. The suppression file lists known reports from
    // those libraries (never from clustray). Valgrind runs one thread at a time: without its
    // fair lock the host's canceller thread can starve behind the render's busy workers until
    // the render has finished (seen on a loaded CI machine).
    let supp = root().join("examples/cpp/valgrind.supp");
    let supp_arg = format!("--suppressions={}", supp.display());
    let out = stage.run(
        &[
            "valgrind",
            "--error-exitcode=1",
            "--fair-sched=yes",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            "--show-leak-kinds=definite",
            &supp_arg,
            "-q",
        ],
        &exe,
        &["scenes/cornell-box.obj", "--small"],
    );
    assert!(out.contains("rendered 8x8"), "{out}");

    // The check can fail: a host that never releases its scene leaks clustray memory.
    // Depending on the build, valgrind files the leaked scene's blocks as "definitely" or
    // "possibly" lost (interior pointers into Rust allocations); either is a detected leak.
    let leaky = std::process::Command::new("valgrind")
        .args([
            "--error-exitcode=1",
            "--fair-sched=yes",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,possible",
            "-q",
        ])
        .arg(&exe)
        .args(["scenes/cornell-box.obj", "--small", "--leak"])
        .env("LD_LIBRARY_PATH", &stage.lib)
        .current_dir(root())
        .output()
        .expect("valgrind runs");
    let report = String::from_utf8_lossy(&leaky.stderr);
    assert!(
        !leaky.status.success()
            && (report.contains("definitely lost") || report.contains("possibly lost")),
        "valgrind missed a leaked scene: {report}"
    );
}
