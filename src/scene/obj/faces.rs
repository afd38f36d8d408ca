//! Second pass over one chunk: its faces are checked against the vertices defined before them
//! (in any earlier chunk), triangulated, and their zero-area triangles dropped.

use super::chunk::{Chunk, NO_MATERIAL, TEXT_FACE};
use super::lines::corner_text;
use super::problems::{Problems, MAX_CHUNK_GROUPS};
use super::triangulate::{fan, triangulate, Triangulation};
use glam::Vec3;

/// Problem kind of a face that uses a skipped vertex.
pub(crate) const SKIPPED_VERTEX: &str = "face using a skipped vertex";

/// Problem kinds that make a face be skipped.
pub(crate) const FACE_KINDS: &[&str] =
    &["bad face", "index 0", "index out of range", SKIPPED_VERTEX];

/// An absent texture or normal index in a resolved corner.
pub(crate) const NONE: u32 = u32::MAX;

/// What the faces of earlier chunks and the whole file tell the second pass.
pub(crate) struct Context<'a> {
    /// All positions of the file.
    pub positions: &'a [[f32; 3]],
    /// Per position: skipped as bad (`None`: none was).
    pub bad: Option<&'a [bool]>,
}

/// Where a chunk starts in the file.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Start {
    /// Vertex, texture coordinate and normal counts before the chunk.
    pub counts: [usize; 3],
    /// Lines before the chunk.
    pub line: usize,
    /// Material (global name id, or [`NO_MATERIAL`]) in effect at the chunk's start.
    pub material: u32,
}

/// The triangles of one chunk and what was found making them.
#[derive(Debug)]
pub(crate) struct Tris {
    /// Corner position indices (into the file's positions).
    pub v: Vec<[u32; 3]>,
    /// Corner texture-coordinate indices ([`NONE`] where absent); empty if no corner of the
    /// chunk has one.
    pub t: Vec<[u32; 3]>,
    /// Corner normal indices, like `t`.
    pub n: Vec<[u32; 3]>,
    /// Material (global name id or [`NO_MATERIAL`]) per triangle.
    pub mat: Vec<u32>,
    /// Triangles of the valid faces (`n - 2` each, zero-area ones included): what the
    /// triangle limit counts.
    pub triangles: u64,
    /// Zero-area triangles dropped, per material.
    pub degenerate: Vec<(u32, u64)>,
    /// Triangles whose area overflows f32.
    pub huge_area: u64,
    /// Face problems: strict (errors unless lenient) and always-warnings, chunk lines.
    pub strict: Problems,
    pub notes: Problems,
    /// In counting mode, the chunk line where `triangles` passed the budget.
    pub over_budget: Option<usize>,
}

