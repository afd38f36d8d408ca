//! Stored ray streams on disk: a small little-endian binary format with a header, and a
//! plain-text (CSV) variant for small files, so that other renderers can hand their rays to
//! `clustray bench --rays-file` and the bench can write its own workload (`--dump-rays`).
//!
//! # Binary format (version 1, all fields little-endian)
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic, the ASCII bytes `CLRAYSTR` |
//! | 8 | 4 | `u32` version = 1 |
//! | 12 | 4 | `u32` flags: bit 0 = a label column, bit 1 = a `prev_len` column; other bits 0 |
//! | 16 | 8 | `u64` number of rays |
//! | 24 | 4 | `u32` bytes per record: 32, plus 4 for each column the flags announce |
//! | 28 | 4 | `u32` reserved, 0 |
//! | 32 | n x record | the rays |
//!
//! A record is `f32 origin[3], f32 tnear, f32 direction[3], f32 tfar` (the layout of the C
//! ABI's `clustray_ray`, so a C array of them is written as is), then, when announced, the
//! label (`u8 kind` 0 = none, 1 = camera, 2 = bounce, 3 = shadow, 4 = photon; `u8 depth`;
//! `u16` 0) and `f32 prev_len`. A bounce ray of depth N continues a path after its Nth
//! scattering event; a shadow ray of depth N is the next-event ray of the Nth scattering
//! vertex; camera rays have depth 0; a photon ray of depth N is the Nth segment of a photon's
//! path (depth 1 leaves the emitter, depth N + 1 leaves its Nth bounce). `prev_len` is the length (world units) of the path segment that ended where the ray
//! starts — the previous depth's hit distance — or NaN when unknown; the termination-point
//! ordering uses it. The file holds exactly `32 + n * record` bytes.
//!
//! # Text format
//!
//! ```text
//! # clustray rays v1
//! ox,oy,oz,dx,dy,dz,tnear,tfar,label,prev_len
//! 0.5,0.2,0.1,0,1,0,0,inf,bounce1,2.25
//! ```
//!
//! The first line is the magic; the second names the columns: the first eight always, then
//! `label` and/or `prev_len` in that order. Labels are `camera`, `bounceN`, `shadowN`, `photonN`
//! or empty; numbers are decimal (`inf` allowed for `tfar`, `nan` for an unknown `prev_len`).
//! Lines starting with `#` and empty lines are skipped.
//!
//! # Validity
//! Every ray must have a finite origin, a finite non-zero direction, `0 <= tnear <= tfar` and
//! `tfar` finite or `+inf`; `prev_len` is NaN or `>= 0`. A file that breaks any rule is rejected
//! with the byte offset (and, for text, the line) of the first bad field: a ray file is a
//! measurement input, and silently dropping or fixing rays would change what is measured.

use crate::image_io::write_bytes_atomic;
use std::fmt;
use std::path::{Path, PathBuf};

/// The binary format's magic bytes.
pub const MAGIC: [u8; 8] = *b"CLRAYSTR";
/// The first line of the text format.
pub const TEXT_MAGIC: &str = "# clustray rays v1";
/// The binary format's version.
pub const VERSION: u32 = 1;
/// Bytes of the binary header.
pub const HEADER_BYTES: usize = 32;
/// Flag bit: records carry a label.
pub const FLAG_LABEL: u32 = 1;
/// Flag bit: records carry `prev_len`.
pub const FLAG_PREV_LEN: u32 = 2;
/// Bytes of a record's ray part.
const RAY_BYTES: usize = 32;

/// Why a ray label (a stream name or the binary `(kind, depth)` bytes) is not valid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LabelError {
    /// A `bounceN`/`shadowN`/`photonN` name whose depth N is not a whole number from 1 to 255.
    #[error("label '{label}': the depth must be a whole number from 1 to 255")]
    BadDepth {
        /// The name as given.
        label: String,
    },
    /// A name that is none of `camera`, `bounceN`, `shadowN`, `photonN`, `rays` or empty.
    #[error("label '{label}' is not camera, bounceN, shadowN, photonN or empty")]
    UnknownName {
        /// The name as given.
        label: String,
    },
    /// Binary kind 0 (none) or 1 (camera) with a depth other than 0.
    #[error("label kind {kind} must have depth 0, not {depth}")]
    DepthNotZero {
        /// The kind byte.
        kind: u8,
        /// The depth byte.
        depth: u8,
    },
    /// Binary kind 2 (bounce), 3 (shadow) or 4 (photon) with depth 0.
    #[error("a bounce, shadow or photon label needs a depth of at least 1")]
    MissingDepth {
        /// The kind byte.
        kind: u8,
    },
    /// A binary kind other than 0 to 4.
    #[error("label kind {kind} is not 0 (none), 1 (camera), 2 (bounce), 3 (shadow) or 4 (photon)")]
    UnknownKind {
        /// The kind byte.
        kind: u8,
    },
}

