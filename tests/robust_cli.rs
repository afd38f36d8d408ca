//! "Nothing lost": an interrupted or failing `clustray render` leaves no output file
//! and no temporary file behind; a render too large for one pass is split into passes that give
//! the same bytes; an image whose film cannot fit in memory is refused up front.

#[path = "cli_support/mod.rs"]
mod cli_support;

use cli_support::{command as bin, cornell};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// A fresh, empty directory for one test.
fn tmpdir(name: &str) -> PathBuf {
    cli_support::tmpdir(&format!("robust_cli-{name}"))
}

/// The names of the entries of `dir` (empty when it does not exist).
fn entries(dir: &Path) -> Vec<String> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| {
                e.expect("dir entry")
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// Starts a long Cornell-box render (tens of seconds at least) writing into `out` / `exr`.
fn start_long_render(out: &Path, exr: &Path) -> Child {
    bin()
        .args(["render", &cornell(), "--width", "128", "--height", "128"])
        .args(["--spp", "65536", "--quiet"])
        .arg("--out")
        .arg(out)
        .arg("--exr")
        .arg(exr)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start clustray")
}

/// Waits up to `limit` for `child`; kills it (SIGKILL) and fails when it does not exit.
fn wait_bounded(child: &mut Child, limit: Duration) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            return st;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("clustray did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Stderr of an exited child.
fn stderr_of(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// CPU seconds `pid` has used so far (user + system, from `/proc/PID/stat`).
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name.
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Waits until the render is under way, failing if the process exits first: the Cornell box
/// loads and builds in milliseconds, so once the process has used half a CPU second its
/// passes are running, however fast or loaded the machine is.
fn let_it_render(child: &mut Child) {
    loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            panic!(
                "the render ended before it could be interrupted ({st}): {}",
                stderr_of(child)
            );
        }
        if cpu_seconds(child.id()).is_some_and(|s| s >= 0.5) {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigint_mid_render_exits_nonzero_and_writes_nothing() {
    let dir = tmpdir("sigint");
    let (png, exr) = (dir.join("out.png"), dir.join("out.exr"));
    let mut child = start_long_render(&png, &exr);
    let_it_render(&mut child);
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(kill.success(), "kill -INT failed");
    let st = wait_bounded(&mut child, Duration::from_secs(20));
    assert!(
        !st.success(),
        "an interrupted render must not exit 0 ({st})"
    );
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        // No handler: the default action ends the process by the signal itself.
        assert!(
            st.signal() == Some(2) || st.code().is_some_and(|c| c != 0),
            "unexpected status {st}"
        );
    }
    assert!(
        !png.exists() && !exr.exists(),
        "output written after SIGINT"
    );
    assert_eq!(
        entries(&dir),
        Vec::<String>::new(),
        "files left in the output directory"
    );
}

#[test]
fn output_directory_deleted_mid_render_fails_naming_the_path() {
    let base = tmpdir("deleted");
    let dir = base.join("gone");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let (png, exr) = (dir.join("out.png"), dir.join("out.exr"));
    let mut child = bin()
        .args(["render", &cornell(), "--width", "64", "--height", "64"])
        // Several seconds of rendering (pixel order does 12M rays/s here), so the directory
        // is deleted while the render runs.
        .args(["--spp", "3072", "--quiet"])
        .arg("--out")
        .arg(&png)
        .arg("--exr")
        .arg(&exr)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start clustray");
    let_it_render(&mut child);
    std::fs::remove_dir_all(&dir).expect("delete the output directory");
    let st = wait_bounded(&mut child, Duration::from_secs(600));
    let err = stderr_of(&mut child);
    assert_eq!(st.code(), Some(1), "expected exit 1, got {st}: {err}");
    assert!(
        err.contains(&png.display().to_string()),
        "the message must name {}: {err}",
        png.display()
    );
    assert!(!dir.exists(), "the deleted directory was recreated");
    assert_eq!(entries(&base), Vec::<String>::new(), "files left behind");
}

fn render(args: &[&str], out: &Path) -> Output {
    let o = bin()
        .args(["render", &cornell()])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run clustray");
    assert!(
        o.status.success(),
        "clustray render {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The pass count from the summary line `total: ... N pass(es)`.
fn passes(o: &Output) -> usize {
    let out = String::from_utf8_lossy(&o.stdout);
    out.lines()
        .find_map(|l| l.strip_suffix(" pass(es)"))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no pass count in the summary: {out}"))
}

#[test]
fn max_paths_splits_into_passes_with_identical_bytes() {
    let dir = tmpdir("passes");
    let small = |order| {
        [
            "--width", "40", "--height", "30", "--spp", "8", "--order", order,
        ]
    };
    let common = small("clustered");
    let (a, b) = (dir.join("default.png"), dir.join("split.png"));
    let one = render(&common, &a);
    let mut split_args = common.to_vec();
    split_args.extend(["--max-paths", "1000"]);
    let split = render(&split_args, &b);
    assert_eq!(passes(&one), 1);
    // 40 * 30 * 8 = 9600 paths in passes of at most 1000.
    assert!(passes(&split) >= 10, "only {} passes", passes(&split));
    let (pa, pb) = (
        std::fs::read(&a).expect("read"),
        std::fs::read(&b).expect("read"),
    );
    assert!(pa == pb, "split render differs from the one-pass render");
    // Pixel order runs many small batches in parallel: the same bytes again.
    let c = dir.join("pixel-order.png");
    render(&small("generation"), &c);
    assert!(
        std::fs::read(&c).expect("read") == pa,
        "pixel-order batches differ from the one-pass render"
    );
}

#[test]
fn film_too_large_for_memory_is_refused_up_front() {
    let dir = tmpdir("huge");
    let out = dir.join("huge.png");
    // Refused before any work: a render of this size would not end within the bound, which
    // only keeps a broken check from hanging the suite.
    let mut child = bin()
        .args([
            "render",
            &cornell(),
            "--width",
            "60000",
            "--height",
            "60000",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run clustray");
    let status = wait_bounded(&mut child, Duration::from_secs(600));
    let o = std::process::Output {
        status,
        stdout: Vec::new(),
        stderr: stderr_of(&mut child).into_bytes(),
    };
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "expected a usage error: {err}");
    assert!(
        err.contains("60000x60000") && err.contains("film") && err.contains("memory"),
        "the message must give the size and say it does not fit: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert_eq!(entries(&dir), Vec::<String>::new(), "files left behind");
}