/// Checks, triangulates and collects the faces of chunk `c`. `names` maps the chunk's
/// material names to global name ids. With `budget`, only counts triangles (nothing is
/// collected) and stops at the face that brings the count above it.
pub(crate) fn resolve(
    c: &Chunk,
    ctx: &Context,
    start: &Start,
    names: &[u32],
    budget: Option<u64>,
) -> Tris {
    let mut out = Tris {
        v: Vec::new(),
        t: Vec::new(),
        n: Vec::new(),
        mat: Vec::new(),
        triangles: 0,
        degenerate: Vec::new(),
        huge_area: 0,
        strict: Problems::with_cap(MAX_CHUNK_GROUPS),
        notes: Problems::with_cap(MAX_CHUNK_GROUPS),
        over_budget: None,
    };
    if budget.is_none() {
        out.v.reserve(c.tri_bound as usize);
        out.mat.reserve(c.tri_bound as usize);
    }
    let mut mark = 0usize;
    let mut local = [0u32; 3];
    let mut switch = 0usize;
    let mut material = start.material;
    let mut corner_start = 0usize;
    let mut text = 0usize;
    let mut corners: Vec<[u32; 3]> = Vec::new();
    let mut pts: Vec<[f32; 3]> = Vec::new();
    for (fi, f) in c.faces.iter().enumerate() {
        while mark < c.marks.len() && c.marks[mark].face as usize <= fi {
            local = c.marks[mark].counts;
            mark += 1;
        }
        while switch < c.switches.len() && c.switches[switch].0 as usize <= fi {
            let m = c.switches[switch].1;
            material = if m == NO_MATERIAL {
                NO_MATERIAL
            } else {
                names[m as usize]
            };
            switch += 1;
        }
        let defined = [0, 1, 2].map(|k| start.counts[k] + local[k] as usize);
        let line = f.line as usize;
        let truncated = if c.truncated_line == Some(f.line) {
            " (last line, no newline: the file may be truncated)"
        } else {
            ""
        };
        corners.clear();
        let (checked, n_corners, label): (Result<(), (&str, String)>, usize, Label) =
            if f.end == TEXT_FACE {
                let t = &c.texts[text];
                text += 1;
                let toks: Vec<&str> = t.split_whitespace().collect();
                let r = check_text_face(&toks, defined, ctx.bad, &mut corners);
                (r, toks.len(), Label::Text(t))
            } else {
                let range = corner_start..f.end as usize;
                corner_start = f.end as usize;
                let n = range.len();
                let r = check_compact_face(c, range.clone(), defined, ctx.bad, &mut corners);
                (r, n, Label::Compact(c, range))
            };
        if let Err((kind, msg)) = checked {
            if budget.is_none() {
                out.strict.add(kind, line, format!("{msg}{truncated}"));
            }
            continue;
        }
        if n_corners < 3 {
            if budget.is_none() {
                out.notes.add(
                    "face with fewer than 3 vertices ignored",
                    line,
                    format!("face has {n_corners} vertices"),
                );
            }
            continue;
        }
        out.triangles += (n_corners - 2) as u64;
        if let Some(b) = budget {
            if out.triangles > b {
                out.over_budget = Some(line);
                return out;
            }
            continue;
        }
        pts.clear();
        pts.extend(corners.iter().map(|k| ctx.positions[k[0] as usize]));
        let tri_list = triangulate(&pts);
        let ear: Vec<[usize; 3]>;
        let tris: &[[usize; 3]] = match &tri_list {
            Triangulation::Triangles(t) => t,
            _ if n_corners == 3 => &[[0, 1, 2]],
            _ => {
                ear = fan(n_corners).collect();
                &ear
            }
        };
        let mut zero = 0u64;
        for t in tris {
            let area = area(t.map(|k| pts[k]));
            if area == 0.0 || area.is_nan() {
                zero += 1;
                continue;
            }
            out.huge_area += u64::from(area.is_infinite());
            out.push(t.map(|k| corners[k]), material);
        }
        if zero > 0 {
            match out.degenerate.iter_mut().find(|(m, _)| *m == material) {
                Some((_, n)) => *n += zero,
                None => out.degenerate.push((material, zero)),
            }
            out.notes
                .add_with("degenerate (zero-area) triangle dropped", line, || {
                    format!("face '{}' has zero area", label.text())
                });
        }
        if let Triangulation::FanFallback(why) = tri_list {
            out.notes.add(
                "polygon triangulated as a fan",
                line,
                format!("{why} with {n_corners} vertices"),
            );
        }
    }
    out
}

impl Tris {
    /// Adds one triangle of resolved corners.
    #[inline]
    fn push(&mut self, corner: [[u32; 3]; 3], material: u32) {
        self.v.push(corner.map(|k| k[0]));
        for (k, list) in [(1, &mut self.t), (2, &mut self.n)] {
            let idx = corner.map(|c| c[k]);
            if idx != [NONE; 3] || !list.is_empty() {
                list.resize(self.v.len() - 1, [NONE; 3]);
                list.push(idx);
            }
        }
        self.mat.push(material);
    }

    /// Pads `t`/`n` to the triangle count (they only grow when used).
    pub fn finish(&mut self) {
        let n = self.v.len();
        for list in [&mut self.t, &mut self.n] {
            if !list.is_empty() {
                list.resize(n, [NONE; 3]);
            }
        }
    }
}

/// How a face is written, for messages.
enum Label<'a> {
    Text(&'a str),
    Compact(&'a Chunk, std::ops::Range<usize>),
}

impl Label<'_> {
    fn text(&self) -> String {
        match self {
            Label::Text(t) => t.to_string(),
            Label::Compact(c, r) => r
                .clone()
                .map(|j| corner_text(compact_corner(c, j)))
                .collect::<Vec<_>>()
                .join(" "),
        }
    }
}

