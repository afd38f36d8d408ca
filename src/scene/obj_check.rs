//! Line-based pre-validation of OBJ and MTL text before tobj sees it.
//!
//! tobj reports errors without line numbers, fails a whole file on one non-UTF-8 byte, can
//! panic on some inputs (`Kd 0.5 0.5`, relative indices far out of range), turns `l a b c`
//! polylines into triangles and triangulates concave polygons as a (wrong) fan. This module
//! scans the text once, with line numbers, and hands tobj only well-formed input:
//!
//! - **strict** problems (bad numbers, non-finite or enormous coordinates, zero or
//!   out-of-range indices, binary garbage) are errors naming `file:line` and the token, or,
//!   in lenient mode, skipped lines/faces with one warning per kind (count and first lines);
//! - everything else (non-UTF-8 bytes, lines and points, faces with fewer than three
//!   vertices, unsupported statements, MTL typos) is a warning;
//! - concave polygons are ear-clipped here; convex ones are left to tobj's fan.
//!
//! The cleaned text keeps the line structure (a dropped line becomes an empty line), so
//! vertex numbering is never shifted: a skipped vertex is replaced by a placeholder that no
//! kept face uses.

use super::SceneError;
use std::fmt::Write as _;
use std::path::Path;

/// Largest accepted coordinate magnitude. Ray tracing squares coordinates (cross products,
/// squared lengths); beyond 1e18 those overflow f32 (max 3.4e38).
pub(crate) const MAX_COORD: f32 = 1.0e18;

/// Polygons with more vertices than this that are not convex are fanned (with a warning)
/// instead of ear-clipped, to keep loading time bounded (ear clipping is quadratic).
const MAX_EAR_CLIP: usize = 512;

/// How many line numbers a grouped warning or error lists.
const LIST_LINES: usize = 5;

/// How many distinct problem kinds get their own warning (garbage text has many).
const MAX_GROUPS: usize = 16;

/// The result of checking an OBJ file.
#[derive(Debug, Default)]
pub(crate) struct ObjCheck {
    /// Text for tobj: same lines, bad ones blanked or replaced, concave polygons split.
    pub cleaned: String,
    /// Warnings, each beginning with the file path.
    pub warnings: Vec<String>,
    /// `mtllib` arguments as written in the cleaned text (tobj passes them to the material
    /// loader), with their line.
    pub mtllibs: Vec<(String, usize)>,
    /// Each distinct `usemtl` name with the first line using it.
    pub usemtl: Vec<(String, usize)>,
    /// Triangles the cleaned text holds (after triangulation).
    pub triangles: u64,
    /// Number of `l` and `p` statements dropped.
    pub lines_points: u64,
    /// Faces skipped as bad (lenient mode).
    pub faces_skipped: u64,
    /// The first bad line and its problem (lenient mode).
    pub first_problem: Option<(usize, String)>,
}

/// A group of problems of one kind.
#[derive(Debug)]
struct Group {
    kind: String,
    count: u64,
    first: Vec<(usize, String)>,
}

/// Problems found so far, grouped by kind, in order of first appearance.
#[derive(Debug, Default)]
struct Problems {
    groups: Vec<Group>,
}

impl Problems {
    fn add(&mut self, kind: &str, line: usize, message: String) {
        let kind = if self.groups.len() >= MAX_GROUPS && !self.groups.iter().any(|g| g.kind == kind)
        {
            "other problems"
        } else {
            kind
        };
        let g = match self.groups.iter_mut().position(|g| g.kind == kind) {
            Some(i) => &mut self.groups[i],
            None => {
                self.groups.push(Group {
                    kind: kind.to_string(),
                    count: 0,
                    first: Vec::new(),
                });
                let last = self.groups.len() - 1;
                &mut self.groups[last]
            }
        };
        g.count += 1;
        if g.first.len() < LIST_LINES {
            g.first.push((line, message));
        }
    }

    fn total(&self) -> u64 {
        self.groups.iter().map(|g| g.count).sum()
    }

    /// The earliest problem (by line).
    fn first(&self) -> Option<&(usize, String)> {
        self.groups
            .iter()
            .filter_map(|g| g.first.first())
            .min_by_key(|(l, _)| *l)
    }