/// The first invalid ray of a list ([`validate`]): which one, which field, and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("ray {index}: {message}")]
pub struct InvalidRay {
    /// The ray's index in the list.
    pub index: usize,
    /// The field that breaks a rule (`origin x`, `tnear`, `direction y`, `tfar`,
    /// `prev_len`...), as [`StoredRay::problem`] names it.
    pub field: &'static str,
    /// What is wrong, naming the field and its value ("tnear is -1, must be finite and >= 0").
    pub message: String,
}

/// What a stored ray is, for grouping a file into streams.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum RayLabel {
    /// No label: the file's rays form one closest-hit stream.
    #[default]
    Unlabelled,
    /// A camera (primary) ray.
    Camera,
    /// A continuation ray after scattering event N (1-based): a closest-hit query.
    Bounce(u8),
    /// The next-event (shadow) ray of scattering vertex N: an occlusion query.
    Shadow(u8),
    /// Segment N (1-based) of a photon's path from an emitter: a closest-hit query.
    Photon(u8),
}

impl RayLabel {
    /// The stream name: `rays`, `camera`, `bounceN`, `shadowN`, `photonN`.
    pub fn name(self) -> String {
        match self {
            RayLabel::Unlabelled => "rays".to_string(),
            RayLabel::Camera => "camera".to_string(),
            RayLabel::Bounce(d) => format!("bounce{d}"),
            RayLabel::Shadow(d) => format!("shadow{d}"),
            RayLabel::Photon(d) => format!("photon{d}"),
        }
    }

    /// True for occlusion queries (shadow rays).
    pub fn is_shadow(self) -> bool {
        matches!(self, RayLabel::Shadow(_))
    }

    /// Parses a stream name (`camera`, `bounce2`, `shadow1`, `photon3`; empty or `rays` =
    /// unlabelled).
    pub fn parse(s: &str) -> Result<RayLabel, LabelError> {
        let depth = |rest: &str| -> Result<u8, LabelError> {
            match rest.parse::<u8>() {
                Ok(d) if d >= 1 => Ok(d),
                _ => Err(LabelError::BadDepth {
                    label: s.to_string(),
                }),
            }
        };
        match s {
            "" | "rays" => Ok(RayLabel::Unlabelled),
            "camera" => Ok(RayLabel::Camera),
            _ if s.starts_with("bounce") => Ok(RayLabel::Bounce(depth(&s[6..])?)),
            _ if s.starts_with("shadow") => Ok(RayLabel::Shadow(depth(&s[6..])?)),
            _ if s.starts_with("photon") => Ok(RayLabel::Photon(depth(&s[6..])?)),
            _ => Err(LabelError::UnknownName {
                label: s.to_string(),
            }),
        }
    }

    /// The binary `(kind, depth)` bytes.
    pub fn to_bytes(self) -> (u8, u8) {
        match self {
            RayLabel::Unlabelled => (0, 0),
            RayLabel::Camera => (1, 0),
            RayLabel::Bounce(d) => (2, d),
            RayLabel::Shadow(d) => (3, d),
            RayLabel::Photon(d) => (4, d),
        }
    }

    /// Decodes the binary `(kind, depth)` bytes.
    pub fn from_bytes(kind: u8, depth: u8) -> Result<RayLabel, LabelError> {
        match (kind, depth) {
            (0, 0) => Ok(RayLabel::Unlabelled),
            (1, 0) => Ok(RayLabel::Camera),
            (2, d) if d >= 1 => Ok(RayLabel::Bounce(d)),
            (3, d) if d >= 1 => Ok(RayLabel::Shadow(d)),
            (4, d) if d >= 1 => Ok(RayLabel::Photon(d)),
            (0 | 1, depth) => Err(LabelError::DepthNotZero { kind, depth }),
            (2..=4, _) => Err(LabelError::MissingDepth { kind }),
            _ => Err(LabelError::UnknownKind { kind }),
        }
    }

