//! ROS 2 output (`ros2:PREFIX`) over DDS with the `ros2-client` crate (RustDDS: pure Rust, no
//! ROS install): a node `rigtrack` publishing, per frame set,
//! - `PREFIX/joint_states` (`sensor_msgs/msg/JointState`): one named position per DoF, in the
//!   pose link's order and units (rigtrack's frame: y up; the root's rotation vector), stamped
//!   with the frame set's capture time on the system clock (ROS time);
//! - `/tf` (`tf2_msgs/msg/TFMessage`): every joint's frame (`PREFIX_ROOT/JOINT`, for example
//!   `rigtrack/left_knee`) in its parent's, the root's in `world`, which follows REP 103 (x
//!   forward, y left, z up): rigtrack's y-up world turned +90° about x;
//! - `PREFIX/pose_status` (`std_msgs/msg/String`): `TRACKED`, `PREDICTED`, `DEGRADED` or
//!   `LOST`, so a subscriber can tell a measurement from a guess.
//!
//! A LOST frame set publishes its status only. `ROS_DOMAIN_ID` chooses the DDS domain (0 when
//! unset). The messages are built on the output thread (off the tracker's path).

use super::sink::Sink;
use crate::body::{JointKind, Skeleton};
use crate::Error;
use firmware_host::{Message, PoseRecord, PoseStatus};
use glam::{DQuat, DVec3};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile,
};
use serde::Serialize;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RosTime {
    /// Seconds since the epoch of the system clock.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Serialize)]
pub struct Header {
    /// The capture time.
    pub stamp: RosTime,
    /// The frame the data is in.
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Serialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// The DoF names.
    pub name: Vec<String>,
    /// One value per name (metres or radians).
    pub position: Vec<f64>,
    /// Empty (not estimated).
    pub velocity: Vec<f64>,
    /// Empty.
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Vector3 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Transform {
    /// Translation, metres.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, Serialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Serialize)]
pub struct TfMessage {
    /// The frames.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, Serialize)]
pub struct RosString {
    /// The text.
    pub data: String,
}

/// rigtrack's world (y up) in REP 103's (z up): +90° about x.
fn to_ros_world() -> DQuat {
    DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)
}

/// Microseconds between the system clock's epoch and CLOCK_MONOTONIC's now.
fn realtime_offset_us() -> i64 {
    let real = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64);
    real - crate::clock::monotonic_us() as i64
}

/// The ROS 2 sink.
pub struct Ros2Sender {
    name: String,
    // Kept alive for the publishers (the node owns the DDS participant's entities).
    _context: Context,
    _node: Node,
    joints: Publisher<JointState>,
    tf: Publisher<TfMessage>,
    status: Publisher<RosString>,
    dof_names: Vec<String>,
    /// Per joint: name, parent frame id, kind, first value, rest offset.
    frames: Vec<(String, String, JointKind, usize, DVec3)>,
    offset_us: i64,
}

impl Ros2Sender {
    /// A node publishing under `prefix` (a ROS namespace such as `/rigtrack`) for poses of
    /// `skeleton`, on the domain `ROS_DOMAIN_ID` names.
    pub fn open(prefix: &str, skeleton: &Skeleton) -> Result<Self, Error> {
        let name = format!("ros2:{prefix}");
        let fail = |what: String| Error::Unsupported(format!("output {name}: {what}"));
        let domain = match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or_else(|| fail(format!("ROS_DOMAIN_ID={v} is not a domain (0 to 232)")))?,
            _ => 0,
        };
        let namespace = if prefix.starts_with('/') {
            prefix.to_string()
        } else {
            format!("/{prefix}")
        };
        let frame_prefix = namespace.trim_matches('/').to_string();
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| fail(format!("cannot start DDS on domain {domain}: {e:?}")))?;
        let mut node = context
            .new_node(
                NodeName::new("/", "rigtrack").map_err(|e| fail(format!("node name: {e:?}")))?,
                NodeOptions::new(),
            )
            .map_err(|e| fail(format!("cannot create the node: {e:?}")))?;
        let qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 });
        let topic = |node: &mut Node, ns: &str, base: &str, pkg: &str, ty: &str| {
            let topic_name = Name::new(ns, base).map_err(|e| {
                fail(format!(
                    "{ns}/{base} is not a ROS topic name ({e:?}); give a namespace such as /rigtrack"
                ))
            })?;
            node.create_topic(&topic_name, MessageTypeName::new(pkg, ty), &qos)
                .map_err(|e| fail(format!("cannot create the topic {ns}/{base}: {e:?}")))
        };
        let t = topic(
            &mut node,
            &namespace,
            "joint_states",
            "sensor_msgs",
            "JointState",
        )?;
        let joints = node
            .create_publisher::<JointState>(&t, None)
            .map_err(|e| fail(format!("publisher: {e:?}")))?;
        let t = topic(&mut node, "/", "tf", "tf2_msgs", "TFMessage")?;
        let tf = node
            .create_publisher::<TfMessage>(&t, None)
            .map_err(|e| fail(format!("publisher: {e:?}")))?;
        let t = topic(&mut node, &namespace, "pose_status", "std_msgs", "String")?;
        let status = node
            .create_publisher::<RosString>(&t, None)
            .map_err(|e| fail(format!("publisher: {e:?}")))?;
        let frames = skeleton
            .joints()
            .iter()
            .map(|j| {
                let parent = match j.parent {
                    Some(p) => format!("{frame_prefix}/{}", skeleton.joints()[p].name),
                    None => "world".to_string(),
                };
                (
                    format!("{frame_prefix}/{}", j.name),
                    parent,
                    j.kind,
                    j.dof_start,
                    j.offset,
                )
            })
            .collect();
        tracing::info!(
            "ROS 2: node /rigtrack on domain {domain}, topics under {namespace} and /tf"
        );
        Ok(Ros2Sender {
            name,
            _context: context,
            _node: node,
            joints,
            tf,
            status,
            dof_names: skeleton.dof_names().to_vec(),
            frames,
            offset_us: realtime_offset_us(),
        })
    }

    fn stamp(&self, monotonic_us: u64) -> RosTime {
        let us = (monotonic_us as i64 + self.offset_us).max(0);
        RosTime {
            sec: (us / 1_000_000).min(i64::from(i32::MAX)) as i32,
            nanosec: ((us % 1_000_000) * 1000) as u32,
        }
    }

    fn send_pose(&mut self, record: &PoseRecord) -> std::io::Result<()> {
        let io = |e: String| std::io::Error::other(format!("{}: {e}", self.name));
        let status = match record.status {
            PoseStatus::Tracked => "TRACKED",
            PoseStatus::Predicted => "PREDICTED",
            PoseStatus::Degraded => "DEGRADED",
            PoseStatus::Lost => "LOST",
        };
        self.status
            .publish(RosString {
                data: status.into(),
            })
            .map_err(|e| io(format!("{e:?}")))?;
        if record.status == PoseStatus::Lost {
            return Ok(());
        }
        let stamp = self.stamp(record.capture_us);
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.to_string(),
        };
        let position = record.dofs.iter().map(|&v| f64::from(v)).collect();
        self.joints
            .publish(JointState {
                header: header("world"),
                name: self.dof_names.clone(),
                position,
                velocity: Vec::new(),
                effort: Vec::new(),
            })
            .map_err(|e| io(format!("{e:?}")))?;
        let transforms = self
            .frames
            .iter()
            .map(|(child, parent, kind, s, offset)| {
                let rotation = super::record::joint_rotation(record, *kind, *s);
                let (t, q) = if *kind == JointKind::Root {
                    let world = to_ros_world();
                    let [px, py, pz] = record.root_position.map(f64::from);
                    (world * DVec3::new(px, py, pz), world * rotation)
                } else {
                    (*offset, rotation)
                };
                TransformStamped {
                    header: header(parent),
                    child_frame_id: child.clone(),
                    transform: Transform {
                        translation: Vector3 {
                            x: t.x,
                            y: t.y,
                            z: t.z,
                        },
                        rotation: Quaternion {
                            x: q.x,
                            y: q.y,
                            z: q.z,
                            w: q.w,
                        },
                    },
                }
            })
            .collect();
        self.tf
            .publish(TfMessage { transforms })
            .map_err(|e| io(format!("{e:?}")))
    }
}

impl Sink for Ros2Sender {
    fn describe(&self) -> String {
        format!("{} (ROS 2 over DDS)", self.name)
    }

    fn connect(&mut self, _now_us: u64) -> bool {
        // DDS discovers subscribers by itself; publishing with none is not an error.
        true
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        match msg {
            Message::Pose(record) => self.send_pose(record),
            Message::Hello(_) | Message::Status(_) => Ok(()),
        }
    }
}
