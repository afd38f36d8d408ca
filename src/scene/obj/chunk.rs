//! First pass over one chunk of an OBJ file (chunks start at line boundaries and run in
//! parallel): every statement is read with line numbers; vertices are parsed and checked here,
//! faces are kept (compactly when written in the usual forms) for the second pass, which needs
//! the vertex counts of all earlier chunks.
//!
//! Each line is first tried by a fast reader that accepts only plain ASCII `v`/`vt`/`vn`/`f`
//! lines, comments and blank lines, whose meaning is obvious; anything else (continuations,
//! comments after data, other statements, odd syntax, bad numbers, non-ASCII or binary bytes)
//! goes through the full reader, which implements the input policy statement by statement.

use super::lines::{
    decode, fast_corner, fast_f32, is_space, line_at, parse_all, strip_comment, Decoded, MAX_COORD,
};
use super::problems::{Problems, MAX_CHUNK_GROUPS};

/// OBJ statements clustray knows and ignores without a warning.
const IGNORED_OBJ: &[&str] = &["o", "g", "s", "mg"];

/// `FaceRec::end` of a face kept as text (see [`Chunk::texts`]).
pub(crate) const TEXT_FACE: u32 = u32::MAX;

/// Material reference of faces after `usemtl` without a name (the default material).
pub(crate) const NO_MATERIAL: u32 = u32::MAX;

/// One face: its line (in the chunk, 1-based) and where its corners end in the chunk's
/// corner arrays ([`TEXT_FACE`] for faces kept as text).
#[derive(Clone, Copy, Debug)]
pub(crate) struct FaceRec {
    pub line: u32,
    pub end: u32,
}

/// Vertex counts of the chunk (so far) from face `face` on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct CountMark {
    pub face: u32,
    pub counts: [u32; 3],
}

/// What the first pass learns from one chunk. Lines are 1-based within the chunk.
#[derive(Debug)]
pub(crate) struct Chunk {
    /// Lines in the chunk.
    pub lines: usize,
    /// `v` positions (skipped ones are zero placeholders, listed in `bad`).
    pub positions: Vec<[f32; 3]>,
    /// Indices (in `positions`) of vertices skipped as bad.
    pub bad: Vec<u32>,
    /// `vt` values (u, v); one-value `vt` has v = 0; bad ones are zero.
    pub uvs: Vec<[f32; 2]>,
    /// `vn` values; bad ones are zero.
    pub normals: Vec<[f32; 3]>,
    /// Faces in order.
    pub faces: Vec<FaceRec>,
    /// Corner indices as written (0: absent), one entry per corner; `ct`/`cn` are empty when
    /// no corner of the chunk has a texture/normal index.
    pub cv: Vec<i32>,
    pub ct: Vec<i32>,
    pub cn: Vec<i32>,
    /// Faces not in the canonical forms: their corner tokens joined by spaces, in face order.
    pub texts: Vec<String>,
    /// The chunk's vertex counts, recorded before each face where they changed.
    pub marks: Vec<CountMark>,
    /// `usemtl` switches: from face `.0` on, material `.1` (an index in `mat_names` or
    /// [`NO_MATERIAL`]).
    pub switches: Vec<(u32, u32)>,
    /// Distinct `usemtl` names in the chunk with their first line.
    pub mat_names: Vec<(String, usize)>,
    /// `mtllib` arguments with their line.
    pub mtllibs: Vec<(String, usize)>,
    /// `l` and `p` statements dropped.
    pub lines_points: u64,
    /// Upper bound on the triangles: `n - 2` summed over faces of `n >= 3` corners.
    pub tri_bound: u64,
    /// Strict problems (errors unless lenient), always-warnings and unsupported statements.
    pub strict: Problems,
    pub notes: Problems,
    pub unsupported: Problems,
    /// Lines read as Latin-1, and the first of them.
    pub latin1: usize,
    pub latin1_first: usize,
    /// The line of a statement that is the last line of a file without final newline.
    pub truncated_line: Option<u32>,
}

impl Chunk {
    fn new() -> Chunk {
        Chunk {
            lines: 0,
            positions: Vec::new(),
            bad: Vec::new(),
            uvs: Vec::new(),
            normals: Vec::new(),
            faces: Vec::new(),
            cv: Vec::new(),
            ct: Vec::new(),
            cn: Vec::new(),
            texts: Vec::new(),
            marks: Vec::new(),
            switches: Vec::new(),
            mat_names: Vec::new(),
            mtllibs: Vec::new(),
            lines_points: 0,
            tri_bound: 0,
            strict: Problems::with_cap(MAX_CHUNK_GROUPS),
            notes: Problems::with_cap(MAX_CHUNK_GROUPS),
            unsupported: Problems::with_cap(MAX_CHUNK_GROUPS),
            latin1: 0,
            latin1_first: 0,
            truncated_line: None,
        }
    }