    /// One warning per kind: `PATH: KIND: N lines (lines a, b, ...); first: MESSAGE`.
    fn warnings(&self, path: &Path, consequence: &str) -> Vec<String> {
        self.groups
            .iter()
            .map(|g| {
                let lines: Vec<String> = g.first.iter().map(|(l, _)| l.to_string()).collect();
                let more = if g.count > g.first.len() as u64 {
                    ", ..."
                } else {
                    ""
                };
                let first = g.first.first().map(|(_, m)| m.as_str()).unwrap_or("");
                format!(
                    "{}:{}: {}: {} line{} (line{} {}{more}){consequence}; first: {first}",
                    path.display(),
                    g.first.first().map(|(l, _)| *l).unwrap_or(0),
                    g.kind,
                    g.count,
                    if g.count == 1 { "" } else { "s" },
                    if g.first.len() == 1 { "" } else { "s" },
                    lines.join(", "),
                )
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Text decoding

/// Checks the byte-order mark and obvious wide encodings; returns the bytes without a UTF-8
/// BOM.
fn strip_bom<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a [u8], SceneError> {
    let enc = |what: &str| SceneError::Encoding {
        path: path.to_path_buf(),
        message: format!(
            "{what}; convert to UTF-8 (e.g. iconv -f {what_short} -t UTF-8)",
            what_short = what.split_whitespace().next().unwrap_or("UTF-16")
        ),
    };
    if bytes.starts_with(&[0xFF, 0xFE, 0, 0]) || bytes.starts_with(&[0, 0, 0xFE, 0xFF]) {
        return Err(enc("UTF-32 encoded"));
    }
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(enc("UTF-16 encoded"));
    }
    // UTF-16 without BOM: ASCII text with every other byte zero.
    let head = &bytes[..bytes.len().min(256)];
    if head.len() >= 8 {
        let even_zero = head.iter().step_by(2).filter(|&&b| b == 0).count();
        let odd_zero = head.iter().skip(1).step_by(2).filter(|&&b| b == 0).count();
        let half = head.len() / 2;
        if (odd_zero * 10 >= half * 9 && even_zero == 0)
            || (even_zero * 10 >= half * 9 && odd_zero == 0)
        {
            return Err(enc("UTF-16 encoded (no byte-order mark)"));
        }
    }
    Ok(bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]).unwrap_or(bytes))
}

/// Splits into lines on `\n` (dropping a trailing `\r`), or on `\r` for old Mac files that
/// have no `\n` at all.
fn split_lines(bytes: &[u8]) -> Vec<&[u8]> {
    let sep = if !bytes.contains(&b'\n') && bytes.contains(&b'\r') {
        b'\r'
    } else {
        b'\n'
    };
    let mut lines: Vec<&[u8]> = bytes
        .split(|&b| b == sep)
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .collect();
    if bytes.last() == Some(&sep) {
        lines.pop();
    }
    lines
}

/// A decoded line, or why it is not text.
enum Decoded<'a> {
    Text(std::borrow::Cow<'a, str>, bool),
    Binary(u8, usize),
}

/// Decodes one line: UTF-8, else Latin-1 (flag set); control bytes mean binary data.
fn decode(line: &[u8]) -> Decoded<'_> {
    if let Some(col) = line
        .iter()
        .position(|&b| (b < 0x20 && !matches!(b, b'\t' | 0x0B | 0x0C)) || b == 0x7F)
    {
        return Decoded::Binary(line[col], col + 1);
    }
    match std::str::from_utf8(line) {
        Ok(s) => Decoded::Text(s.into(), false),
        Err(_) => Decoded::Text(
            line.iter().map(|&b| b as char).collect::<String>().into(),
            true,
        ),
    }
}

/// Removes a `#` comment that starts a token (`v 1 2 3 # note`).
fn strip_comment(line: &str) -> &str {
    let b = line.as_bytes();
    for (i, &c) in b.iter().enumerate() {
        if c == b'#' && (i == 0 || b[i - 1].is_ascii_whitespace()) {
            return &line[..i];
        }
    }
    line
}

// ---------------------------------------------------------------------------------------------
// Numbers

/// Why a token is not a usable number.
enum NumError {
    Parse,
    NonFinite,
    Enormous,
}

fn parse_num(tok: &str) -> Result<f32, NumError> {
    let v: f32 = tok.parse().map_err(|_| NumError::Parse)?;
    if !v.is_finite() {
        Err(NumError::NonFinite)
    } else if v.abs() > MAX_COORD {
        Err(NumError::Enormous)
    } else {
        Ok(v)
    }
}

fn num_message(tok: &str, e: &NumError) -> (&'static str, String) {
    match e {
        NumError::Parse => ("bad number", format!("bad number '{tok}'")),
        NumError::NonFinite => (
            "non-finite number",
            format!("non-finite number '{tok}' (NaN or infinity)"),
        ),
        NumError::Enormous => (
            "enormous coordinate",
            format!("enormous coordinate '{tok}' (|x| > 1e18 overflows f32 ray arithmetic)"),
        ),
    }
}

