//! The crate's errors: one enum a library user can match, wrapping each layer's own.
//!
//! Settings errors name the *setting* (the library's field name, e.g. `spp`) and the value;
//! front ends map the setting to their own spelling: the CLI to its flag (`--spp`), the C ABI
//! to the option field.

use std::fmt;

/// A setting out of range: which one, its value, and the rule it breaks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SettingError {
    /// The setting's name (a field of [`crate::render::RenderSettings`] or
    /// [`crate::cluster::ClusterParams`]: `width`, `spp`, `cluster_angle`...).
    pub setting: &'static str,
    /// The value given, as text.
    pub value: String,
    /// What it must be ("must be between 1 and 1048576").
    pub rule: String,
}

impl SettingError {
    /// A setting error.
    pub fn new(setting: &'static str, value: impl fmt::Display, rule: impl Into<String>) -> Self {
        SettingError {
            setting,
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    /// The message with the setting spelled by `name` (a flag, an option field).
    pub fn message_with(&self, name: &str) -> String {
        format!("{name} {} {}", self.value, self.rule)
    }
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.message_with(self.setting))
    }
}

impl std::error::Error for SettingError {}

/// Every error a public fallible call of the library returns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting is out of range.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// The render was cancelled by its caller.
    #[error("the render was cancelled")]
    Cancelled,
    /// A scene file could not be loaded.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// An image could not be read or written.
    #[error(transparent)]
    Image(#[from] crate::image_io::ImageError),
    /// Embree reported an error.
    #[error(transparent)]
    Embree(#[from] crate::embree::EmbreeError),
    /// The sky could not be built.
    #[error(transparent)]
    Sky(#[from] crate::sky::SkyError),
    /// A ray stream file could not be read (file, byte offset and reason).
    #[error(transparent)]
    RayFile(#[from] crate::rayfile::RayFileError),
    /// A ray label (stream name or binary kind and depth) is not valid.
    #[error(transparent)]
    RayLabel(#[from] crate::rayfile::LabelError),
    /// A ray of a list breaks the rules of a ray file (index, field and reason).
    #[error(transparent)]
    InvalidRay(#[from] crate::rayfile::InvalidRay),
    /// An image file cannot be used as a texture.
    #[error(transparent)]
    Texture(#[from] crate::scene::TextureError),
    /// An order name is not one of those expected.
    #[error(transparent)]
    UnknownOrder(#[from] crate::cluster::UnknownOrder),
    /// `CLUSTRAY_ISA` names no instruction set, or one this CPU cannot run.
    #[error(transparent)]
    Isa(#[from] crate::bvh::IsaError),
    /// The request needs a part of clustray that this build leaves out.
    #[error("{what} is not in this build of clustray (it needs the cargo feature `{feature}`)")]
    Unsupported {
        /// What was asked for ("the bvh backend").
        what: &'static str,
        /// The cargo feature that builds it in.
        feature: &'static str,
    },
    /// Hardware event counters could not be opened or read.
    #[error(transparent)]
    Counters(#[from] crate::bench::counters::CounterError),
    /// A file could not be read or written (the message names it).
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The request does not fit the memory available (sizes named in the message).
    #[error("{0}")]
    Memory(String),
    /// The worker threads could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// How many were asked for.
        threads: usize,
        /// The operating system's reason.
        message: String,
    },
    /// A JSON document (a saved bench report) could not be read.
    #[error("not a {what}: {message}")]
    Json {
        /// What the text should have been ("clustray bench report").
        what: &'static str,
        /// The parser's message, with line and column.
        message: String,
    },
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