    fn counts(&self) -> [u32; 3] {
        [
            self.positions.len() as u32,
            self.uvs.len() as u32,
            self.normals.len() as u32,
        ]
    }

    /// Records a face about to be added: the count mark, the triangle bound.
    fn begin_face(&mut self, corners: usize) {
        let counts = self.counts();
        if self.marks.last().map(|m| m.counts) != Some(counts) {
            self.marks.push(CountMark {
                face: self.faces.len() as u32,
                counts,
            });
        }
        self.tri_bound += corners.saturating_sub(2) as u64;
    }

    /// Adds a face of canonical corners (already pushed to `cv` and, when present, `ct`/`cn`).
    fn end_compact_face(&mut self, line: usize) {
        self.faces.push(FaceRec {
            line: line as u32,
            end: self.cv.len() as u32,
        });
    }

    /// Appends one corner, growing `ct`/`cn` when the first texture/normal index shows up.
    #[inline]
    fn push_corner(&mut self, [v, t, n]: [i32; 3]) {
        self.cv.push(v);
        if t != 0 || !self.ct.is_empty() {
            self.ct.resize(self.cv.len() - 1, 0);
            self.ct.push(t);
        }
        if n != 0 || !self.cn.is_empty() {
            self.cn.resize(self.cv.len() - 1, 0);
            self.cn.push(n);
        }
    }

    /// Drops corners pushed after `len` (a face the fast reader gave up on).
    fn truncate_corners(&mut self, len: usize) {
        self.cv.truncate(len);
        self.ct.truncate(len);
        self.cn.truncate(len);
    }

    /// Pads `ct`/`cn` to the corner count (they only grow when used).
    fn finish(&mut self) {
        if !self.ct.is_empty() {
            self.ct.resize(self.cv.len(), 0);
        }
        if !self.cn.is_empty() {
            self.cn.resize(self.cv.len(), 0);
        }
    }
}

/// Reads one chunk. `bytes` starts at a line start and ends after a line separator (or at the
/// end of the file); `sep` is the file's line separator.
pub(crate) fn parse_chunk(bytes: &[u8], sep: u8) -> Chunk {
    let mut c = Chunk::new();
    let mut pos = 0;
    let mut joined = String::new();
    while pos < bytes.len() {
        c.lines += 1;
        if let Some(next) = fast_line(&mut c, bytes, pos, sep) {
            pos = next;
            continue;
        }
        pos = full_statement(&mut c, bytes, pos, sep, &mut joined);
    }
    c.finish();
    c
}

// ---------------------------------------------------------------------------------------------
// The fast reader

/// Reads the plain line at `pos` and returns the position after it, or `None` (nothing
/// recorded) when the line needs the full reader.
#[inline]
fn fast_line(c: &mut Chunk, bytes: &[u8], pos: usize, sep: u8) -> Option<usize> {
    let mut r = Cursor {
        b: bytes,
        i: pos,
        sep,
    };
    r.skip_space();
    match r.peek() {
        None | Some(b'\r') => r.end(),
        Some(b) if b == sep => r.end(),
        Some(b'#') => r.comment(),
        Some(b'v') => {
            r.i += 1;
            match r.peek()? {
                b if is_space(b) => {
                    let p = r.numbers::<3>(3)?;
                    let end = r.end()?;
                    c.positions.push(p);
                    Some(end)
                }
                b't' => {
                    r.i += 1;
                    if !is_space(r.peek()?) {
                        return None;
                    }
                    let t = r.numbers::<3>(1)?;
                    let end = r.end()?;
                    c.uvs.push([t[0], t[1]]);
                    Some(end)
                }
                b'n' => {
                    r.i += 1;
                    if !is_space(r.peek()?) {
                        return None;
                    }
                    let n = r.numbers::<3>(3)?;
                    let end = r.end()?;
                    c.normals.push(n);
                    Some(end)
                }
                _ => None,
            }
        }
        Some(b'f') => {
            r.i += 1;
            if !is_space(r.peek()?) {
                return None;
            }
            let start = c.cv.len();
            let mut corners = 0usize;
            let counts = c.counts();
            loop {
                r.skip_space();
                let tok = r.token();
                if tok.is_empty() {
                    break;
                }
                match fast_corner(tok) {
                    Some(corner) => {
                        c.push_corner(corner);
                        corners += 1;
                    }
                    None => {
                        c.truncate_corners(start);
                        return None;
                    }
                }
            }
            let Some(end) = r.end() else {
                c.truncate_corners(start);
                return None;
            };
            // The marks see the counts before the corners were pushed (they are unchanged).
            debug_assert_eq!(counts, c.counts());
            c.begin_face(corners);
            c.end_compact_face(c.lines);
            Some(end)
        }
        _ => None,
    }
}

