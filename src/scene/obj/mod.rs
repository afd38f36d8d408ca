//! Wavefront OBJ parsing, in parallel, with the input policy of the README ("Scene input").
//!
//! The file is cut into chunks at line boundaries (never inside a `\` continuation) and read
//! in two parallel passes with a sequential fix-up between them:
//!
//! 1. [`chunk`]: each chunk's statements are read with their (chunk) line numbers: vertices
//!    parsed and checked, faces kept for later, problems grouped by kind;
//! 2. the chunks' vertex and line counts give each chunk its starting counts and line, the
//!    material in effect at its start and the global names of its materials;
//! 3. [`faces`]: each chunk's faces are checked against the vertices defined before them,
//!    triangulated ([`triangulate`]: convex polygons fanned, concave ones ear-clipped), their
//!    zero-area triangles dropped;
//! 4. the problems of all chunks are merged in file order into what a single pass would have
//!    found ([`problems`]), and [`vertices`] makes one indexed mesh: a vertex is a distinct
//!    (position, texture coordinate, normal) combination of the triangles' corners.
//!
//! Strict problems (bad numbers, non-finite or enormous coordinates, zero or out-of-range
//! indices, binary garbage) are errors naming `file:line` and the token, or, in lenient mode,
//! skipped lines/faces with one warning per kind; a skipped vertex is replaced by a zero
//! placeholder that no kept face uses, so the numbering of the rest of the file holds.
//! Everything else (non-UTF-8 bytes, short faces, unsupported statements, degenerate
//! triangles) is a warning; `l` and `p` statements are dropped silently (counted, for the
//! error of a file with no faces). MTL files are read by [`mtl`].

pub(crate) mod chunk;
pub(crate) mod faces;
pub(crate) mod lines;
pub(crate) mod mtl;
pub(crate) mod problems;
pub(crate) mod triangulate;
pub(crate) mod vertices;

use super::{Mesh, ParseError, SceneError, Warning, WarningKind};
use chunk::{parse_chunk, Chunk, NO_MATERIAL};
use faces::{resolve, Context, Start, Tris, FACE_KINDS, SKIPPED_VERTEX};
use problems::{interleave, Problems, LIST_LINES};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// Bytes per chunk of the parallel parse (about a thousand chunks for a gigabyte).
pub(crate) const CHUNK_BYTES: usize = 1 << 20;

/// An OBJ file read into one mesh.
#[derive(Debug)]
pub(crate) struct ObjParse {
    /// The mesh; `material_ids` are indices into `materials` (or [`NO_MATERIAL`]).
    pub mesh: Mesh,
    /// The distinct `usemtl` names with the first line using each.
    pub materials: Vec<(String, usize)>,
    /// `mtllib` arguments with their line.
    pub mtllibs: Vec<(String, usize)>,
    /// Warnings, in file order of their kinds.
    pub warnings: Vec<Warning>,
    /// `l` and `p` statements dropped.
    pub lines_points: u64,
    /// Faces skipped as bad (lenient mode).
    pub faces_skipped: u64,
    /// The first bad line and its problem (lenient mode).
    pub first_problem: Option<(usize, String)>,
    /// Zero-area triangles dropped, per `materials` index (or [`NO_MATERIAL`]).
    pub degenerate: Vec<(u32, u64)>,
    /// Triangles whose area overflows f32.
    pub huge_area: u64,
}

impl ObjParse {
    /// All zero-area triangles dropped.
    pub fn degenerate_total(&self) -> u64 {
        self.degenerate.iter().map(|(_, n)| n).sum()
    }
}

/// Parses OBJ bytes (see the module docs). `max_triangles` bounds the triangles accepted;
/// passing it is an error at the line where it is passed.
pub(crate) fn parse_obj(
    path: &Path,
    bytes: &[u8],
    lenient: bool,
    max_triangles: u64,
) -> Result<ObjParse, SceneError> {
    parse_obj_chunked(path, bytes, lenient, max_triangles, CHUNK_BYTES)
}

