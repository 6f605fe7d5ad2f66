//! The real-time pipeline behind `rigtrack run`: capture threads ([`capture`]), the frame pool
//! ([`pool`]), the synchronizer ([`sync`]), the loop that tracks and outputs ([`run`](mod@run)), the
//! run summary ([`summary`]), real-time scheduling of the latency path ([`realtime`]), the
//! capture-only check of a rig's cameras ([`check`]), and the per-frame-set step every driver
//! shares ([`step`]: segmentation, tracking, prior, status).

pub mod capture;
pub mod check;
pub mod frame_log;
pub mod pool;
pub mod realtime;
pub mod run;
pub mod step;
pub mod summary;
pub mod sync;

pub use capture::Pace;
pub use run::{run, RunOptions};
pub use step::{FrameSetStep, StepOutput};
pub use summary::RunSummary;