/// Corner `j` of the chunk as written (0: absent).
#[inline]
fn compact_corner(c: &Chunk, j: usize) -> [i32; 3] {
    [
        c.cv[j],
        c.ct.get(j).copied().unwrap_or(0),
        c.cn.get(j).copied().unwrap_or(0),
    ]
}

/// Names of a corner's three indices, for messages.
const INDEX_NAMES: [&str; 3] = ["vertex", "texture coordinate", "normal"];

/// Resolves an OBJ index (1-based, or negative relative to `defined`) to 0-based.
#[inline]
fn resolve_index(i: i64, defined: usize) -> Option<usize> {
    let r = if i > 0 { i - 1 } else { defined as i64 + i };
    (r >= 0 && r < defined as i64).then_some(r as usize)
}

/// The error for index `i` (component `k`) of corner `c` being out of range.
fn out_of_range(
    k: usize,
    i: i64,
    c: &str,
    part_is_corner: bool,
    defined: usize,
) -> (&'static str, String) {
    (
        "index out of range",
        format!(
            "{} index {i} out of range{} ({defined} defined before this line)",
            INDEX_NAMES[k],
            if part_is_corner {
                String::new()
            } else {
                format!(" in '{c}'")
            }
        ),
    )
}

fn skipped(i: i64) -> (&'static str, String) {
    (
        SKIPPED_VERTEX,
        format!("face uses vertex {i}, which was skipped"),
    )
}

/// Checks a face of canonical corners; the same checks, in the same order, as
/// [`check_text_face`] (which sees no syntax problem or index 0 in such corners).
fn check_compact_face(
    c: &Chunk,
    range: std::ops::Range<usize>,
    defined: [usize; 3],
    bad: Option<&[bool]>,
    out: &mut Vec<[u32; 3]>,
) -> Result<(), (&'static str, String)> {
    for j in range {
        let corner = compact_corner(c, j);
        let mut res = [NONE; 3];
        for k in 0..3 {
            let i = corner[k];
            if i == 0 {
                continue;
            }
            let Some(r) = resolve_index(i64::from(i), defined[k]) else {
                let part_is_corner = k == 0 && corner[1] == 0 && corner[2] == 0;
                return Err(out_of_range(
                    k,
                    i64::from(i),
                    &corner_text(corner),
                    part_is_corner,
                    defined[k],
                ));
            };
            if k == 0 && bad.is_some_and(|b| b[r]) {
                return Err(skipped(i64::from(i)));
            }
            res[k] = r as u32;
        }
        out.push(res);
    }
    Ok(())
}

/// Checks a face's corner tokens as written (`v`, `v/vt`, `v//vn`, `v/vt/vn`, any integers);
/// pushes the resolved (0-based) corner indices.
fn check_text_face(
    corners: &[&str],
    defined: [usize; 3],
    bad: Option<&[bool]>,
    out: &mut Vec<[u32; 3]>,
) -> Result<(), (&'static str, String)> {
    for c in corners {
        let parts: Vec<&str> = c.split('/').collect();
        if parts.len() > 3 || parts[0].is_empty() {
            return Err((
                "bad face",
                format!("bad face vertex '{c}' (expected v, v/vt, v//vn or v/vt/vn)"),
            ));
        }
        let mut res = [NONE; 3];
        for (k, part) in parts.iter().enumerate() {
            if part.is_empty() {
                continue;
            }
            let i: i64 = part
                .parse()
                .map_err(|_| ("bad face", format!("bad face index '{part}' in '{c}'")))?;
            if i == 0 {
                return Err((
                    "index 0",
                    format!(
                        "{} index 0{} (OBJ indices start at 1)",
                        INDEX_NAMES[k],
                        if c == part {
                            String::new()
                        } else {
                            format!(" in '{c}'")
                        }
                    ),
                ));
            }
            let Some(r) = resolve_index(i, defined[k]) else {
                return Err(out_of_range(k, i, c, c == part, defined[k]));
            };
            if k == 0 && bad.is_some_and(|b| b[r]) {
                return Err(skipped(i));
            }
            res[k] = r as u32;
        }
        out.push(res);
    }
    Ok(())
}

/// Triangle area, computed exactly like `Mesh::triangle_area` (f32).
#[inline]
fn area(t: [[f32; 3]; 3]) -> f32 {
    let [a, b, c] = t.map(Vec3::from);
    0.5 * (b - a).cross(c - a).length()
}
