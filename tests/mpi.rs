//! `mpirun -np N clustray render|bench` (the `mpi` feature): the files are byte-identical to
//! one process's for any rank and thread count, failures are reported once or stop the job
//! without output, and the C library has no MPI in it.
#![cfg(feature = "mpi")]

#[path = "capi_support/mod.rs"]
mod capi_support;
#[path = "cli_support/mod.rs"]
mod cli_support;
mod common;

use cli_support::{cornell, tmpdir};
use std::io::Read;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_clustray");

/// `clustray ARGS` in one process.
fn one(args: &[String], envs: &[(&str, &str)]) -> Output {
    Command::new(BIN)
        .args(args)
        .envs(envs.iter().copied())
        .output()
        .expect("run clustray")
}

/// How long one `mpirun` of this suite may take (they take seconds); past it the job is killed
/// and the test fails with what the processes were doing, instead of hanging CI.
const MPIRUN_DEADLINE: Duration = Duration::from_secs(120);

/// `mpirun -np N clustray ARGS` as CI runs it (as root, more ranks than cores allowed); a job
/// past [`MPIRUN_DEADLINE`] is killed with all its ranks and fails the test.
fn mpirun(np: usize, args: &[String], envs: &[(&str, &str)]) -> Output {
    let mut child = Command::new("mpirun")
        .args([
            "--allow-run-as-root",
            "--oversubscribe",
            // One machine: shared memory between the ranks. OpenMPI 5 (Debian 13) otherwise also
            // opens its TCP transport, finds no interface pair but loopback, and says so on
            // stderr in lines that interleave with the ranks' own.
            "--mca",
            "btl",
            "^tcp",
            "-np",
            &np.to_string(),
        ])
        .arg(BIN)
        .args(args)
        .envs(envs.iter().copied())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mpirun (Debian's openmpi-bin, installed by `make deps`) must be on PATH");
    // Drain the pipes while waiting, so a chatty job cannot block on a full pipe.
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait for mpirun") {
            break st;
        }
        if start.elapsed() > MPIRUN_DEADLINE {
            let tree = process_tree(child.id());
            // mpirun, told to stop, stops its ranks; whatever is left is killed.
            let _ = Command::new("kill").arg(child.id().to_string()).status();
            std::thread::sleep(Duration::from_secs(2));
            for line in tree.lines() {
                if let Some(pid) = line.split_whitespace().next() {
                    let _ = Command::new("kill").args(["-KILL", pid]).output();
                }
            }
            let _ = child.wait();
            let err = String::from_utf8_lossy(&err.join().unwrap_or_default()).into_owned();
            panic!(
                "mpirun -np {np} {args:?} ran past {MPIRUN_DEADLINE:?}; its processes:\n{tree}\n\
                 stderr so far:\n{err}"
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // Debian 13's mpirun (OpenMPI 5, PRRTE) writes one NUL byte of its own to stderr when a
    // rank aborts; measured with the ranks' stderr sent to files, which held none. It lands
    // anywhere, the start of a rank's line included, so it is dropped here.
    let mut stderr = err.join().unwrap_or_default();
    stderr.retain(|&b| b != 0);
    Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr,
    }
}

/// `pid` and its descendants, one `ps` line each (pid, ppid, state, wait channel, age, command).
fn process_tree(pid: u32) -> String {
    let ps = Command::new("ps")
        .args(["-e", "-o", "pid=,ppid=,stat=,wchan:24=,etime=,args="])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let rows: Vec<(u32, u32, &str)> = ps
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            Some((f.next()?.parse().ok()?, f.next()?.parse().ok()?, l))
        })
        .collect();
    let mut family = vec![pid];
    let mut i = 0;
    while i < family.len() {
        let p = family[i];
        family.extend(rows.iter().filter(|r| r.1 == p).map(|r| r.0));
        i += 1;
    }
    rows.iter()
        .filter(|r| family.contains(&r.0))
        .map(|r| format!("{}\n", r.2))
        .collect()
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// A render of the Cornell box (48x40: edge tiles are partial) into `dir/TAG.png|exr`.
fn render_args(dir: &Path, tag: &str, extra: &[&str]) -> Vec<String> {
    let mut a = strings(&[
        "render",
        &cornell(),
        "--width",
        "48",
        "--height",
        "40",
        "--spp",
        "3",
        "--seed",
        "7",
        "--quiet",
    ]);
    a.extend([
        "--out".into(),
        dir.join(format!("{tag}.png")).display().to_string(),
    ]);
    a.extend([
        "--exr".into(),
        dir.join(format!("{tag}.exr")).display().to_string(),
    ]);
    a.extend(strings(extra));
    a
}

