//! The crate-wide error type: every failure a user can meet, each with a message that says
//! what to do.

use std::path::PathBuf;

/// Anything rigtrack can fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The rig file is unreadable or invalid (every problem is listed with file:line:column).
    #[error("{0}")]
    Rig(#[from] rig_config::RigError),
    /// The body model could not be built for the rig's subject.
    #[error("{0}")]
    Body(#[from] crate::body::HumanoidError),
    /// A BVH motion file is unreadable or does not fit the skeleton.
    #[error("{0}")]
    Bvh(#[from] crate::motion::BvhError),
    /// The procedural gait was asked for something it cannot do.
    #[error("{0}")]
    Gait(#[from] crate::motion::GaitError),
    /// The simulated rig could not be built.
    #[error("{0}")]
    Sim(#[from] crate::capture::sim::SimError),
    /// The simulated person's body could not be read or built.
    #[error("{0}")]
    Human(#[from] crate::human::HumanError),
    /// A camera failed.
    #[error("{0}")]
    Capture(#[from] crate::capture::CaptureError),
    /// A file or directory could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The request does not make sense for this rig (for example recording V4L2 cameras).
    #[error("{0}")]
    Unsupported(String),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