/// [`parse_obj`] with chunks of about `chunk_bytes` (any size gives the same result).
pub(crate) fn parse_obj_chunked(
    path: &Path,
    bytes: &[u8],
    lenient: bool,
    max_triangles: u64,
    chunk_bytes: usize,
) -> Result<ObjParse, SceneError> {
    let body = lines::strip_bom(path, bytes)?;
    let sep = lines::separator(body);
    let cuts = chunk::boundaries(body, sep, body.len() / chunk_bytes.max(1));
    let chunks: Vec<Chunk> = cuts
        .par_windows(2)
        .map(|w| parse_chunk(&body[w[0]..w[1]], sep))
        .collect();

    // Where each chunk starts; the file's positions and skipped vertices.
    let mut starts = Vec::with_capacity(chunks.len());
    let mut at = Start {
        material: NO_MATERIAL,
        ..Start::default()
    };
    let mut names: Vec<(String, usize)> = Vec::new();
    let mut name_ids: HashMap<String, u32> = HashMap::new();
    let mut chunk_names: Vec<Vec<u32>> = Vec::with_capacity(chunks.len());
    for c in &chunks {
        starts.push(at);
        let ids: Vec<u32> = c
            .mat_names
            .iter()
            .map(|(n, l)| {
                *name_ids.entry(n.clone()).or_insert_with(|| {
                    names.push((n.clone(), at.line + l));
                    names.len() as u32 - 1
                })
            })
            .collect();
        if let Some(&(_, m)) = c.switches.last() {
            at.material = if m == NO_MATERIAL {
                NO_MATERIAL
            } else {
                ids[m as usize]
            };
        }
        chunk_names.push(ids);
        at.counts[0] += c.positions.len();
        at.counts[1] += c.uvs.len();
        at.counts[2] += c.normals.len();
        at.line += c.lines;
    }
    let totals = at.counts;
    if totals.iter().any(|&n| n >= u32::MAX as usize) {
        return Err(SceneError::TooLarge {
            path: path.to_path_buf(),
            line: None,
            message: format!(
                "{} vertices, {} texture coordinates, {} normals; at most {} of each",
                totals[0],
                totals[1],
                totals[2],
                u32::MAX - 1
            ),
        });
    }
    let positions = concat(&chunks, |c| &c.positions);
    let bad: Option<Vec<bool>> = chunks.iter().any(|c| !c.bad.is_empty()).then(|| {
        let mut b = vec![false; positions.len()];
        for (c, s) in chunks.iter().zip(&starts) {
            for &i in &c.bad {
                b[s.counts[0] + i as usize] = true;
            }
        }
        b
    });
    let ctx = Context {
        positions: &positions,
        bad: bad.as_deref(),
    };

    // The triangle limit, counted face by face only when the bound says it may be passed.
    let bound: u64 = chunks.iter().map(|c| c.tri_bound).sum();
    if bound > max_triangles {
        let mut total = 0u64;
        for ((c, s), ids) in chunks.iter().zip(&starts).zip(&chunk_names) {
            let t = resolve(c, &ctx, s, ids, Some(max_triangles - total));
            if let Some(line) = t.over_budget {
                return Err(SceneError::TooLarge {
                    path: path.to_path_buf(),
                    line: Some(s.line + line),
                    message: format!(
                        "more than {max_triangles} triangles by this line; the limit \
                         comes from the memory available (about 200 bytes per triangle)"
                    ),
                });
            }
            total += t.triangles;
        }
    }
    let tris: Vec<Tris> = chunks
        .par_iter()
        .zip(starts.par_iter())
        .zip(chunk_names.par_iter())
        .map(|((c, s), ids)| {
            let mut t = resolve(c, &ctx, s, ids, None);
            t.finish();
            t
        })
        .collect();

    // Problems in file order.
    let mut strict = Problems::default();
    let mut notes = Problems::default();
    let mut unsupported = Problems::default();
    let (mut latin1, mut latin1_first) = (0usize, 0usize);
    for ((c, t), s) in chunks.iter().zip(&tris).zip(&starts) {
        strict.absorb(interleave(&[&c.strict, &t.strict]), s.line);
        notes.absorb(interleave(&[&c.notes, &t.notes]), s.line);
        unsupported.absorb(&c.unsupported.groups, s.line);
        if c.latin1 > 0 && latin1 == 0 {
            latin1_first = s.line + c.latin1_first;
        }
        latin1 += c.latin1;
    }
    let faces_skipped = strict
        .groups
        .iter()
        .filter(|g| FACE_KINDS.contains(&g.kind.as_str()))
        .map(|g| g.count)
        .sum();
    let first_problem = strict.first().cloned();
    if strict.total() > 0 && !lenient {
        return Err(strict_error(path, strict));
    }
    let mut warnings = strict.warnings(path, " skipped (faces using a skipped vertex are dropped)");
    if latin1 > 0 {
        warnings.push(Warning::new(
            WarningKind::NotUtf8,
            path,
            Some(latin1_first),
            format!(
                "{latin1} line{} not valid UTF-8; read as Latin-1",
                if latin1 == 1 { " is" } else { "s are" }
            ),
        ));
    }
    warnings.extend(notes.warnings(path, ""));
    warnings.extend(unsupported.warnings(path, ""));

    let mut degenerate: Vec<(u32, u64)> = Vec::new();
    for t in &tris {
        for &(m, n) in &t.degenerate {
            match degenerate.iter_mut().find(|(k, _)| *k == m) {
                Some((_, k)) => *k += n,
                None => degenerate.push((m, n)),
            }
        }
    }
    let huge_area = tris.iter().map(|t| t.huge_area).sum();
    let uvs = concat(&chunks, |c| &c.uvs);
    let normals = concat(&chunks, |c| &c.normals);
    let mesh = vertices::index_mesh(&tris, &positions, &uvs, &normals);
    Ok(ObjParse {
        mesh,
        materials: names,
        mtllibs: chunks
            .iter()
            .zip(&starts)
            .flat_map(|(c, s)| c.mtllibs.iter().map(|(n, l)| (n.clone(), s.line + l)))
            .collect(),
        warnings,
        lines_points: chunks.iter().map(|c| c.lines_points).sum(),
        faces_skipped,
        first_problem,
        degenerate,
        huge_area,
    })
}