fn files(dir: &Path, tag: &str) -> (Vec<u8>, Vec<u8>) {
    let read = |ext: &str| {
        let p = dir.join(format!("{tag}.{ext}"));
        std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    (read("png"), read("exr"))
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Lines of `text` that start with `prefix`.
fn lines_with<'a>(text: &'a str, prefix: &str) -> Vec<&'a str> {
    text.lines().filter(|l| l.starts_with(prefix)).collect()
}

/// Writes a small Radiance HDR environment map (a bright band across the top rows).
fn write_hdr(path: &Path) {
    let (w, h) = (8, 4);
    let px: Vec<image::Rgb<f32>> = (0..w * h)
        .map(|k| {
            image::Rgb(if k / w == 0 {
                [4.0, 2.0, 1.0]
            } else {
                [0.25, 0.5, 0.5]
            })
        })
        .collect();
    let f = std::fs::File::create(path).unwrap();
    image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(f))
        .encode(&px, w, h)
        .unwrap();
}

/// Backend, ray order, scene flags, and the runs: ranks and extra flags.
type Case<'a> = (&'a str, &'a str, Vec<&'a str>, Vec<(usize, Vec<&'a str>)>);

/// Every ray order, both schedules, several rank, thread and unit counts, the scene read by
/// every rank or broadcast (with an environment map and a sun): the PNG and the EXR are the
/// one-process files byte for byte.
#[test]
fn two_and_three_ranks_write_the_one_process_files() {
    let dir = tmpdir("mpi_identical");
    let hdr = dir.join("sky.hdr");
    write_hdr(&hdr);
    let hdr = hdr.display().to_string();
    let sky = [
        "--envmap",
        &hdr,
        "--envmap-rotate",
        "30",
        "--sun",
        "1,2,-1",
        "--sun-angle",
        "2",
    ];
    let cases: Vec<Case> = vec![
        (
            "embree",
            "generation",
            vec![],
            vec![
                (2, vec![]),
                (3, vec!["--schedule", "static", "--threads", "1"]),
            ],
        ),
        (
            "embree",
            "random",
            vec![],
            vec![(3, vec!["--unit-tiles", "1", "--threads", "2"])],
        ),
        (
            "bvh",
            "clustered",
            vec![],
            vec![
                (
                    2,
                    vec![
                        "--broadcast-scene",
                        "--schedule",
                        "static",
                        "--unit-tiles",
                        "2",
                    ],
                ),
                (3, vec!["--broadcast-scene", "--max-paths", "1000"]),
            ],
        ),
        (
            "embree",
            "auto",
            sky.to_vec(),
            vec![
                (2, vec!["--broadcast-scene", "--unit-tiles", "1"]),
                (3, vec![]),
            ],
        ),
    ];
    for (backend, order, scene_flags, runs) in cases {
        let base_tag = format!("{backend}-{order}-one");
        let mut common = vec!["--backend", backend, "--order", order];
        common.extend(scene_flags.iter().copied());
        ok(
            &one(&render_args(&dir, &base_tag, &common), &[]),
            "one process",
        );
        let base = files(&dir, &base_tag);
        if !scene_flags.is_empty() {
            // The sky shows: a rank rendering without it would not match.
            let plain = format!("{backend}-{order}-nosky");
            let flags = ["--backend", backend, "--order", order];
            ok(&one(&render_args(&dir, &plain, &flags), &[]), "one process");
            assert!(files(&dir, &plain).1 != base.1, "the sky changes nothing");
        }
        for (np, extra) in runs {
            let tag = format!(
                "{backend}-{order}-np{np}-{}",
                extra.join("").replace('-', "")
            );
            let mut flags = common.clone();
            flags.extend(extra.iter().copied());
            let out = mpirun(np, &render_args(&dir, &tag, &flags), &[]);
            ok(&out, &format!("mpirun -np {np} {flags:?}"));
            let got = files(&dir, &tag);
            assert!(got.0 == base.0, "{tag}: the PNG differs from one process's");
            assert!(got.1 == base.1, "{tag}: the EXR differs from one process's");
        }
    }
}

/// Photon caustics: every rank traces the same photon passes (deterministic), so 2 and 3
/// ranks (dynamic units, one and two threads, the scene broadcast) write the one-process files
/// byte for byte, and the photons do change the image.
#[test]
fn photon_caustics_are_byte_identical_across_ranks() {
    let dir = tmpdir("mpi_photons");
    let scene = common::unzip::shared_scene_dir("CornellBox")
        .join("CornellBox-Sphere.obj")
        .display()
        .to_string();
    let args = |tag: &str, extra: &[&str]| {
        let mut a = strings(&[
            "render", &scene, "--width", "40", "--height", "32", "--spp", "3", "--quiet",
        ]);
        a.extend([
            "--out".into(),
            dir.join(format!("{tag}.png")).display().to_string(),
        ]);
        a.extend([
            "--exr".into(),
            dir.join(format!("{tag}.exr")).display().to_string(),
        ]);
        a.extend(strings(extra));
        a
    };
    let photons = [
        "--caustics",
        "photons",
        "--photons",
        "6000",
        "--order",
        "clustered",
    ];
    ok(&one(&args("one", &photons), &[]), "one process");
    ok(
        &one(&args("paths", &["--order", "clustered"]), &[]),
        "one process, paths",
    );
    let base = files(&dir, "one");
    assert!(files(&dir, "paths").1 != base.1, "photons change nothing");
    for (np, extra) in [
        (2, vec!["--unit-tiles", "1", "--threads", "1"]),
        (3, vec!["--broadcast-scene", "--threads", "2"]),
    ] {
        let tag = format!("np{np}");
        let mut flags = photons.to_vec();
        flags.extend(extra.iter().copied());
        let out = mpirun(np, &args(&tag, &flags), &[]);
        ok(&out, &format!("mpirun -np {np} {flags:?}"));
        let got = files(&dir, &tag);
        assert!(got.0 == base.0, "{tag}: the PNG differs from one process's");
        assert!(got.1 == base.1, "{tag}: the EXR differs from one process's");
    }
}

/// The textured Cornell box (a colour map and an alpha-cut leaf) sent by rank 0 to ranks that
/// do not read the files (`--broadcast-scene`), on both backends: the images, UVs and alpha
/// mask reach every rank, so the files are the one-process files byte for byte.
#[test]
fn broadcast_scene_carries_textures_and_alpha() {
    let dir = tmpdir("mpi_textured");
    let scene = common::root().join("scenes/cornell-textured.obj");
    for backend in ["embree", "bvh"] {
        let args = |tag: &str, extra: &[&str]| {
            let mut a = render_args(&dir, tag, &["--backend", backend]);
            a[1] = scene.display().to_string();
            a.extend(strings(extra));
            a
        };
        let base_tag = format!("{backend}-one");
        ok(&one(&args(&base_tag, &[]), &[]), "one process");
        let tag = format!("{backend}-np2");
        let out = mpirun(
            2,
            &args(&tag, &["--broadcast-scene", "--unit-tiles", "1"]),
            &[],
        );
        ok(&out, &format!("mpirun -np 2 --broadcast-scene ({backend})"));
        let (base, got) = (files(&dir, &base_tag), files(&dir, &tag));
        assert!(got.0 == base.0, "{tag}: the PNG differs from one process's");
        assert!(got.1 == base.1, "{tag}: the EXR differs from one process's");
    }
}

#[test]
fn summary_and_warnings_come_once() {
    let dir = tmpdir("mpi_once");
    // A scene with load warnings: its material library is missing.
    let obj = dir.join("quad.obj");
    std::fs::write(
        &obj,
        "mtllib missing.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n",
    )
    .unwrap();
    let args = |tag: &str| {
        let mut a = strings(&["render", &obj.display().to_string(), "--width", "20"]);
        a.extend(strings(&["--height", "20", "--spp", "1"]));
        a.extend([
            "--out".into(),
            dir.join(format!("{tag}.png")).display().to_string(),
        ]);
        a
    };
    let single = one(&args("one"), &[]);
    ok(&single, "one process");
    let out = mpirun(3, &args("three"), &[]);
    ok(&out, "mpirun -np 3");
    let (single_err, err) = (stderr(&single), stderr(&out));
    let warnings = lines_with(&single_err, "clustray: warning:");
    assert!(!warnings.is_empty(), "the scene was meant to warn");
    assert_eq!(lines_with(&err, "clustray: warning:"), warnings);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(lines_with(&stdout, "rendered ").len(), 1, "{stdout}");
    assert_eq!(lines_with(&stdout, "3 ranks, ").len(), 1, "{stdout}");
    assert_eq!(files_named(&dir, "three.png"), 1);
}

fn files_named(dir: &Path, name: &str) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name() == name)
        .count()
}

