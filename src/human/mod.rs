//! A realistic simulated person: the MakeHuman base mesh (CC0; `../shared/data/human`, or the
//! compact copy embedded from `assets/`), its joint centres, skinning weights and build
//! targets ([`source`], [`makehuman`]), built, scaled, rigged on the tracker's skeleton and
//! posed by dual-quaternion skinning ([`subject`]). The simulator renders it in place of the
//! tracker's own shapes.

pub mod makehuman;
pub mod source;
pub mod subject;
pub mod template;

pub use source::{HumanSource, Target, TRACKER_JOINTS};
pub use subject::{MeshSubject, Region};

use std::path::{Path, PathBuf};

/// Why the body could not be read or built.
#[derive(Debug, thiserror::Error)]
pub enum HumanError {
    /// A file could not be read.
    #[error("{}: {source}; the MakeHuman files live in ../shared/data/human (or set RIGTRACK_HUMAN)", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// A file is not what it should be.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line or key.
        message: String,
    },
    /// The compact asset or the build asked for is unusable.
    #[error("human body: {0}")]
    Asset(String),
}

impl HumanError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        HumanError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    fn format(path: &Path, message: String) -> Self {
        HumanError::Format {
            path: path.to_path_buf(),
            message,
        }
    }
}