/// A position in the chunk for the fast reader.
struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
    sep: u8,
}

impl Cursor<'_> {
    #[inline]
    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    #[inline]
    fn skip_space(&mut self) {
        while self.i < self.b.len() && is_space(self.b[self.i]) {
            self.i += 1;
        }
    }

    /// The bytes up to the next space or line end.
    #[inline]
    fn token(&mut self) -> &[u8] {
        let s = self.i;
        while self.i < self.b.len() {
            let b = self.b[self.i];
            if is_space(b) || b == self.sep || b == b'\r' {
                break;
            }
            self.i += 1;
        }
        &self.b[s..self.i]
    }

    /// After trailing spaces, the line must end here; returns the position after its
    /// separator. A `\r` is accepted only right before a `\n` separator.
    #[inline]
    fn end(&mut self) -> Option<usize> {
        self.skip_space();
        match self.peek() {
            None => Some(self.i),
            Some(b) if b == self.sep => Some(self.i + 1),
            Some(b'\r') if self.sep == b'\n' && self.b.get(self.i + 1) == Some(&b'\n') => {
                Some(self.i + 2)
            }
            _ => None,
        }
    }

    /// Between `min` and `N` plain decimals, then the line's end (not consumed); missing ones
    /// are 0.
    #[inline]
    fn numbers<const N: usize>(&mut self, min: usize) -> Option<[f32; N]> {
        let mut out = [0.0f32; N];
        let mut k = 0;
        loop {
            self.skip_space();
            let tok = self.token();
            if tok.is_empty() {
                break;
            }
            if k == N {
                return None;
            }
            out[k] = fast_f32(tok)?;
            k += 1;
        }
        (k >= min).then_some(out)
    }

    /// A comment line: plain printable ASCII to its end, not ending in `\` (a continuation).
    #[inline]
    fn comment(&mut self) -> Option<usize> {
        let s = self.i;
        while self.i < self.b.len() {
            let b = self.b[self.i];
            if b == self.sep || b == b'\r' {
                break;
            }
            if !(0x20..0x7F).contains(&b) && !is_space(b) {
                return None;
            }
            self.i += 1;
        }
        if self.i > s && self.b[self.i - 1] == b'\\' {
            return None;
        }
        self.end()
    }
}

// ---------------------------------------------------------------------------------------------
// The full reader

/// Reads the statement starting at `pos` (joining `\` continuations), records it, and returns
/// the position after it. `c.lines` is the statement's first line on entry and its last on
/// return.
fn full_statement(c: &mut Chunk, bytes: &[u8], pos: usize, sep: u8, joined: &mut String) -> usize {
    let lineno = c.lines;
    let mut pos = pos;
    let mut binary: Option<(u8, usize)> = None;
    let mut first_ended = true;
    joined.clear();
    let mut first = true;
    loop {
        let (raw, next, ended) = line_at(bytes, pos, sep);
        if first {
            first_ended = ended;
            first = false;
        } else {
            c.lines += 1;
        }
        pos = next;
        match decode(raw) {
            Decoded::Binary(b, col) => {
                binary = Some((b, col));
                break;
            }
            Decoded::Text(t, is_latin1) => {
                if is_latin1 {
                    c.latin1 += 1;
                    if c.latin1_first == 0 {
                        c.latin1_first = c.lines;
                    }
                }
                match t.strip_suffix('\\') {
                    Some(head) if pos < bytes.len() => {
                        joined.push_str(head);
                        joined.push(' ');
                    }
                    _ => {
                        joined.push_str(&t);
                        break;
                    }
                }
            }
        }
    }
    let truncated = if first_ended {
        ""
    } else {
        c.truncated_line = Some(lineno as u32);
        " (last line, no newline: the file may be truncated)"
    };
    if let Some((b, col)) = binary {
        c.strict.add_with("binary data", lineno, || {
            format!("binary data (byte 0x{b:02X} at column {col}); not a text OBJ file")
        });
        return pos;
    }
    statement(c, lineno, strip_comment(joined), truncated);
    pos
}