/// Bad input is reported once, by rank 0, as one process reports it, with its exit status.
#[test]
fn bad_flags_and_scenes_are_reported_once_with_the_one_process_status() {
    let dir = tmpdir("mpi_bad");
    let garbage = dir.join("bad.obj");
    std::fs::write(&garbage, "v 0 0 0\nv 1 0 0\nv 0 1 nan\nf 1 2 3\n").unwrap();
    let out_png = dir.join("out.png").display().to_string();
    let cases: Vec<Vec<String>> = vec![
        strings(&["render", &cornell(), "--spp", "0", "--out", &out_png]),
        strings(&["render", &cornell(), "--no-such-flag"]),
        strings(&["render", &cornell(), "--unit-tiles", "99999"]),
        strings(&["render", "/no/such/scene.obj", "--out", &out_png]),
        strings(&["render", &garbage.display().to_string(), "--out", &out_png]),
        strings(&["render", &cornell(), "--out", "/no/such/dir/x.png"]),
        strings(&["render", &cornell(), "--broadcast-scene", "--threads", "0"]),
        strings(&["bench", &cornell(), "--reps", "0"]),
    ];
    for args in cases {
        let single = one(&args, &[]);
        let out = mpirun(3, &args, &[]);
        let (s1, s3) = (stderr(&single), stderr(&out));
        let code = single.status.code();
        assert!(
            code == Some(1) || code == Some(2),
            "{args:?}: {code:?} {s1}"
        );
        assert_eq!(out.status.code(), code, "{args:?}: status differs:\n{s3}");
        // Every line one process printed, printed once; no other line of ours.
        for line in s1.lines().filter(|l| !l.trim().is_empty()) {
            let n = s3.lines().filter(|l| *l == line).count();
            assert_eq!(n, 1, "{args:?}: '{line}' printed {n} times:\n{s3}");
        }
        for line in lines_with(&s3, "clustray") {
            assert!(s1.lines().any(|l| l == line), "{args:?}: extra '{line}'");
        }
    }
    // Refused under mpirun only (one process runs it), as a bad parameter.
    let args = strings(&["bench", &cornell(), "--render"]);
    let out = mpirun(2, &args, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(
        lines_with(&stderr(&out), "clustray: error: --render").len(),
        1
    );
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "only bad.obj");
}

