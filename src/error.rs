//! The crate-wide error type: every failure a user can meet, each with a message that says
//! what to do.

/// Anything rigtrack can fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The rig file is unreadable or invalid (every problem is listed with file:line:column).
    #[error("{0}")]
    Rig(#[from] rig_config::RigError),
    /// The body model could not be built for the rig's subject.
    #[error("{0}")]
    Body(#[from] crate::body::HumanoidError),
}
