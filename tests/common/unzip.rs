//! The shared scenes (`../shared/scenes/NAME.zip`) unpacked once for every test that uses them,
//! safely while tests run in parallel processes (nextest) or threads (cargo test): each caller
//! that finds no unpacked copy unpacks into a folder of its own and renames it into place. The
//! rename is atomic, so a reader sees either no folder or a whole one; the first rename wins and
//! the others remove their copy.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The folder holding the unpacked `../shared/scenes/{name}.zip`, unpacking it first if needed.
pub fn shared_scene_dir(name: &str) -> PathBuf {
    let zip = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/scenes")
        .join(format!("{name}.zip"));
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("shared-scenes");
    let dir = base.join(name);
    if dir.is_dir() {
        return dir;
    }
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let tmp = base.join(format!(
        ".{name}.{}.{}",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).expect("create a scene folder under the target dir");
    let out = std::process::Command::new("unzip")
        .args(["-o", "-q"])
        .arg(&zip)
        .arg("-d")
        .arg(&tmp)
        .output()
        .unwrap_or_else(|e| panic!("cannot run `unzip` for {}: {e}", zip.display()));
    assert!(
        out.status.success(),
        "unzip {} failed: {}",
        zip.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    match std::fs::rename(&tmp, &dir) {
        Ok(()) => {}
        // Another test unpacked it first: theirs is whole, ours is not needed.
        Err(_) if dir.is_dir() => {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        Err(e) => panic!("cannot move {} to {}: {e}", tmp.display(), dir.display()),
    }
    dir
}