    /// Order of streams in a workload: camera, then per depth its bounce, shadow and photon
    /// rays, unlabelled rays last.
    pub fn stream_rank(self) -> (u16, u8) {
        match self {
            RayLabel::Camera => (0, 0),
            RayLabel::Bounce(d) => (d as u16, 0),
            RayLabel::Shadow(d) => (d as u16, 1),
            RayLabel::Photon(d) => (d as u16, 2),
            RayLabel::Unlabelled => (u16::MAX, 0),
        }
    }
}

/// One stored ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoredRay {
    /// Origin.
    pub org: [f32; 3],
    /// Start of the interval.
    pub tnear: f32,
    /// Direction (need not be normalised).
    pub dir: [f32; 3],
    /// End of the interval (`+inf` allowed).
    pub tfar: f32,
    /// What the ray is.
    pub label: RayLabel,
    /// Length of the path segment that ended at the origin (NaN = unknown).
    pub prev_len: f32,
}

impl StoredRay {
    /// Why the ray is not valid (see the module docs), naming the field; `None` if it is.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        let names = ["origin x", "origin y", "origin z"];
        for (i, &v) in self.org.iter().enumerate() {
            if !v.is_finite() {
                return Some((names[i], format!("{} is {v}, must be finite", names[i])));
            }
        }
        if self.tnear.is_nan() || !(self.tnear >= 0.0) || self.tnear == f32::INFINITY {
            return Some((
                "tnear",
                format!("tnear is {}, must be finite and >= 0", self.tnear),
            ));
        }
        let names = ["direction x", "direction y", "direction z"];
        for (i, &v) in self.dir.iter().enumerate() {
            if !v.is_finite() {
                return Some((names[i], format!("{} is {v}, must be finite", names[i])));
            }
        }
        if self.dir == [0.0; 3] {
            return Some(("direction x", "the direction is zero".into()));
        }
        if self.tfar.is_nan() || self.tfar < self.tnear {
            return Some((
                "tfar",
                format!(
                    "tfar is {}, must be >= tnear ({}) or inf",
                    self.tfar, self.tnear
                ),
            ));
        }
        if self.prev_len < 0.0 {
            return Some((
                "prev_len",
                format!(
                    "prev_len is {}, must be >= 0 or nan (unknown)",
                    self.prev_len
                ),
            ));
        }
        None
    }
}

/// Which optional columns a file carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Columns {
    /// The label column.
    pub label: bool,
    /// The `prev_len` column.
    pub prev_len: bool,
}

impl Columns {
    fn flags(self) -> u32 {
        (u32::from(self.label) * FLAG_LABEL) | (u32::from(self.prev_len) * FLAG_PREV_LEN)
    }

    /// Bytes of one binary record with these columns.
    pub fn record_bytes(self) -> usize {
        RAY_BYTES + 4 * usize::from(self.label) + 4 * usize::from(self.prev_len)
    }
}

/// A ray file's contents.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RayFile {
    /// The rays, in file order.
    pub rays: Vec<StoredRay>,
    /// The optional columns present.
    pub columns: Columns,
}

/// A ray file that cannot be read: the file, where (byte offset, and line for text), and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RayFileError {
    /// The file.
    pub path: PathBuf,
    /// Byte offset of the problem in the file.
    pub offset: u64,
    /// 1-based line (text files).
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for RayFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.path.display())?;
        if let Some(l) = self.line {
            write!(f, "line {l}, ")?;
        }
        write!(f, "byte offset {}: {}", self.offset, self.message)
    }
}

impl std::error::Error for RayFileError {}

/// Output format of [`write()`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// The binary format.
    Binary,
    /// The text (CSV) format.
    Text,
}

impl Format {
    /// Text for a path ending in `.csv` or `.txt`, binary otherwise.
    pub fn for_path(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("csv") || e.eq_ignore_ascii_case("txt") => {
                Format::Text
            }
            _ => Format::Binary,
        }
    }
}

