//! Loader warnings: what [`crate::scene::load_obj`] forgave, as data a program can match and
//! as the text the command line prints.

use std::fmt;
use std::path::{Path, PathBuf};

/// What a loader warning is about: one variant per kind of warning the OBJ/MTL loader emits.
///
/// The lenient-mode kinds ([`BadNumber`](WarningKind::BadNumber) to
/// [`OtherProblems`](WarningKind::OtherProblems)) are errors when loading strictly; in lenient
/// mode their lines (vertices, faces) are skipped with one warning per kind. Every other kind
/// is a warning in both modes.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WarningKind {
    /// Lenient OBJ: lines with a malformed number (`1.0e`, `3.1+e2`) skipped.
    BadNumber,
    /// Lenient OBJ: lines with a NaN or infinite number skipped.
    NonFiniteNumber,
    /// Lenient OBJ: vertices with an enormous coordinate (|x| > 1e18) skipped.
    EnormousCoordinate,
    /// Lenient OBJ: malformed vertices (wrong number of values, weight `w = 0`) skipped.
    BadVertex,
    /// Lenient OBJ: malformed texture coordinates (`vt`) skipped.
    BadTextureCoordinate,
    /// Lenient OBJ: malformed normals (`vn`) skipped.
    BadNormal,
    /// Lenient OBJ: faces with a malformed corner (`1/1/1/1`, `a/b`) skipped.
    BadFace,
    /// Lenient OBJ: faces with an index 0 (OBJ indices start at 1) skipped.
    IndexZero,
    /// Lenient OBJ: faces with an index out of range skipped.
    IndexOutOfRange,
    /// Lenient OBJ: faces using a vertex that was skipped as bad, dropped.
    FaceUsesSkippedVertex,
    /// Binary data: lines of an OBJ skipped (lenient mode), or lines of an MTL ignored.
    BinaryData,
    /// Lenient OBJ: problems past the number of kinds listed apart, counted together.
    OtherProblems,
    /// Lines that are not valid UTF-8, read as Latin-1 (OBJ or MTL).
    NotUtf8,
    /// A statement that needs a name has none (`mtllib`, `usemtl`, `newmtl`).
    MissingName,
    /// Faces with fewer than three vertices, ignored.
    ShortFace,
    /// Zero-area (degenerate) triangles, dropped.
    DegenerateTriangle,
    /// Polygons that could not be ear-clipped (self-intersecting...), triangulated as a fan.
    FanTriangulation,
    /// OBJ or MTL statements the loader does not support, ignored.
    UnsupportedStatement,
    /// Options of MTL statements (`d -halo`, texture options) the loader does not support,
    /// ignored.
    UnsupportedOption,
    /// An MTL line with a typo or a value out of range, dropped (its material keeps its other
    /// statements).
    BadMtlStatement,
    /// A negative emission (`Ke`), clamped to 0.
    NegativeEmission,
    /// A reflectance (`Kd`, `Ks`) outside [0, 1], clamped.
    ReflectanceClamped,
    /// A material library that cannot be read (missing, not a regular file, too large): its
    /// materials are default grey.
    MissingMaterialLibrary,
    /// A material library that is not text (UTF-16, UTF-32), ignored: its materials are
    /// default grey.
    MaterialLibraryNotText,
    /// A texture that cannot be used (missing, unreadable, not decodable): its materials keep
    /// their constants.
    MissingTexture,
    /// A texture named in another letter case than the file on disk (scene files written on
    /// Windows): the file found by ignoring case is used.
    TextureNameCase,
    /// A `usemtl` name no material library defines: its faces are default grey.
    UnknownMaterial,
    /// Emissive triangles of zero area, dropped (they would emit nothing).
    DegenerateEmitter,
    /// Triangles whose area overflows f32 (light sampling on them fails).
    HugeTriangle,
    /// No light in the scene: no emissive triangle and a black sky.
    NoLight,
}

/// A warning of the scene loader: its kind, the file and line it is about, and its message.
///
/// `Display` gives the text the command line prints after `clustray: warning: `:
/// `FILE:LINE: MESSAGE`, or `FILE: MESSAGE` without a line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning {
    /// What the warning is about.
    pub kind: WarningKind,
    /// The file it is about (the OBJ, an MTL, or the MTL a texture is named in).
    pub file: PathBuf,
    /// The 1-based line of `file` it points at (for a warning grouping several lines, the
    /// first), when there is one.
    pub line: Option<usize>,
    /// What happened and what the loader did, without the file and line.
    pub message: String,
}

impl Warning {
    /// A warning.
    pub fn new(
        kind: WarningKind,
        file: &Path,
        line: Option<usize>,
        message: impl Into<String>,
    ) -> Warning {
        Warning {
            kind,
            file: file.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        write!(f, ": {}", self.message)
    }
}
