//! Output sinks: the pose link over a serial port, JSON lines to a file or stdout, VMC (OSC over
//! UDP) to animation tools, ROS 2 topics over DDS. Every sink
//! implements [`Sink`] and is written from its own thread fed by a bounded queue
//! ([`PoseSink`]): the tracker never blocks on output; a full queue drops the oldest record
//! and counts it. [`Outputs`] runs several at once.
//!
//! A new kind of output: a type implementing [`Sink`] in its own file here, and one line in
//! [`open`].

pub mod jsonl;
pub mod outputs;
pub mod record;
pub mod ros2;
pub mod serial;
pub mod sink;
pub mod vmc;

pub use outputs::Outputs;
pub use record::{hello_for, pose_record, PoseInfo};
pub use sink::{PoseSink, Sink, SinkStats};

use crate::body::Skeleton;
use crate::Error;
use rig_config::OutputSink;

/// Opens the sink a rig file or `--output` names, for poses of `skeleton`; `None` for `none`.
/// An output that cannot be opened is an error that names it and says what to check.
pub fn open(output: &OutputSink, skeleton: &Skeleton) -> Result<Option<Box<dyn Sink>>, Error> {
    Ok(match output {
        OutputSink::None => None,
        OutputSink::Stdout => Some(Box::new(jsonl::JsonLines::stdout())),
        OutputSink::JsonLines(path) => Some(Box::new(jsonl::JsonLines::file(path)?)),
        OutputSink::Serial { path, baud } => Some(Box::new(serial::SerialLink::open(path, *baud)?)),
        OutputSink::Vmc { host, port } => {
            Some(Box::new(vmc::VmcSender::open(host, *port, skeleton)?))
        }
        OutputSink::Ros2 { prefix } => Some(Box::new(ros2::Ros2Sender::open(prefix, skeleton)?)),
    })
}

/// Where the poses of `output` go, for people.
pub fn describe(output: &OutputSink) -> String {
    match output {
        OutputSink::Stdout => "stdout (JSON lines)".into(),
        OutputSink::None => "nowhere (output none)".into(),
        OutputSink::JsonLines(p) => format!("{} (JSON lines)", p.display()),
        OutputSink::Serial { path, baud } => {
            format!("{} at {baud} baud (pose link)", path.display())
        }
        OutputSink::Vmc { host, port } => format!("vmc:{host}:{port} (VMC, OSC over UDP)"),
        OutputSink::Ros2 { prefix } => format!("ros2:{prefix} (ROS 2 over DDS)"),
    }
}

/// Every output of a run, for people ("nowhere" when there is none).
pub fn describe_all(outputs: &[OutputSink]) -> String {
    if outputs.is_empty() {
        return describe(&OutputSink::None);
    }
    outputs.iter().map(describe).collect::<Vec<_>>().join(", ")
}