/// A rank that fails mid-render stops the job with its message; nothing is written.
#[test]
fn a_rank_failing_mid_render_aborts_without_output() {
    for (np, fail_rank, schedule) in [(3, "1", "dynamic"), (2, "0", "static"), (3, "2", "static")] {
        let dir = tmpdir(&format!("mpi_fail_{np}_{fail_rank}"));
        let args = render_args(&dir, "out", &["--schedule", schedule, "--unit-tiles", "1"]);
        let out = mpirun(np, &args, &[("CLUSTRAY_MPI_FAIL_RANK", fail_rank)]);
        let err = stderr(&out);
        assert!(!out.status.success(), "the job succeeded: {err}");
        let expected = if fail_rank == "0" {
            "clustray: error: simulated failure".to_string()
        } else {
            format!("clustray: error: rank {fail_rank}: simulated failure")
        };
        assert_eq!(
            err.lines().filter(|l| l.starts_with(&expected)).count(),
            1,
            "np {np}, rank {fail_rank}:\n{err}"
        );
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(left.is_empty(), "files left behind: {left:?}");
    }
    // Without mpirun the hook does nothing: one process renders as usual.
    let dir = tmpdir("mpi_fail_one");
    let out = one(
        &render_args(&dir, "out", &[]),
        &[("CLUSTRAY_MPI_FAIL_RANK", "0")],
    );
    ok(&out, "one process with the hook set");
}

