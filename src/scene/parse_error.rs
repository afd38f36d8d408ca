//! The payload both scene-file errors share for a malformed file: the OBJ's
//! ([`super::SceneError::Parse`]) and the sidecar's ([`super::SidecarError::Parse`]).

use std::fmt;
use std::path::PathBuf;

/// A file that was read but is malformed: which file, the line when known, and what is wrong.
///
/// Displays as `PATH: MESSAGE`, or `PATH:LINE: MESSAGE` when the line is known.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ParseError {}