/// Parses `n` numbers (all tokens), giving the problem kind and message on failure.
fn parse_all(toks: &[&str]) -> Result<Vec<f32>, (&'static str, String)> {
    toks.iter()
        .map(|t| parse_num(t).map_err(|e| num_message(t, &e)))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Polygons

/// How a polygon with more than three vertices is to be triangulated.
#[derive(Debug, PartialEq)]
pub(crate) enum Triangulation {
    /// Convex (or degenerate): a fan from the first vertex is correct; leave it to tobj.
    Fan,
    /// Triangles as polygon-corner indices, in the polygon's winding.
    Triangles(Vec<[usize; 3]>),
    /// Self-intersecting or too large to ear-clip: fanned, with a warning.
    FanFallback(&'static str),
}

/// Triangulates a planar (or nearly planar) polygon: convex ones are fanned, concave ones
/// ear-clipped in the plane of their Newell normal.
pub(crate) fn triangulate(pts: &[[f32; 3]]) -> Triangulation {
    let n = pts.len();
    if n <= 3 {
        return Triangulation::Fan;
    }
    let p: Vec<[f64; 3]> = pts.iter().map(|q| q.map(f64::from)).collect();
    // Newell normal.
    let mut nrm = [0.0f64; 3];
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        nrm[0] += (a[1] - b[1]) * (a[2] + b[2]);
        nrm[1] += (a[2] - b[2]) * (a[0] + b[0]);
        nrm[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    let ax = (0..3)
        .max_by(|&i, &j| nrm[i].abs().total_cmp(&nrm[j].abs()))
        .unwrap_or(2);
    // Twice the largest fan triangle's area, to tell a degenerate polygon (all zero) from
    // one whose parts cancel out (a bow tie).
    let mut fan_max = 0.0f64;
    for i in 1..n - 1 {
        let (a, b, c) = (p[0], p[i], p[i + 1]);
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cr = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        fan_max = fan_max.max((cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt());
    }
    if !nrm[ax].is_finite() || nrm[ax].abs() <= 1e-9 * fan_max || fan_max == 0.0 {
        return if fan_max == 0.0 || !nrm[ax].is_finite() {
            Triangulation::Fan // degenerate: its triangles have zero area anyway
        } else {
            Triangulation::FanFallback("self-intersecting polygon")
        };
    }
    let (u, v) = ((ax + 1) % 3, (ax + 2) % 3);
    // 2D coordinates, oriented so the polygon is counter-clockwise.
    let flip = nrm[ax] < 0.0;
    let q: Vec<[f64; 2]> = p
        .iter()
        .map(|c| if flip { [c[v], c[u]] } else { [c[u], c[v]] })
        .collect();
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
    };
    let mut ext = 0.0f64;
    for c in &q {
        ext = ext.max(c[0].abs()).max(c[1].abs());
    }
    let eps = 1e-12 * ext * ext;
    // Convex: no right turn and total turning of one full circle (rules out pentagrams).
    let mut turning = 0.0f64;
    let mut convex = true;
    for i in 0..n {
        let (a, b, c) = (q[(i + n - 1) % n], q[i], q[(i + 1) % n]);
        if cross(a, b, c) < -eps {
            convex = false;
            break;
        }
        let d1 = [b[0] - a[0], b[1] - a[1]];
        let d2 = [c[0] - b[0], c[1] - b[1]];
        turning += (d1[0] * d2[1] - d1[1] * d2[0]).atan2(d1[0] * d2[0] + d1[1] * d2[1]);
    }
    if convex && (turning - std::f64::consts::TAU).abs() < 1e-3 {
        return Triangulation::Fan;
    }
    if n > MAX_EAR_CLIP {
        return Triangulation::FanFallback("concave polygon too large to ear-clip");
    }
    let inside = |t: [[f64; 2]; 3], x: [f64; 2]| {
        let d0 = cross(t[0], t[1], x);
        let d1 = cross(t[1], t[2], x);
        let d2 = cross(t[2], t[0], x);
        d0 >= -eps && d1 >= -eps && d2 >= -eps
    };
    let mut rem: Vec<usize> = (0..n).collect();
    let mut tris = Vec::with_capacity(n - 2);
    let mut i = 0usize;
    let mut misses = 0usize;
    while rem.len() > 3 {
        let m = rem.len();
        i %= m;
        let (ia, ib, ic) = (rem[(i + m - 1) % m], rem[i], rem[(i + 1) % m]);
        let t = [q[ia], q[ib], q[ic]];
        let is_ear = cross(t[0], t[1], t[2]) > eps
            && rem.iter().all(|&k| {
                k == ia
                    || k == ib
                    || k == ic
                    || q[k] == t[0]
                    || q[k] == t[1]
                    || q[k] == t[2]
                    || !inside(t, q[k])
            });
        if is_ear {
            tris.push([ia, ib, ic]);
            rem.remove(i);
            misses = 0;
            continue;
        }
        i += 1;
        misses += 1;
        if misses > m {
            // No ear: drop a vertex on a straight line (zero-area corner) if there is one,
            // else the polygon intersects itself.
            let flat = (0..m).find(|&j| {
                let (a, b, c) = (rem[(j + m - 1) % m], rem[j], rem[(j + 1) % m]);
                cross(q[a], q[b], q[c]).abs() <= eps
            });
            match flat {
                Some(j) => {
                    rem.remove(j);
                    misses = 0;
                }
                None => return Triangulation::FanFallback("self-intersecting polygon"),
            }
        }
    }
    tris.push([rem[0], rem[1], rem[2]]);
    Triangulation::Triangles(tris)
}

// ---------------------------------------------------------------------------------------------
// OBJ

/// Problem kind of a face that uses a skipped vertex.
const SKIPPED_VERTEX: &str = "face using a skipped vertex";

/// Problem kinds that make a face be skipped.
const FACE_KINDS: &[&str] = &["bad face", "index 0", "index out of range", SKIPPED_VERTEX];

/// OBJ statements clustray knows and ignores without a warning.
const IGNORED_OBJ: &[&str] = &["o", "g", "s", "mg"];

/// Scans an OBJ file; see the module docs. `max_triangles` bounds the triangles accepted
/// (memory); exceeding it is an error.
pub(crate) fn check_obj(
    path: &Path,
    bytes: &[u8],
    lenient: bool,
    max_triangles: u64,
) -> Result<ObjCheck, SceneError> {
    let body = strip_bom(path, bytes)?;
    let raw = split_lines(body);
    let ends_with_newline = matches!(body.last(), Some(b'\n' | b'\r'));
    let nlines = raw.len();
    let mut out = ObjCheck::default();
    out.cleaned.reserve(body.len() + body.len() / 8);

    let mut strict = Problems::default(); // strict kinds (errors unless lenient)
    let mut notes = Problems::default(); // always warnings
    let mut unsupported = Problems::default();

    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut bad_vertex: Vec<bool> = Vec::new();
    let (mut n_vt, mut n_vn) = (0usize, 0usize);
    let mut latin1 = 0usize;
    let mut latin1_first = 0usize;

    let mut idx = 0usize;
    let mut joined = String::new();
    while idx < nlines {
        let lineno = idx + 1;
        // Decode, joining `\`-continued lines.
        let mut continued = 0usize;
        joined.clear();
        let mut binary: Option<(u8, usize)> = None;
        loop {
            match decode(raw[idx + continued]) {
                Decoded::Binary(b, col) => {
                    binary = Some((b, col));
                    break;
                }
                Decoded::Text(t, is_latin1) => {
                    if is_latin1 {
                        latin1 += 1;
                        if latin1_first == 0 {
                            latin1_first = idx + continued + 1;
                        }
                    }
                    match t.strip_suffix('\\') {
                        Some(head) if idx + continued + 1 < nlines => {
                            joined.push_str(head);
                            joined.push(' ');
                            continued += 1;
                        }
                        _ => {
                            joined.push_str(&t);
                            break;
                        }
                    }
                }
            }
        }
        idx += continued + 1;
        let blank_continuations = "\n".repeat(continued);
        if let Some((b, col)) = binary {
            strict.add(
                "binary data",
                lineno,
                format!("binary data (byte 0x{b:02X} at column {col}); not a text OBJ file"),
            );
            out.cleaned.push('\n');
            out.cleaned.push_str(&blank_continuations);
            continue;
        }
        let text = strip_comment(&joined);
        let toks: Vec<&str> = text.split_whitespace().collect();
        let Some(&kw) = toks.first() else {
            out.cleaned.push('\n');
            out.cleaned.push_str(&blank_continuations);
            continue;
        };
        let args = &toks[1..];
        let truncated = if lineno == nlines && !ends_with_newline {
            " (last line, no newline: the file may be truncated)"
        } else {
            ""
        };
        match kw {
            "v" => {
                let res = match args.len() {
                    3 | 4 | 6 => parse_all(args).and_then(|vals| {
                        let mut p = [vals[0], vals[1], vals[2]];
                        if args.len() == 4 {
                            let w = vals[3];
                            if w == 0.0 {
                                return Err(("bad vertex", "vertex weight w = 0".to_string()));
                            }
                            p = p.map(|x| x / w);
                            if p.iter().any(|x| !x.is_finite() || x.abs() > MAX_COORD) {
                                return Err((
                                    "enormous coordinate",
                                    format!("coordinates divided by w = {w} are enormous"),
                                ));
                            }
                        }
                        Ok(p)
                    }),
                    k => Err((
                        "bad vertex",
                        format!(
                            "vertex needs 'v x y z', 'v x y z w' or 'v x y z r g b'; found {k} value{}",
                            if k == 1 { "" } else { "s" }
                        ),
                    )),
                };
                match res {
                    Ok(p) => {
                        positions.push(p);
                        bad_vertex.push(false);
                        if args.len() == 3 {
                            out.cleaned.push_str(text);
                        } else {
                            // w applied, vertex colours (unused, and tobj fails when only
                            // some vertices have them) dropped. `{}` prints f32 exactly.
                            let _ = write!(out.cleaned, "v {} {} {}", p[0], p[1], p[2]);
                        }
                    }
                    Err((kind, msg)) => {
                        strict.add(kind, lineno, format!("{msg}{truncated}"));
                        positions.push([0.0; 3]);
                        bad_vertex.push(true);
                        out.cleaned.push_str("v 0 0 0");
                    }
                }
            }
            "vt" => {
                n_vt += 1;
                let res = if (1..=3).contains(&args.len()) {
                    parse_all(args).map(|_| ())
                } else {
                    Err((
                        "bad texture coordinate",
                        format!(
                            "texture coordinate needs 1 to 3 values, found {}",
                            args.len()
                        ),
                    ))
                };
                match res {
                    Ok(()) if args.len() == 1 => {
                        let _ = write!(out.cleaned, "vt {} 0", args[0]);
                    }
                    Ok(()) => out.cleaned.push_str(text),
                    Err((kind, msg)) => {
                        strict.add(kind, lineno, format!("{msg}{truncated}"));
                        out.cleaned.push_str("vt 0 0");
                    }
                }
            }
            "vn" => {
                n_vn += 1;
                let res = if args.len() == 3 {
                    parse_all(args).map(|_| ())
                } else {
                    Err((
                        "bad normal",
                        format!("normal needs 3 values, found {}", args.len()),
                    ))
                };
                match res {
                    Ok(()) => out.cleaned.push_str(text),
                    Err((kind, msg)) => {
                        strict.add(kind, lineno, format!("{msg}{truncated}"));
                        // A zero normal makes shading use the geometric normal.
                        out.cleaned.push_str("vn 0 0 0");
                    }
                }
            }
            "f" | "fo" => match check_face(args, positions.len(), n_vt, n_vn, &bad_vertex) {
                Err((kind, msg)) => {
                    strict.add(kind, lineno, format!("{msg}{truncated}"));
                }
                Ok(_) if args.len() < 3 => {
                    notes.add(
                        "face with fewer than 3 vertices ignored",
                        lineno,
                        format!("face has {} vertices", args.len()),
                    );
                }
                Ok(verts) => {
                    let pts: Vec<[f32; 3]> = verts.iter().map(|&v| positions[v]).collect();
                    out.triangles += (args.len() - 2) as u64;
                    let tri_list = triangulate(&pts);
                    let fan: Vec<[usize; 3]>;
                    let tris: &[[usize; 3]] = match &tri_list {
                        Triangulation::Triangles(t) => t,
                        _ => {
                            fan = (1..pts.len() - 1).map(|i| [0, i, i + 1]).collect();
                            &fan
                        }
                    };
                    let zero = tris
                        .iter()
                        .filter(|t| area(t.map(|k| pts[k])) == 0.0)
                        .count();
                    if zero > 0 {
                        notes.add(
                            "degenerate (zero-area) triangle dropped",
                            lineno,
                            format!("face '{}' has zero area", args.join(" ")),
                        );
                    }
                    match tri_list {
                        Triangulation::Fan => {
                            out.cleaned.push_str("f ");
                            out.cleaned.push_str(&args.join(" "));
                        }
                        Triangulation::Triangles(tris) => {
                            for (k, t) in tris.iter().enumerate() {
                                if k > 0 {
                                    out.cleaned.push('\n');
                                }
                                let _ = write!(
                                    out.cleaned,
                                    "f {} {} {}",
                                    args[t[0]], args[t[1]], args[t[2]]
                                );
                            }
                        }
                        Triangulation::FanFallback(why) => {
                            notes.add(
                                "polygon triangulated as a fan",
                                lineno,
                                format!("{why} with {} vertices", args.len()),
                            );
                            out.cleaned.push_str("f ");
                            out.cleaned.push_str(&args.join(" "));
                        }
                    }
                    if out.triangles > max_triangles {
                        return Err(SceneError::TooLarge {
                            path: path.to_path_buf(),
                            line: Some(lineno),
                            message: format!(
                                    "more than {max_triangles} triangles by this line; the limit \
                                     comes from the memory available (about 200 bytes per triangle)"
                                ),
                        });
                    }
                }
            },
            "l" | "p" => {
                out.lines_points += 1;
            }
            "mtllib" | "usemtl" => {
                let name = text.trim_start()[kw.len()..].trim();
                if name.is_empty() {
                    notes.add(
                        "statement without a name",
                        lineno,
                        format!("'{kw}' without a name"),
                    );
                    if kw == "usemtl" {
                        // Following faces get the default material, not the previous one.
                        out.cleaned.push_str("usemtl (none)");
                    }
                } else {
                    let _ = write!(out.cleaned, "{kw} {name}");
                    if kw == "mtllib" {
                        out.mtllibs.push((name.to_string(), lineno));
                    } else if !out.usemtl.iter().any(|(n, _)| n == name) {
                        out.usemtl.push((name.to_string(), lineno));
                    }
                }
            }
            k if IGNORED_OBJ.contains(&k) => out.cleaned.push_str(text),
            _ => {
                let kw: String = kw.chars().take(40).collect();
                unsupported.add(
                    &format!("unsupported statement '{kw}' ignored"),
                    lineno,
                    format!("'{}'", text.trim().chars().take(80).collect::<String>()),
                );
            }
        }
        out.cleaned.push('\n');
        out.cleaned.push_str(&blank_continuations);
    }

    out.faces_skipped = strict
        .groups
        .iter()
        .filter(|g| FACE_KINDS.contains(&g.kind.as_str()))
        .map(|g| g.count)
        .sum();
    out.first_problem = strict.first().cloned();
    if strict.total() > 0 && !lenient {
        // Faces that are only bad because they use a bad vertex are not worth listing.
        strict.groups.retain(|g| g.kind != SKIPPED_VERTEX);
        let (line, message) = strict.first().cloned().unwrap_or((0, String::new()));
        let more = strict.total() - 1;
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
        return Err(SceneError::Parse {
            path: path.to_path_buf(),
            line: Some(line),
            message,
        });
    }
    out.warnings
        .extend(strict.warnings(path, " skipped (faces using a skipped vertex are dropped)"));
    if latin1 > 0 {
        out.warnings.push(format!(
            "{}:{latin1_first}: {latin1} line{} not valid UTF-8; read as Latin-1",
            path.display(),
            if latin1 == 1 { " is" } else { "s are" }
        ));
    }
    out.warnings.extend(notes.warnings(path, ""));
    out.warnings.extend(unsupported.warnings(path, ""));
    Ok(out)
}

/// Triangle area, computed exactly like `Mesh::triangle_area` (f32).
fn area(t: [[f32; 3]; 3]) -> f32 {
    let [a, b, c] = t.map(glam::Vec3::from);
    0.5 * (b - a).cross(c - a).length()
}

/// Checks a face's corners; returns the 0-based position indices.
fn check_face(
    corners: &[&str],
    nv: usize,
    nvt: usize,
    nvn: usize,
    bad_vertex: &[bool],
) -> Result<Vec<usize>, (&'static str, String)> {
    let mut verts = Vec::with_capacity(corners.len());
    for c in corners {
        let parts: Vec<&str> = c.split('/').collect();
        if parts.len() > 3 || parts[0].is_empty() {
            return Err((
                "bad face",
                format!("bad face vertex '{c}' (expected v, v/vt, v//vn or v/vt/vn)"),
            ));
        }
        let names = ["vertex", "texture coordinate", "normal"];
        let counts = [nv, nvt, nvn];
        for (k, part) in parts.iter().enumerate() {
            if part.is_empty() {
                continue;
            }
            let i: i64 = part
                .parse()
                .map_err(|_| ("bad face", format!("bad face index '{part}' in '{c}'")))?;
            let n = counts[k] as i64;
            let resolved = if i > 0 {
                i - 1
            } else if i < 0 {
                n + i
            } else {
                return Err((
                    "index 0",
                    format!(
                        "{} index 0{} (OBJ indices start at 1)",
                        names[k],
                        if c == part {
                            String::new()
                        } else {
                            format!(" in '{c}'")
                        }
                    ),
                ));
            };
            if resolved < 0 || resolved >= n {
                return Err((
                    "index out of range",
                    format!(
                        "{} index {i} out of range{} ({n} defined before this line)",
                        names[k],
                        if c == part {
                            String::new()
                        } else {
                            format!(" in '{c}'")
                        }
                    ),
                ));
            }
            if k == 0 {
                let r = resolved as usize;
                if bad_vertex.get(r).copied().unwrap_or(true) {
                    return Err((
                        SKIPPED_VERTEX,
                        format!("face uses vertex {i}, which was skipped"),
                    ));
                }
                verts.push(r);
            }
        }
    }
    Ok(verts)
}

// ---------------------------------------------------------------------------------------------
// MTL

/// The result of cleaning an MTL file.
#[derive(Debug, Default)]
pub(crate) struct MtlClean {
    /// Text for `tobj::load_mtl_buf`: only well-formed statements tobj understands.
    pub text: String,
    /// Warnings, each beginning with `MTL_PATH:LINE`.
    pub warnings: Vec<String>,
}

/// MTL colour statements: one or three numbers.
const MTL_COLOURS: &[&str] = &["Ka", "Kd", "Ks", "Ke", "Tf"];
/// MTL scalar statements: one number.
const MTL_SCALARS: &[&str] = &["Ns", "Ni", "d", "Tr"];

/// Cleans MTL text line by line: a bad line is dropped with a warning naming `path:line`
/// and the rest of its material is kept. Unsupported statements get one warning per kind.
/// A file that is not text at all (UTF-16, binary) is an `Err` with the reason.
pub(crate) fn clean_mtl(path: &Path, bytes: &[u8]) -> Result<MtlClean, String> {
    let body = strip_bom(path, bytes).map_err(|e| e.to_string())?;
    let mut out = MtlClean::default();
    let mut unsupported = Problems::default();
    let mut binary_lines = 0usize;
    let mut latin1 = 0usize;
    let mut current = String::new();
    let p = path.display();
    for (i, raw) in split_lines(body).into_iter().enumerate() {
        let lineno = i + 1;
        let line = match decode(raw) {
            Decoded::Binary(b, col) => {
                binary_lines += 1;
                if binary_lines == 1 {
                    out.warnings.push(format!(
                        "{p}:{lineno}: binary data (byte 0x{b:02X} at column {col}); line ignored"
                    ));
                }
                out.text.push('\n');
                continue;
            }
            Decoded::Text(t, l1) => {
                latin1 += usize::from(l1);
                t
            }
        };
        let text = strip_comment(&line);
        let toks: Vec<&str> = text.split_whitespace().collect();
        let Some(&kw) = toks.first() else {
            out.text.push('\n');
            continue;
        };
        let args = &toks[1..];
        let mut warn = |msg: String| {
            out.warnings.push(format!(
                "{p}:{lineno}: {msg} in material '{current}'; line ignored, the material keeps its other statements"
            ));
        };
        match kw {
            "newmtl" => {
                let name = text.trim_start()["newmtl".len()..].trim();
                let name = if name.is_empty() {
                    out.warnings.push(format!(
                        "{p}:{lineno}: 'newmtl' without a name; its statements are ignored"
                    ));
                    format!("(unnamed material at line {lineno})")
                } else {
                    name.to_string()
                };
                current = name.clone();
                let _ = write!(out.text, "newmtl {name}");
            }
            k if MTL_COLOURS.contains(&k) => {
                if args
                    .first()
                    .is_some_and(|a| *a == "spectral" || *a == "xyz")
                {
                    unsupported.add(
                        &format!("unsupported statement '{k} {}' ignored", args[0]),
                        lineno,
                        format!("'{}'", text.trim()),
                    );
                } else if args.len() != 1 && args.len() != 3 {
                    warn(format!(
                        "'{k}' needs 1 or 3 numbers, found {} ('{}')",
                        args.len(),
                        text.trim()
                    ));
                } else {
                    match parse_all(args) {
                        Err((_, msg)) => warn(format!("{msg} in '{}'", text.trim())),
                        Ok(v) => {
                            let v = if v.len() == 1 { vec![v[0]; 3] } else { v };
                            if k == "Ke" && v.iter().any(|&x| x < 0.0) {
                                out.warnings.push(format!(
                                    "{p}:{lineno}: negative emission '{}' in material '{current}' clamped to 0",
                                    text.trim()
                                ));
                            }
                            if (k == "Kd" || k == "Ks")
                                && v.iter().any(|&x| !(0.0..=1.0).contains(&x))
                            {
                                out.warnings.push(format!(
                                    "{p}:{lineno}: reflectance '{}' in material '{current}' outside [0, 1]; clamped",
                                    text.trim()
                                ));
                            }
                            let _ = write!(out.text, "{k} {} {} {}", v[0], v[1], v[2]);
                        }
                    }
                }
            }
            k if MTL_SCALARS.contains(&k) => {
                // `d -halo 0.5`: the halo option is not supported, the value is.
                let vals: Vec<&str> = args.iter().copied().filter(|a| *a != "-halo").collect();
                if vals.len() != args.len() {
                    unsupported.add(
                        &format!("unsupported option '{k} -halo' ignored"),
                        lineno,
                        format!("'{}'", text.trim()),
                    );
                }
                if vals.len() != 1 {
                    warn(format!(
                        "'{k}' needs 1 number, found {} ('{}')",
                        vals.len(),
                        text.trim()
                    ));
                } else {
                    match parse_all(&vals) {
                        Err((_, msg)) => warn(format!("{msg} in '{}'", text.trim())),
                        Ok(v) => {
                            let _ = write!(out.text, "{k} {}", v[0]);
                        }
                    }
                }
            }
            "illum" => match args {
                [a] => match a.parse::<u8>() {
                    Ok(m) if m <= 10 => {
                        let _ = write!(out.text, "illum {m}");
                    }
                    _ => warn(format!("'illum' needs a model 0 to 10, found '{a}'")),
                },
                _ => warn(format!("'illum' needs 1 number, found {}", args.len())),
            },
            k => {
                let k: String = k.chars().take(40).collect();
                unsupported.add(
                    &format!("unsupported statement '{k}' ignored"),
                    lineno,
                    format!("'{}'", text.trim().chars().take(80).collect::<String>()),
                );
            }
        }
        out.text.push('\n');
    }
    if binary_lines > 1 {
        out.warnings.push(format!(
            "{p}: {binary_lines} lines of binary data ignored in all"
        ));
    }
    if latin1 > 0 {
        out.warnings.push(format!(
            "{p}: {latin1} line(s) not valid UTF-8; read as Latin-1"
        ));
    }
    out.warnings.extend(unsupported.warnings(path, ""));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area2(t: [[f64; 2]; 3]) -> f64 {
        (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])
    }

    /// Random simple star-shaped polygons (concave in general), in a tilted plane: the ear
    /// clipping covers exactly the polygon's area with triangles of the polygon's winding.
    #[test]
    fn ear_clipping_covers_random_star_polygons() {
        let mut x: u64 = 88172645463325252;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..300 {
            let n = 4 + (rnd() * 30.0) as usize;
            let pts2: Vec<[f64; 2]> = (0..n)
                .map(|i| {
                    let a = std::f64::consts::TAU * (i as f64 + 0.3 * rnd()) / n as f64;
                    let r = 0.2 + rnd();
                    [r * a.cos(), r * a.sin()]
                })
                .collect();
            let poly_area: f64 = (0..n)
                .map(|i| {
                    let (a, b) = (pts2[i], pts2[(i + 1) % n]);
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum::<f64>()
                / 2.0;
            // Embed in the plane z = 0.3 x + 0.2 y (dominant axis z).
            let pts: Vec<[f32; 3]> = pts2
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, (0.3 * p[0] + 0.2 * p[1]) as f32])
                .collect();
            let tris = match triangulate(&pts) {
                Triangulation::Fan => (1..n - 1).map(|i| [0, i, i + 1]).collect(),
                Triangulation::Triangles(t) => t,
                Triangulation::FanFallback(w) => panic!("fallback: {w}"),
            };
            assert_eq!(tris.len(), n - 2);
            let q: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
            let mut sum = 0.0;
            for t in &tris {
                let a = area2([q[t[0]], q[t[1]], q[t[2]]]);
                assert!(a >= -1e-6, "flipped triangle {t:?} in {q:?}");
                sum += a / 2.0;
            }
            assert!((sum - poly_area).abs() < 1e-4, "area {sum} vs {poly_area}");
        }
    }

    #[test]
    fn convex_polygons_are_left_to_the_fan() {
        let sq = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert_eq!(triangulate(&sq), Triangulation::Fan);
        // clockwise too
        let cw: Vec<[f32; 3]> = sq.iter().rev().copied().collect();
        assert_eq!(triangulate(&cw), Triangulation::Fan);
        // a pentagram has only left turns but winds twice: not convex
        let star: Vec<[f32; 3]> = (0..5)
            .map(|i| {
                let a = std::f32::consts::TAU * (2 * i) as f32 / 5.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect();
        assert_ne!(triangulate(&star), Triangulation::Fan);
    }

    #[test]
    fn number_policy() {
        assert!(matches!(parse_num("1.0e"), Err(NumError::Parse)));
        assert!(matches!(parse_num("3.1+e2"), Err(NumError::Parse)));
        assert!(matches!(parse_num("nan"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("-inf"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("1e39"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("2e18"), Err(NumError::Enormous)));
        assert_eq!(parse_num("1e18").ok(), Some(1e18));
        assert_eq!(parse_num("-.5").ok(), Some(-0.5));
        assert_eq!(parse_num("5.").ok(), Some(5.0));
        assert_eq!(parse_num("+2E-3").ok(), Some(0.002));
    }
}