#[test]
fn bench_shares_the_streams_and_reports_ranks_and_aggregate() {
    let dir = tmpdir("mpi_bench");
    let json = dir.join("bench.json");
    let mut args = strings(&[
        "bench",
        &cornell(),
        "--rays",
        "40000",
        "--reps",
        "1",
        "--threads",
        "1",
        "--only",
        "clustered,embree,single",
        "--no-count",
        "--quiet",
        "--out",
    ]);
    args.push(json.display().to_string());
    ok(&one(&args, &[]), "one process bench");
    let single: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(
        single.get("ranks").is_none(),
        "one process has no per-rank rows"
    );
    let out = mpirun(2, &args, &[]);
    ok(&out, "mpirun -np 2 bench");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ranks = v["ranks"].as_array().expect("per-rank rows");
    assert_eq!(ranks.len(), 2);
    let shares: Vec<u64> = ranks.iter().map(|r| r["rays"].as_u64().unwrap()).collect();
    // The shares add up to the one-process streams, split about evenly.
    assert_eq!(shares.iter().sum::<u64>(), single["rays"].as_u64().unwrap());
    assert_eq!(v["rays"], single["rays"]);
    assert!(shares[0].abs_diff(shares[1]) <= 4, "{shares:?}");
    let agg = v["results"][0]["mrays_per_s"].as_f64().unwrap();
    let per: Vec<f64> = ranks
        .iter()
        .map(|r| r["results"][0]["mrays_per_s"].as_f64().unwrap())
        .collect();
    assert!(per.iter().all(|&m| m > 0.0), "{per:?}");
    // All rays over the slowest rank's time: at most the sum of the ranks' rates.
    assert!(
        agg > 0.0 && agg <= per.iter().sum::<f64>() * 1.0001,
        "{agg} vs {per:?}"
    );
    // The table, as one process prints it, once, with the per-rank rows.
    let table = String::from_utf8_lossy(&out.stdout);
    assert_eq!(lines_with(&table, "backend mode").len(), 1, "{table}");
    assert_eq!(lines_with(&table, "2 ranks; ").len(), 1, "{table}");
}

/// The C library never links MPI: only the command-line program uses it.
#[test]
fn the_c_library_has_no_mpi() {
    let so = capi_support::built_library();
    let dynamic = Command::new("readelf")
        .arg("-dW")
        .arg(&so)
        .output()
        .unwrap();
    let dynamic = String::from_utf8_lossy(&dynamic.stdout);
    assert!(dynamic.contains("NEEDED"), "readelf -d gave {dynamic}");
    assert!(!dynamic.contains("libmpi"), "{}: {dynamic}", so.display());
    let syms = Command::new("nm").args(["-D"]).arg(&so).output().unwrap();
    let syms = String::from_utf8_lossy(&syms.stdout);
    assert!(syms.contains("clustray_"), "nm -D gave no clustray symbols");
    assert!(
        !syms
            .lines()
            .any(|l| l.contains(" MPI_") || l.contains("ompi_")),
        "MPI symbols in {}",
        so.display()
    );
    // The program does link it.
    let exe = Command::new("readelf")
        .arg("-dW")
        .arg(BIN)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&exe.stdout).contains("libmpi"));
}