/// The chunks' `field` arrays, concatenated.
fn concat<T: Copy + Send + Sync>(chunks: &[Chunk], field: impl Fn(&Chunk) -> &Vec<T>) -> Vec<T> {
    let n = chunks.iter().map(|c| field(c).len()).sum();
    let mut out = Vec::with_capacity(n);
    for c in chunks {
        out.extend_from_slice(field(c));
    }
    out
}

/// The strict-mode error: the first bad line, and the next few other bad lines.
fn strict_error(path: &Path, mut strict: Problems) -> SceneError {
    // Faces that are only bad because they use a bad vertex are not worth listing.
    strict.remove(SKIPPED_VERTEX);
    let (line, message) = strict.first().cloned().unwrap_or((0, String::new()));
    let more = strict.total().saturating_sub(1);
    let message = if more > 0 {
        let lines: Vec<String> = strict
            .groups
            .iter()
            .flat_map(|g| g.first.iter().map(|(l, _)| *l))
            .filter(|&l| l != line)
            .take(LIST_LINES)
            .map(|l| l.to_string())
            .collect();
        format!(
            "{message} (and {more} more bad line{}: {}{}; lenient loading skips them)",
            if more == 1 { "" } else { "s" },
            lines.join(", "),
            if more as usize > lines.len() {
                ", ..."
            } else {
                ""
            }
        )
    } else {
        message
    };
    SceneError::Parse(ParseError {
        path: path.to_path_buf(),
        line: Some(line),
        message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// Everything a parse produces, as text (meshes compared bit for bit through `Debug`).
    fn outcome(path: &Path, bytes: &[u8], lenient: bool, limit: u64, chunk: usize) -> String {
        match parse_obj_chunked(path, bytes, lenient, limit, chunk) {
            Ok(p) => format!("{p:?}"),
            Err(e) => format!("error: {e}"),
        }
    }

    /// A file with everything that crosses chunk boundaries: relative indices reaching back
    /// over many lines, vertices after faces, continuations, material switches, bad lines
    /// (lenient), comments, blank lines, polygons, CRLF.
    fn awkward_file() -> Vec<u8> {
        let mut s = String::from("mtllib a.mtl\r\n# header \\\r\ncontinued comment\r\n");
        for i in 0..60 {
            let x = i as f32 * 0.37;
            s += &format!(
                "v {x} {} 0\nv {} {x} 1.5\nvt {x} 0.5\nvn 0 0 1\n",
                x * 2.0,
                -x
            );
            if i % 7 == 3 {
                s += "v 1.0e 2 3\n";
            }
            if i % 5 == 0 {
                s += &format!("usemtl m{}\n", i % 3);
            }
            if i > 2 {
                s += "f -1/-1/-1 -2/-2/-2 -3/-3/-3 -4/-4/-4\n";
                s += &format!("f {} {} \\\n {}\n", 2 * i - 1, 2 * i, 2 * i + 1);
                s += "f 1//1 2//1 3//1 # trailing\n\n";
                s += &format!("f 1 2 {}\n", 1000 + i);
            }
            if i % 11 == 0 {
                s += "o part\ng grp\ns 1\nusemtl\nl 1 2\n";
            }
        }
        s += "f 1 2 3";
        s.into_bytes()
    }

    /// Any chunk size gives exactly what one chunk gives: same mesh, warnings, errors, lines.
    #[test]
    fn chunking_does_not_change_the_result() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad");
        let mut files: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "obj"))
            .map(|p| {
                let b = std::fs::read(&p).unwrap();
                (p, b)
            })
            .collect();
        files.sort();
        files.push((PathBuf::from("awkward.obj"), awkward_file()));
        for (path, bytes) in &files {
            for lenient in [false, true] {
                for limit in [u64::MAX, 40] {
                    let one = outcome(path, bytes, lenient, limit, usize::MAX);
                    for chunk in [1, 5, 64, 300] {
                        let many = outcome(path, bytes, lenient, limit, chunk);
                        assert_eq!(one, many, "{} chunk {chunk}", path.display());
                    }
                }
            }
        }
        // The awkward file exercises what it should.
        let p = parse_obj(Path::new("a.obj"), &awkward_file(), true, u64::MAX).unwrap();
        assert!(p.mesh.uvs.is_some() && p.mesh.normals.is_some());
        assert_eq!(p.materials.len(), 3);
        assert!(
            p.warnings
                .iter()
                .any(|w| w.kind == WarningKind::BadNumber && w.message.contains("'1.0e'")),
            "{:?}",
            p.warnings
        );
        assert!(p
            .warnings
            .iter()
            .any(|w| w.kind == WarningKind::IndexOutOfRange));
        assert!(p.faces_skipped > 0);
    }

    /// Every problem kind of the corpus gets its own [`WarningKind`]: none falls through to
    /// `OtherProblems` (which only the group limit should reach).
    #[test]
    fn every_problem_kind_has_a_warning_kind() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad");
        let mut seen = Vec::new();
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_none_or(|e| e != "obj") {
                continue;
            }
            let bytes = std::fs::read(&path).unwrap();
            if let Ok(p) = parse_obj(&path, &bytes, true, u64::MAX) {
                seen.extend(p.warnings);
            }
        }
        seen.extend(
            parse_obj(Path::new("a.obj"), &awkward_file(), true, u64::MAX)
                .unwrap()
                .warnings,
        );
        assert!(seen.len() > 10, "{seen:#?}");
        for w in &seen {
            assert_ne!(w.kind, WarningKind::OtherProblems, "{w}");
        }
    }
}