/// Records one statement (comment stripped) that starts on line `lineno`.
fn statement(c: &mut Chunk, lineno: usize, text: &str, truncated: &str) {
    let toks: Vec<&str> = text.split_whitespace().collect();
    let Some(&kw) = toks.first() else {
        return;
    };
    let args = &toks[1..];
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
                    // Vertex colours (`v x y z r g b`) are read and ignored.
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
                Ok(p) => c.positions.push(p),
                Err((kind, msg)) => {
                    c.strict.add(kind, lineno, format!("{msg}{truncated}"));
                    c.bad.push(c.positions.len() as u32);
                    c.positions.push([0.0; 3]);
                }
            }
        }
        "vt" => {
            let res = if (1..=3).contains(&args.len()) {
                parse_all(args)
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
                Ok(v) => c.uvs.push([v[0], v.get(1).copied().unwrap_or(0.0)]),
                Err((kind, msg)) => {
                    c.strict.add(kind, lineno, format!("{msg}{truncated}"));
                    c.uvs.push([0.0; 2]);
                }
            }
        }
        "vn" => {
            let res = if args.len() == 3 {
                parse_all(args)
            } else {
                Err((
                    "bad normal",
                    format!("normal needs 3 values, found {}", args.len()),
                ))
            };
            match res {
                Ok(v) => c.normals.push([v[0], v[1], v[2]]),
                Err((kind, msg)) => {
                    c.strict.add(kind, lineno, format!("{msg}{truncated}"));
                    // A zero normal makes shading use the geometric normal.
                    c.normals.push([0.0; 3]);
                }
            }
        }
        "f" | "fo" => {
            c.begin_face(args.len());
            let compact: Option<Vec<[i32; 3]>> =
                args.iter().map(|a| fast_corner(a.as_bytes())).collect();
            match compact {
                Some(corners) => {
                    for corner in corners {
                        c.push_corner(corner);
                    }
                    c.end_compact_face(lineno);
                }
                None => {
                    c.texts.push(args.join(" "));
                    c.faces.push(FaceRec {
                        line: lineno as u32,
                        end: TEXT_FACE,
                    });
                }
            }
        }
        "l" | "p" => c.lines_points += 1,
        "mtllib" | "usemtl" => {
            let name = text.trim_start()[kw.len()..].trim();
            if name.is_empty() {
                c.notes.add(
                    "statement without a name",
                    lineno,
                    format!("'{kw}' without a name"),
                );
                if kw == "usemtl" {
                    // Following faces get the default material, not the previous one.
                    c.switches.push((c.faces.len() as u32, NO_MATERIAL));
                }
            } else if kw == "mtllib" {
                c.mtllibs.push((name.to_string(), lineno));
            } else {
                let id = match c.mat_names.iter().position(|(n, _)| n == name) {
                    Some(i) => i,
                    None => {
                        c.mat_names.push((name.to_string(), lineno));
                        c.mat_names.len() - 1
                    }
                };
                c.switches.push((c.faces.len() as u32, id as u32));
            }
        }
        k if IGNORED_OBJ.contains(&k) => {}
        _ => {
            let kw: String = kw.chars().take(40).collect();
            c.unsupported.add(
                &format!("unsupported statement '{kw}' ignored"),
                lineno,
                format!("'{}'", text.trim().chars().take(80).collect::<String>()),
            );
        }
    }
}

/// The chunk boundaries for `bytes` split into about `parts` pieces: each piece starts right
/// after a line separator whose line does not end in `\` (so no statement spans two pieces).
pub(crate) fn boundaries(bytes: &[u8], sep: u8, parts: usize) -> Vec<usize> {
    let mut cuts = vec![0];
    let step = bytes.len() / parts.max(1);
    let mut target = step;
    while step > 0 && target < bytes.len() {
        let from = target.max(*cuts.last().unwrap_or(&0));
        let mut p = from;
        let cut = loop {
            match bytes[p..].iter().position(|&b| b == sep) {
                None => break None,
                Some(i) => {
                    let at = p + i; // the separator
                    let line_end = if sep == b'\n' && at > 0 && bytes[at - 1] == b'\r' {
                        at - 1
                    } else {
                        at
                    };
                    if line_end > 0 && bytes[line_end - 1] == b'\\' {
                        p = at + 1;
                        continue;
                    }
                    break Some(at + 1);
                }
            }
        };
        match cut {
            Some(c) if c < bytes.len() => {
                if c > *cuts.last().unwrap_or(&0) {
                    cuts.push(c);
                }
                target = c + step;
            }
            _ => break,
        }
    }
    cuts.push(bytes.len());
    cuts
}
