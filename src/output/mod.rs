//! Output sinks: the pose link over a serial port, JSON lines to a file or stdout. Every sink
//! writes from its own thread fed by a bounded queue: the tracker never blocks on output; a
//! full queue drops the oldest record and counts it.

pub mod record;
pub mod sink;

pub use record::{hello_for, pose_record, PoseInfo};
pub use sink::{PoseSink, SinkStats, SinkTarget};