/// Reads a ray file (binary or text, told apart by its first bytes).
pub fn read(path: &Path) -> Result<RayFile, RayFileError> {
    let bytes = std::fs::read(path).map_err(|e| RayFileError {
        path: path.to_path_buf(),
        offset: 0,
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    parse(&bytes, path)
}

/// Parses the bytes of a ray file; `path` only names it in errors.
pub fn parse(bytes: &[u8], path: &Path) -> Result<RayFile, RayFileError> {
    if bytes.starts_with(&MAGIC) {
        parse_binary(bytes, path)
    } else if bytes.starts_with(TEXT_MAGIC.as_bytes()) {
        parse_text(bytes, path)
    } else {
        let shown: String = bytes
            .iter()
            .take(8)
            .map(|&b| {
                if b.is_ascii_graphic() {
                    (b as char).to_string()
                } else {
                    format!("\\x{b:02x}")
                }
            })
            .collect();
        Err(RayFileError {
            path: path.to_path_buf(),
            offset: 0,
            line: None,
            message: format!(
                "not a clustray ray file: starts with '{shown}' (expected the magic 'CLRAYSTR' \
                 of the binary format or the first line '{TEXT_MAGIC}')"
            ),
        })
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut w = [0u8; 4];
    w.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(w)
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(b, at))
}

fn parse_binary(bytes: &[u8], path: &Path) -> Result<RayFile, RayFileError> {
    let err = |offset: usize, message: String| RayFileError {
        path: path.to_path_buf(),
        offset: offset as u64,
        line: None,
        message,
    };
    if bytes.len() < HEADER_BYTES {
        return Err(err(
            bytes.len(),
            format!(
                "truncated header: the file ends after {} bytes, the header is {HEADER_BYTES}",
                bytes.len()
            ),
        ));
    }
    let version = u32_at(bytes, 8);
    if version != VERSION {
        return Err(err(
            8,
            format!("version {version} is not supported (this build reads version {VERSION})"),
        ));
    }
    let flags = u32_at(bytes, 12);
    if flags & !(FLAG_LABEL | FLAG_PREV_LEN) != 0 {
        return Err(err(
            12,
            format!("unknown flag bits 0x{flags:08x} (only bit 0 = label and bit 1 = prev_len)"),
        ));
    }
    let columns = Columns {
        label: flags & FLAG_LABEL != 0,
        prev_len: flags & FLAG_PREV_LEN != 0,
    };
    let mut c = [0u8; 8];
    c.copy_from_slice(&bytes[16..24]);
    let count = u64::from_le_bytes(c);
    let rec = u32_at(bytes, 24) as usize;
    if rec != columns.record_bytes() {
        return Err(err(
            24,
            format!(
                "record size {rec} does not match the flags (0x{flags:x} means {} bytes)",
                columns.record_bytes()
            ),
        ));
    }
    if u32_at(bytes, 28) != 0 {
        return Err(err(28, "reserved header field is not 0".into()));
    }
    let data = (bytes.len() - HEADER_BYTES) as u64;
    let need = count.checked_mul(rec as u64);
    match need {
        Some(n) if n == data => {}
        Some(n) if n > data => {
            let whole = data / rec as u64;
            return Err(err(
                bytes.len(),
                format!(
                    "truncated: the header announces {count} rays ({n} bytes of records) but the \
                     file ends after {whole} whole rays{}",
                    if !data.is_multiple_of(rec as u64) {
                        format!(", inside ray {whole}")
                    } else {
                        String::new()
                    }
                ),
            ));
        }
        Some(n) => {
            return Err(err(
                HEADER_BYTES + n as usize,
                format!(
                    "{} bytes after the last of the {count} rays the header announces",
                    data - n
                ),
            ))
        }
        None => return Err(err(16, format!("ray count {count} is impossibly large"))),
    }
    let mut rays = Vec::with_capacity(count as usize);
    for i in 0..count as usize {
        let at = HEADER_BYTES + i * rec;
        let f = |k: usize| f32_at(bytes, at + 4 * k);
        let mut o = RAY_BYTES;
        let label = if columns.label {
            let (kind, depth) = (bytes[at + o], bytes[at + o + 1]);
            let reserved = u16::from_le_bytes([bytes[at + o + 2], bytes[at + o + 3]]);
            if reserved != 0 {
                return Err(err(
                    at + o + 2,
                    format!("ray {i}: reserved label bytes are not 0"),
                ));
            }
            let l = RayLabel::from_bytes(kind, depth)
                .map_err(|m| err(at + o, format!("ray {i}: {m}")))?;
            o += 4;
            l
        } else {
            RayLabel::Unlabelled
        };
        let prev_len = if columns.prev_len {
            f32_at(bytes, at + o)
        } else {
            f32::NAN
        };
        let r = StoredRay {
            org: [f(0), f(1), f(2)],
            tnear: f(3),
            dir: [f(4), f(5), f(6)],
            tfar: f(7),
            label,
            prev_len,
        };
        if let Some((field, m)) = r.problem() {
            let k = field_index(field, o);
            return Err(err(at + k, format!("ray {i}: {m}")));
        }
        rays.push(r);
    }
    Ok(RayFile { rays, columns })
}

/// Byte offset of a field within a binary record (`prev_at`: offset of `prev_len`).
fn field_index(field: &str, prev_at: usize) -> usize {
    match field {
        "origin x" => 0,
        "origin y" => 4,
        "origin z" => 8,
        "tnear" => 12,
        "direction x" => 16,
        "direction y" => 20,
        "direction z" => 24,
        "tfar" => 28,
        "prev_len" => prev_at,
        _ => 0,
    }
}

const REQUIRED: [&str; 8] = ["ox", "oy", "oz", "dx", "dy", "dz", "tnear", "tfar"];

fn parse_text(bytes: &[u8], path: &Path) -> Result<RayFile, RayFileError> {
    let err = |offset: usize, line: usize, message: String| RayFileError {
        path: path.to_path_buf(),
        offset: offset as u64,
        line: Some(line),
        message,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let at = e.valid_up_to();
        let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        err(at, line, "not UTF-8 text".into())
    })?;
    let mut columns = None;
    let mut rays = Vec::new();
    let mut offset = 0usize;
    for (li, raw) in text.split_inclusive('\n').enumerate() {
        let line_no = li + 1;
        let start = offset;
        offset += raw.len();
        let line = raw.trim_end_matches(['\n', '\r']);
        if li == 0 {
            if line.trim_end() != TEXT_MAGIC {
                return Err(err(
                    start,
                    line_no,
                    format!("the first line must be '{TEXT_MAGIC}'"),
                ));
            }
            continue;
        }
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let Some(cols) = columns else {
            let names: Vec<&str> = fields.iter().map(|s| s.trim()).collect();
            let extra = &names[names.len().min(8)..];
            let c = Columns {
                label: extra.first() == Some(&"label"),
                prev_len: extra.last() == Some(&"prev_len"),
            };
            let expected_extra = usize::from(c.label) + usize::from(c.prev_len);
            if names.len() < 8 || names[..8] != REQUIRED || extra.len() != expected_extra {
                return Err(err(
                    start,
                    line_no,
                    format!(
                        "column header '{}' must be '{}' optionally followed by ',label' and/or \
                         ',prev_len'",
                        line,
                        REQUIRED.join(",")
                    ),
                ));
            }
            columns = Some(c);
            continue;
        };
        let want = 8 + usize::from(cols.label) + usize::from(cols.prev_len);
        if fields.len() != want {
            return Err(err(
                start,
                line_no,
                format!("{} fields, the column header has {want}", fields.len()),
            ));
        }
        // Byte offset of field k on this line.
        let field_at =
            |k: usize| -> usize { start + fields[..k].iter().map(|f| f.len() + 1).sum::<usize>() };
        let mut v = [0f32; 8];
        for (k, slot) in v.iter_mut().enumerate() {
            let s = fields[k].trim();
            *slot = s.parse::<f32>().map_err(|_| {
                err(
                    field_at(k),
                    line_no,
                    format!("{} = '{s}' is not a number", REQUIRED[k]),
                )
            })?;
        }
        let mut k = 8;
        let label = if cols.label {
            let s = fields[k].trim();
            let l = RayLabel::parse(s).map_err(|e| err(field_at(k), line_no, e.to_string()))?;
            k += 1;
            l
        } else {
            RayLabel::Unlabelled
        };
        let prev_len = if cols.prev_len {
            let s = fields[k].trim();
            s.parse::<f32>().map_err(|_| {
                err(
                    field_at(k),
                    line_no,
                    format!("prev_len = '{s}' is not a number"),
                )
            })?
        } else {
            f32::NAN
        };
        let r = StoredRay {
            org: [v[0], v[1], v[2]],
            dir: [v[3], v[4], v[5]],
            tnear: v[6],
            tfar: v[7],
            label,
            prev_len,
        };
        if let Some((field, m)) = r.problem() {
            let k = match field {
                "origin x" => 0,
                "origin y" => 1,
                "origin z" => 2,
                "direction x" => 3,
                "direction y" => 4,
                "direction z" => 5,
                "tnear" => 6,
                "tfar" => 7,
                _ => want - 1,
            };
            return Err(err(
                field_at(k),
                line_no,
                format!("ray {}: {m}", rays.len()),
            ));
        }
        rays.push(r);
    }
    let Some(columns) = columns else {
        return Err(err(offset, 2, "no column header line".into()));
    };
    Ok(RayFile { rays, columns })
}

/// The binary encoding of `rays` with the given columns.
pub fn encode_binary(rays: &[StoredRay], columns: Columns) -> Vec<u8> {
    let rec = columns.record_bytes();
    let mut out = Vec::with_capacity(HEADER_BYTES + rays.len() * rec);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&columns.flags().to_le_bytes());
    out.extend_from_slice(&(rays.len() as u64).to_le_bytes());
    out.extend_from_slice(&(rec as u32).to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    for r in rays {
        for v in r
            .org
            .iter()
            .chain([&r.tnear])
            .chain(&r.dir)
            .chain([&r.tfar])
        {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if columns.label {
            let (k, d) = r.label.to_bytes();
            out.extend_from_slice(&[k, d, 0, 0]);
        }
        if columns.prev_len {
            out.extend_from_slice(&r.prev_len.to_le_bytes());
        }
    }
    out
}

/// The text encoding of `rays` with the given columns (floats printed exactly: they read back
/// bit for bit).
pub fn encode_text(rays: &[StoredRay], columns: Columns) -> String {
    use std::fmt::Write as _;
    let mut s = format!("{TEXT_MAGIC}\n{}", REQUIRED.join(","));
    if columns.label {
        s.push_str(",label");
    }
    if columns.prev_len {
        s.push_str(",prev_len");
    }
    s.push('\n');
    for r in rays {
        let v = [
            r.org[0], r.org[1], r.org[2], r.dir[0], r.dir[1], r.dir[2], r.tnear, r.tfar,
        ];
        let nums: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        let _ = write!(s, "{}", nums.join(","));
        if columns.label {
            let name = match r.label {
                RayLabel::Unlabelled => String::new(),
                l => l.name(),
            };
            let _ = write!(s, ",{name}");
        }
        if columns.prev_len {
            let _ = write!(s, ",{:?}", r.prev_len);
        }
        s.push('\n');
    }
    s
}

/// Checks every ray (see the module docs); the error names the first bad ray and field.
pub fn validate(rays: &[StoredRay]) -> Result<(), InvalidRay> {
    for (index, r) in rays.iter().enumerate() {
        if let Some((field, message)) = r.problem() {
            return Err(InvalidRay {
                index,
                field,
                message,
            });
        }
    }
    Ok(())
}

/// Writes `rays` to `path` (temporary file, then rename), in `format`. Invalid rays are
/// refused (the reader would reject the file).
pub fn write(
    path: &Path,
    rays: &[StoredRay],
    columns: Columns,
    format: Format,
) -> Result<(), crate::Error> {
    validate(rays).map_err(|m| crate::Error::File {
        path: path.to_path_buf(),
        message: format!("not written: {m}"),
    })?;
    let bytes = match format {
        Format::Binary => encode_binary(rays, columns),
        Format::Text => encode_text(rays, columns).into_bytes(),
    };
    Ok(write_bytes_atomic(path, &bytes)?)
}

#[cfg(test)]
mod tests;
