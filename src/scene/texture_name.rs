//! Where a texture file named in a material library is found: the one rule for every loader.
//!
//! Scene files are often written on Windows, whose file systems ignore letter case and whose
//! paths use `\`: an MTL may name `Textures\SP_LUK.JPG` for `textures/sp_luk.JPG` on disk (McGuire's
//! Sponza does so for 9 of its 12 colour maps). The name is tried, in order:
//! 1. as written, relative to the material library's folder (absolute names stay absolute);
//! 2. with `\` read as `/`;
//! 3. with every component of that path matched regardless of letter case;
//! 4. its base name beside the material library, exactly, then regardless of case.
//!
//! A file found only by ignoring case is used with a warning naming the file used
//! ([`TextureFile::case_differs`]); among several files that differ only in case, the first in
//! byte order of their names is taken, so the choice never depends on the directory's order.

use std::path::{Component, Path, PathBuf};

/// The file a texture name resolved to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextureFile {
    /// The path to open: the file found, or the name as written (relative to the library's
    /// folder) when nothing was found, so the error names what was asked for.
    pub path: PathBuf,
    /// True when the file was found only by ignoring letter case.
    pub case_differs: bool,
}

/// Resolves texture name `name` written in a material library in folder `dir` (rules above).
pub fn find_texture(dir: &Path, name: &str) -> TextureFile {
    let written = dir.join(name);
    let slashed = name.replace('\\', "/");
    let exact = |p: PathBuf| {
        p.is_file().then_some(TextureFile {
            path: p,
            case_differs: false,
        })
    };
    let folded = |p: Option<PathBuf>| {
        p.map(|path| TextureFile {
            path,
            case_differs: true,
        })
    };
    let base = Path::new(&slashed).file_name().map(PathBuf::from);
    exact(written.clone())
        .or_else(|| exact(dir.join(&slashed)))
        .or_else(|| folded(walk_ignoring_case(dir, Path::new(&slashed))))
        .or_else(|| base.as_ref().and_then(|b| exact(dir.join(b))))
        .or_else(|| folded(base.as_ref().and_then(|b| walk_ignoring_case(dir, b))))
        .unwrap_or(TextureFile {
            path: written,
            case_differs: false,
        })
}

/// `rel` (or an absolute path) followed from `dir` one component at a time, each matched to a
/// directory entry regardless of ASCII and Unicode letter case; the regular file reached, if any.
fn walk_ignoring_case(dir: &Path, rel: &Path) -> Option<PathBuf> {
    let mut at = if rel.is_absolute() {
        PathBuf::from("/")
    } else {
        dir.to_path_buf()
    };
    for c in rel.components() {
        match c {
            Component::RootDir | Component::Prefix(_) | Component::CurDir => {}
            Component::ParentDir => at.push(".."),
            Component::Normal(part) => {
                let exact = at.join(part);
                if exact.exists() {
                    at = exact;
                    continue;
                }
                let want = part.to_string_lossy().to_lowercase();
                let mut matches: Vec<PathBuf> = std::fs::read_dir(&at)
                    .ok()?
                    .filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().to_lowercase() == want)
                    .map(|e| e.path())
                    .collect();
                matches.sort();
                at = matches.into_iter().next()?;
            }
        }
    }
    at.is_file().then_some(at)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(name: &str, files: &[&str]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "clustray-texture-name-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        for f in files {
            let p = dir.join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, b"x").unwrap();
        }
        dir
    }

    #[test]
    fn exact_names_win_and_are_not_flagged() {
        let d = tree("exact", &["tex/a.png", "tex/A.PNG"]);
        let f = find_texture(&d, "tex/A.PNG");
        assert_eq!(f.path, d.join("tex/A.PNG"));
        assert!(!f.case_differs);
        let f = find_texture(&d, "tex\\a.png");
        assert_eq!(f.path, d.join("tex/a.png"));
        assert!(!f.case_differs);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn windows_names_in_another_case_are_found_and_flagged() {
        let d = tree("case", &["textures/sp_luk.JPG", "Maps/Sub/Bump.tga"]);
        let f = find_texture(&d, "TEXTURES\\SP_LUK.JPG");
        assert_eq!(f.path, d.join("textures/sp_luk.JPG"));
        assert!(f.case_differs);
        let f = find_texture(&d, "maps/sub/BUMP.TGA");
        assert_eq!(f.path, d.join("Maps/Sub/Bump.tga"));
        assert!(f.case_differs);
        // The base name beside the library, in another case, when the folder is wrong.
        let d2 = tree("base", &["Wall.png"]);
        let f = find_texture(&d2, "C:\\art\\wall.PNG");
        assert_eq!(f.path, d2.join("Wall.png"));
        assert!(f.case_differs);
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&d2).unwrap();
    }

    #[test]
    fn among_names_differing_only_in_case_the_first_in_byte_order_is_taken() {
        let d = tree("tie", &["b.PNG", "b.png"]);
        let f = find_texture(&d, "B.png");
        assert_eq!(f.path, d.join("b.PNG"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_file_keeps_the_name_as_written() {
        let d = tree("missing", &["other.png"]);
        let f = find_texture(&d, "sub\\none.png");
        assert_eq!(f.path, d.join("sub\\none.png"));
        assert!(!f.case_differs);
        // A directory is not a texture, whatever its case.
        std::fs::create_dir_all(d.join("Dir.png")).unwrap();
        assert!(!find_texture(&d, "dir.png").path.is_file());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
