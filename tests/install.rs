//! `make install` into a temporary DESTDIR, and hosts built against that install alone: the
//! C++ host `examples/cpp/host.cpp` through `pkg-config` (sysroot = DESTDIR), and the same
//! host as the CMake project `examples/cpp/` through `find_package(clustray)`
//! (`CMAKE_PREFIX_PATH` into DESTDIR), both run (and run under valgrind, which `make deps` installs); `make uninstall` removes exactly
//! what was installed.
//!
//! The library installed is the one this test build made (`SHARED_LIB=`, the cdylib next to
//! the test binary), so no release build is needed; `make install` itself runs unchanged.

mod capi_support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use capi_support::{built_library, have, root, text};

/// Runs `cmd`; panics with its output unless it exits 0; returns stdout.
fn run_ok(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(out.status.success(), "{cmd:?} failed: {}", text(&out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `CLUSTRAY_ABI_VERSION` of the committed header.
fn abi_version() -> String {
    let header = std::fs::read_to_string(root().join("include/clustray.h")).unwrap();
    header
        .lines()
        .find_map(|l| l.strip_prefix("#define CLUSTRAY_ABI_VERSION "))
        .expect("CLUSTRAY_ABI_VERSION in include/clustray.h")
        .trim()
        .to_owned()
}

/// The first `@NAME@` template placeholder left in `text`.
fn placeholder(text: &str) -> Option<&str> {
    text.match_indices('@').find_map(|(at, _)| {
        let rest = &text[at + 1..];
        let end = rest.find('@')?;
        let name = &rest[..end];
        (!name.is_empty() && name.bytes().all(|b| b.is_ascii_uppercase() || b == b'_'))
            .then(|| &text[at..at + end + 2])
    })
}

/// The Debian multiarch triplet (`x86_64-linux-gnu`), the directory under `/usr/lib` that
/// CMake searches as `CMAKE_LIBRARY_ARCHITECTURE`.
fn multiarch() -> String {
    let triplet = run_ok(Command::new("gcc").arg("-print-multiarch"));
    let triplet = triplet.trim();
    assert!(!triplet.is_empty(), "gcc -print-multiarch printed nothing");
    triplet.to_owned()
}

/// The install locations of one layout (logical paths, without DESTDIR).
struct Layout {
    prefix: &'static str,
    /// `LIBDIR=` to pass, or None for the Makefile's default (`PREFIX/lib`).
    libdir: Option<String>,
}

impl Layout {
    fn libdir(&self) -> String {
        match &self.libdir {
            Some(l) => l.clone(),
            None => format!("{}/lib", self.prefix),
        }
    }
}

/// A temporary DESTDIR with `make install` run into it.
struct Staged {
    destdir: PathBuf,
    layout: Layout,
}

impl Staged {
    /// `destdir + path` for an absolute install path.
    fn at(&self, path: &str) -> PathBuf {
        self.destdir.join(path.trim_start_matches('/'))
    }

    fn lib_dir(&self) -> PathBuf {
        self.at(&self.layout.libdir())
    }
}

/// A fresh, empty directory under this build's target directory.
fn scratch(name: &str) -> PathBuf {
    let so = built_library();
    let mut dir = so.parent().unwrap();
    if dir.ends_with("deps") {
        dir = dir.parent().unwrap();
    }
    let dir = dir.join("install-test").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `make -C <repo> <target> DESTDIR=... PREFIX=... [LIBDIR=...] SHARED_LIB=<this build's>`,
/// isolated from install variables and make flags of the environment (`make test` runs us).
fn make(target: &str, destdir: &Path, layout: &Layout) -> String {
    let mut cmd = Command::new("make");
    cmd.arg("-C")
        .arg(root())
        .arg("--no-print-directory")
        .arg(target)
        .arg(format!("DESTDIR={}", destdir.display()))
        .arg(format!("PREFIX={}", layout.prefix))
        .arg(format!("SHARED_LIB={}", built_library().display()));
    if let Some(libdir) = &layout.libdir {
        cmd.arg(format!("LIBDIR={libdir}"));
    }
    for var in [
        "MAKEFLAGS",
        "MFLAGS",
        "MAKELEVEL",
        "LIBDIR",
        "INCLUDEDIR",
        "PKGCONFIGDIR",
        "CMAKEDIR",
        "LDCONFIG",
    ] {
        cmd.env_remove(var);
    }
    run_ok(&mut cmd)
}

fn install(name: &str, layout: Layout) -> Staged {
    let destdir = scratch(name).join("destdir");
    std::fs::create_dir_all(&destdir).unwrap();
    make("install", &destdir, &layout);
    Staged { destdir, layout }
}

/// Every file and symbolic link under `dir` (relative path -> link target, or "" for a file).
fn entries(dir: &Path) -> BTreeMap<String, String> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            let rel = path
                .strip_prefix(base)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            let meta = std::fs::symlink_metadata(&path).unwrap();
            if meta.file_type().is_symlink() {
                let target = std::fs::read_link(&path).unwrap();
                out.insert(rel, target.to_string_lossy().into_owned());
            } else if meta.is_dir() {
                walk(base, &path, out);
            } else {
                out.insert(rel, String::new());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

#[test]
fn install_writes_the_library_header_pkg_config_and_cmake_files_and_uninstall_removes_them() {
    let destdir = scratch("layout").join("destdir");
    let arch = multiarch();
    let layout = Layout {
        prefix: "/usr",
        libdir: Some(format!("/usr/lib/{arch}")),
    };
    // Files of other packages in the same directories, which uninstall must leave alone.
    let lib = format!("usr/lib/{arch}");
    let others = [
        "usr/include/other.h".to_owned(),
        format!("{lib}/libother.so"),
        format!("{lib}/pkgconfig/other.pc"),
        format!("{lib}/cmake/other/otherConfig.cmake"),
    ];
    for f in &others {
        let path = destdir.join(f);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, "not clustray's\n").unwrap();
    }
    let before = entries(&destdir);

    make("install", &destdir, &layout);
    let after = entries(&destdir);
    let version = env!("CARGO_PKG_VERSION");
    let abi = abi_version();
    let mut expected = before.clone();
    for (path, link) in [
        (format!("{lib}/libclustray.so.{version}"), String::new()),
        (
            format!("{lib}/libclustray.so.{abi}"),
            format!("libclustray.so.{version}"),
        ),
        (
            format!("{lib}/libclustray.so"),
            format!("libclustray.so.{abi}"),
        ),
        ("usr/include/clustray.h".to_owned(), String::new()),
        (format!("{lib}/pkgconfig/clustray.pc"), String::new()),
        (
            format!("{lib}/cmake/clustray/clustrayConfig.cmake"),
            String::new(),
        ),
        (
            format!("{lib}/cmake/clustray/clustrayConfigVersion.cmake"),
            String::new(),
        ),
    ] {
        expected.insert(path, link);
    }
    assert_eq!(after, expected, "install wrote other files than these");

    // The installed library is this build's, and its SONAME is the link install made.
    let installed = destdir.join(format!("{lib}/libclustray.so.{version}"));
    assert_eq!(
        std::fs::read(&installed).unwrap(),
        std::fs::read(built_library()).unwrap()
    );
    let dynamic = run_ok(Command::new("readelf").arg("-d").arg(&installed));
    assert!(
        dynamic.contains(&format!("Library soname: [libclustray.so.{abi}]")),
        "SONAME is not libclustray.so.{abi}: {dynamic}"
    );
    assert_eq!(
        std::fs::read(destdir.join("usr/include/clustray.h")).unwrap(),
        std::fs::read(root().join("include/clustray.h")).unwrap()
    );
    let pc = std::fs::read_to_string(destdir.join(format!("{lib}/pkgconfig/clustray.pc"))).unwrap();
    for line in [
        "prefix=/usr\n",
        &format!("libdir=${{prefix}}/lib/{arch}\n"),
        "includedir=${prefix}/include\n",
        &format!("Version: {version}\n"),
    ] {
        assert!(pc.contains(line), "clustray.pc lacks {line:?}:\n{pc}");
    }
    assert_eq!(placeholder(&pc), None, "in clustray.pc:\n{pc}");
    // Relocatable: the CMake files name no absolute install path.
    for f in ["clustrayConfig.cmake", "clustrayConfigVersion.cmake"] {
        let cmake =
            std::fs::read_to_string(destdir.join(format!("{lib}/cmake/clustray/{f}"))).unwrap();
        assert!(
            !cmake.contains("/usr/"),
            "{f} names an absolute path:\n{cmake}"
        );
        assert_eq!(placeholder(&cmake), None, "in {f}:\n{cmake}");
    }

    make("uninstall", &destdir, &layout);
    assert_eq!(
        entries(&destdir),
        before,
        "uninstall did not restore the files"
    );
    assert!(
        !destdir.join(format!("{lib}/cmake/clustray")).exists(),
        "uninstall left clustray's CMake package directory"
    );
    // A second uninstall finds nothing to remove and still succeeds.
    make("uninstall", &destdir, &layout);
}

/// Runs `exe args` in the repository root (for the scene paths) with `env` added; returns
/// stdout.
fn run_host(exe: &Path, args: &[&str], env: &[(&str, &Path)]) -> String {
    let mut cmd = Command::new(exe);
    cmd.args(args).current_dir(root());
    for (k, v) in env {
        cmd.env(k, v);
    }
    run_ok(&mut cmd)
}

/// `run_host` under valgrind's memcheck, or None when `CLUSTRAY_SKIP_VALGRIND` is set; a missing
/// valgrind fails (it is part of the set-up, `make deps`, as in tests/capi_cpp.rs). As in tests/capi_cpp.rs, definite leaks and memory
/// errors fail; the suppressions are reports from Embree and TBB only. `--fair-sched` keeps the
/// host's canceller thread from starving behind the render's workers.
fn run_host_under_valgrind(exe: &Path, args: &[&str], env: &[(&str, &Path)]) -> Option<String> {
    if std::env::var_os("CLUSTRAY_SKIP_VALGRIND").is_some() {
        eprintln!("valgrind not run (CLUSTRAY_SKIP_VALGRIND set)");
        return None;
    }
    assert!(have("valgrind"), "valgrind is not installed (make deps)");
    let supp = root().join("examples/cpp/valgrind.supp");
    let mut cmd = Command::new("valgrind");
    cmd.args([
        "--error-exitcode=1",
        "--fair-sched=yes",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite",
        "--show-leak-kinds=definite",
        "-q",
    ])
    .arg(format!("--suppressions={}", supp.display()))
    .arg(exe)
    .args(args)
    .current_dir(root());
    for (k, v) in env {
        cmd.env(k, v);
    }
    Some(run_ok(&mut cmd))
}

#[test]
fn cpp_host_builds_with_pkg_config_against_the_install_alone() {
    let staged = install(
        "pkg-config",
        Layout {
            prefix: "/usr/local",
            libdir: None,
        },
    );
    let pc_dir = staged.lib_dir().join("pkgconfig");
    let flags = run_ok(
        Command::new("pkg-config")
            .args(["--cflags", "--libs", "clustray"])
            .env("PKG_CONFIG_SYSROOT_DIR", &staged.destdir)
            .env("PKG_CONFIG_LIBDIR", &pc_dir)
            .env_remove("PKG_CONFIG_PATH"),
    );
    let flags: Vec<&str> = flags.split_whitespace().collect();
    assert!(flags.contains(&"-lclustray"), "{flags:?}");
    let include = format!("-I{}", staged.at("/usr/local/include").display());
    let libdir = format!("-L{}", staged.lib_dir().display());
    assert!(
        flags.contains(&include.as_str()) && flags.contains(&libdir.as_str()),
        "pkg-config flags {flags:?} do not point into the install {}",
        staged.destdir.display()
    );
    // Nothing from the source tree or the build: only the staged install.
    for f in &flags {
        if let Some(path) = f.strip_prefix("-I").or_else(|| f.strip_prefix("-L")) {
            assert!(
                Path::new(path).starts_with(&staged.destdir),
                "{f} is outside the install {}",
                staged.destdir.display()
            );
        }
    }
    let exe = staged.destdir.parent().unwrap().join("host-cpp");
    run_ok(
        Command::new("g++")
            .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pthread"])
            .arg(root().join("examples/cpp/host.cpp"))
            .arg("-o")
            .arg(&exe)
            .args(&flags),
    );
    let dynamic = run_ok(Command::new("readelf").arg("-d").arg(&exe));
    assert!(
        dynamic.contains(&format!(
            "Shared library: [libclustray.so.{}]",
            abi_version()
        )),
        "the host does not need the SONAME: {dynamic}"
    );
    let lib_dir = staged.lib_dir();
    let env = [("LD_LIBRARY_PATH", lib_dir.as_path())];
    let out = run_host(&exe, &["scenes/cornell-box.obj"], &env);
    assert!(out.contains("clustered == random == generation"), "{out}");
    assert!(out.contains("rendered 64x64"), "{out}");
    if let Some(out) = run_host_under_valgrind(&exe, &["scenes/cornell-box.obj", "--small"], &env) {
        assert!(out.contains("rendered 8x8"), "{out}");
    }
}

#[test]
fn cmake_host_finds_the_package_in_the_install_alone() {
    // The multiarch layout: CMake looks in <prefix>/lib/<arch>/cmake on Debian.
    let staged = install(
        "cmake",
        Layout {
            prefix: "/usr",
            libdir: Some(format!("/usr/lib/{}", multiarch())),
        },
    );
    let prefix = staged.at("/usr");
    let work = staged.destdir.parent().unwrap();
    let build = work.join("build");
    let configure = run_ok(
        Command::new("cmake")
            .arg("-S")
            .arg(root().join("examples/cpp"))
            .arg("-B")
            .arg(&build)
            .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display()))
            .arg("-DCMAKE_COMPILE_WARNING_AS_ERROR=ON")
            .arg("-DCMAKE_BUILD_TYPE=Release")
            .env_remove("CMAKE_PREFIX_PATH")
            .env_remove("clustray_DIR"),
    );
    let cache = std::fs::read_to_string(build.join("CMakeCache.txt")).unwrap();
    let package_dir = staged.lib_dir().join("cmake/clustray");
    assert!(
        cache.contains(&format!("clustray_DIR:PATH={}\n", package_dir.display())),
        "CMake did not find the staged package {}: {configure}",
        package_dir.display()
    );
    run_ok(
        Command::new("cmake")
            .arg("--build")
            .arg(&build)
            .env_remove("MAKEFLAGS"),
    );
    // CMake links the imported library by its path and gives the host a RUNPATH to the
    // install, so it runs without LD_LIBRARY_PATH.
    let exe = build.join("clustray-cmake-host");
    let dynamic = run_ok(Command::new("readelf").arg("-d").arg(&exe));
    assert!(
        dynamic.contains(&format!(
            "Shared library: [libclustray.so.{}]",
            abi_version()
        )) && dynamic.contains(&staged.lib_dir().display().to_string()),
        "the host does not need the SONAME from the install: {dynamic}"
    );
    let out = run_host(&exe, &[], &[]);
    assert!(out.contains("all checks passed"), "{out}");
    if let Some(out) = run_host_under_valgrind(&exe, &[], &[]) {
        assert!(out.contains("all checks passed"), "{out}");
    }

    // The version file follows Cargo's rule (0.y.z is compatible with 0.y only).
    let major: u32 = env!("CARGO_PKG_VERSION_MAJOR").parse().unwrap();
    let minor: u32 = env!("CARGO_PKG_VERSION_MINOR").parse().unwrap();
    let patch: u32 = env!("CARGO_PKG_VERSION_PATCH").parse().unwrap();
    let mut requests = vec![
        (String::new(), true),
        (format!("{major}"), true),
        (format!("{major}.{minor}"), true),
        (format!("{major}.{minor}.{patch}"), true),
        (format!("{major}.{minor}.{}", patch + 1), false),
        (format!("{major}.{}", minor + 1), false),
        (format!("{}", major + 1), false),
        (format!("{major}.{minor}...{}", major + 1), true),
        (format!("{major}.{minor}...{major}.{minor}.{patch}"), true),
        (
            format!("{major}.{minor}...<{major}.{minor}.{}", patch + 1),
            true,
        ),
    ];
    if minor > 0 {
        // An older minor version: compatible from 1.0 on, not while the major version is 0.
        requests.push((format!("{major}.{}", minor - 1), major > 0));
    }
    let probe = work.join("versions");
    std::fs::create_dir_all(&probe).unwrap();
    let mut script =
        String::from("cmake_minimum_required(VERSION 3.19)\nproject(versions LANGUAGES NONE)\n");
    for (req, _) in &requests {
        script.push_str(&format!(
            "unset(clustray_FOUND)\nunset(clustray_DIR CACHE)\n\
             find_package(clustray {req} QUIET PATHS \"{}\" NO_DEFAULT_PATH)\nmessage(\"request '{req}': ${{clustray_FOUND}}\")\n",
            package_dir.display()
        ));
    }
    std::fs::write(probe.join("CMakeLists.txt"), script).unwrap();
    let out = Command::new("cmake")
        .arg("-S")
        .arg(&probe)
        .arg("-B")
        .arg(probe.join("build"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let log = String::from_utf8_lossy(&out.stderr);
    for (req, ok) in &requests {
        let line = format!("request '{req}': {}", if *ok { "1" } else { "0" });
        assert!(log.contains(&line), "expected {line:?}:\n{log}");
    }
}
