//! The VMC protocol (`vmc:HOST:PORT`): poses as OSC bundles over UDP to the receivers animation
//! tools use (VSeeFace, VirtualMotionCapture, EVMC4U in Unity, VMC4UE in Unreal, VMC4B in
//! Blender). rigtrack is the Performer, the receiver the Marionette.
//!
//! One bundle per frame set: `/VMC/Ext/OK`, `/VMC/Ext/T`, `/VMC/Ext/Root/Pos` and one
//! `/VMC/Ext/Bone/Pos` per bone with Unity's `HumanBodyBones` names ([`BONES`]). Conventions
//! (the README's table says the same):
//! - Unity's frame is left-handed, y up, the avatar facing +z with its right at +x. rigtrack's
//!   is right-handed, y up, the body facing +x with its right at +z. The map between them swaps
//!   x and z (a reflection, which is the change of handedness): a point (x, y, z) goes to
//!   (z, y, x), and a rotation quaternion (w, x, y, z) to (w, −z, −y, −x).
//! - Bone rotations are local (relative to the parent bone) and relative to the T pose of a
//!   normalised humanoid (VRM), whose rest rotations are all identity. rigtrack's rest pose has
//!   the arms hanging, so the arm bones carry the 90° between the two rests.
//! - `Root/Pos` is the capture volume's origin (identity); `Hips` carries the body's position
//!   (metres, Unity frame) and orientation; every other bone its rest offset and rotation.
//! - Status: `OK` says loaded 1, calibrated (3), normal mode (0), and tracking 1 for TRACKED
//!   and DEGRADED poses, 0 otherwise. PREDICTED poses are sent (the avatar carries on through a
//!   drop) with tracking 0; a LOST set sends `OK` and `T` only, so the avatar stays put.

use super::sink::Sink;
use crate::body::{JointKind, Skeleton};
use crate::Error;
use firmware_host::{Message, PoseRecord, PoseStatus};
use glam::{DQuat, DVec3};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

/// Unity bones sent, with the rigtrack joint whose rotation each carries (`None`: no DoF of its
/// own, sent at rest) and its parent among these bones.
pub const BONES: [(&str, Option<&str>, Option<usize>); 17] = [
    ("Hips", Some("root"), None),
    ("Spine", Some("chest"), Some(0)),
    ("Chest", None, Some(1)),
    ("Neck", Some("neck"), Some(2)),
    ("Head", None, Some(3)),
    ("RightUpperArm", Some("right_shoulder"), Some(2)),
    ("RightLowerArm", Some("right_elbow"), Some(5)),
    ("RightHand", Some("right_wrist"), Some(6)),
    ("LeftUpperArm", Some("left_shoulder"), Some(2)),
    ("LeftLowerArm", Some("left_elbow"), Some(8)),
    ("LeftHand", Some("left_wrist"), Some(9)),
    ("RightUpperLeg", Some("right_hip"), Some(0)),
    ("RightLowerLeg", Some("right_knee"), Some(11)),
    ("RightFoot", Some("right_ankle"), Some(12)),
    ("LeftUpperLeg", Some("left_hip"), Some(0)),
    ("LeftLowerLeg", Some("left_knee"), Some(14)),
    ("LeftFoot", Some("left_ankle"), Some(15)),
];

/// A point in rigtrack's frame in Unity's.
pub fn to_unity_point(p: DVec3) -> DVec3 {
    DVec3::new(p.z, p.y, p.x)
}

/// A rotation in rigtrack's frame in Unity's (the same reflection on both sides).
pub fn to_unity_rotation(q: DQuat) -> DQuat {
    DQuat::from_xyzw(-q.z, -q.y, -q.x, q.w)
}

/// One bone's source: the joint (its kind and first value), its rest offset from the parent
/// bone's joint, and the rotation from the T pose's rest to rigtrack's (arms only).
#[derive(Debug, Clone, Copy)]
struct BoneSource {
    joint: Option<(JointKind, usize)>,
    offset: DVec3,
    rest: DQuat,
}

/// rigtrack's rest against the T pose: each arm's bones hang (−y) where the T pose holds them
/// out to the side (right +z, left −z): a quarter turn about the body's forward axis (+x).
fn rest_rotation(bone: &str) -> DQuat {
    let arm = bone.contains("Arm") || bone.contains("Hand");
    match (arm, bone.starts_with("Right")) {
        (true, true) => DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
        (true, false) => DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
        (false, _) => DQuat::IDENTITY,
    }
}

/// Where each bone's values come from in a pose of `skeleton`.
fn bone_sources(skeleton: &Skeleton) -> Result<[BoneSource; BONES.len()], String> {
    let mut out = [BoneSource {
        joint: None,
        offset: DVec3::ZERO,
        rest: DQuat::IDENTITY,
    }; BONES.len()];
    // The joint each bone sits at (a bone without a joint sits at its parent's).
    let mut at = [0usize; BONES.len()];
    for (k, (bone, joint, parent)) in BONES.iter().enumerate() {
        let index = match joint {
            Some(name) => Some(skeleton.joint_index(name).ok_or_else(|| {
                format!("the skeleton has no joint {name} for the VMC bone {bone}")
            })?),
            None => None,
        };
        at[k] = match (index, parent) {
            (Some(j), _) => j,
            (None, Some(p)) => at[*p],
            (None, None) => 0,
        };
        let offset = match (index, parent) {
            // The offset from the parent bone's joint: the sum of rest offsets between them
            // (rest frames are parallel to the world's).
            (Some(j), Some(p)) => {
                let mut offset = DVec3::ZERO;
                let mut walk = Some(j);
                while let Some(w) = walk.filter(|&w| w != at[*p]) {
                    offset += skeleton.joints()[w].offset;
                    walk = skeleton.joints()[w].parent;
                }
                offset
            }
            _ => DVec3::ZERO,
        };
        out[k] = BoneSource {
            joint: index.map(|j| {
                let joint = &skeleton.joints()[j];
                (joint.kind, joint.dof_start)
            }),
            offset,
            rest: rest_rotation(bone),
        };
    }
    Ok(out)
}

/// Each bone's local position (metres) and rotation in Unity's frame for `record`, relative to
/// the normalised T pose ([`BONES`] order); the Hips' are the body's in the world.
fn bones_of(
    sources: &[BoneSource; BONES.len()],
    record: &PoseRecord,
) -> [(DVec3, DQuat); BONES.len()] {
    let mut out = [(DVec3::ZERO, DQuat::IDENTITY); BONES.len()];
    for (k, source) in sources.iter().enumerate() {
        // The joint's own rotation in its parent-aligned frame.
        let local = source.joint.map_or(DQuat::IDENTITY, |(kind, s)| {
            super::record::joint_rotation(record, kind, s)
        });
        let parent_rest = BONES[k].2.map_or(DQuat::IDENTITY, |p| sources[p].rest);
        // A = W·C per bone (C: rest against the T pose), so local = C_parent⁻¹ · L · C.
        let rotation = parent_rest.inverse() * local * source.rest;
        let position = if k == 0 {
            let [x, y, z] = record.root_position.map(f64::from);
            DVec3::new(x, y, z)
        } else {
            parent_rest.inverse() * source.offset
        };
        out[k] = (to_unity_point(position), to_unity_rotation(rotation));
    }
    out
}

/// The VMC sink: a UDP socket and the bundle it fills in place each frame set.
pub struct VmcSender {
    socket: UdpSocket,
    target: SocketAddr,
    name: String,
    sources: [BoneSource; BONES.len()],
    /// A bundle of OK, T, Root/Pos, then the bones, filled in place.
    bundle: OscPacket,
    /// A bundle of OK and T alone, for a LOST set.
    lost: OscPacket,
    bytes: Vec<u8>,
    first_emit_us: Option<u64>,
}

fn message(addr: &str, args: Vec<OscType>) -> OscPacket {
    OscPacket::Message(OscMessage {
        addr: addr.to_string(),
        args,
    })
}

fn ok_message(tracking: i32) -> OscPacket {
    message(
        "/VMC/Ext/OK",
        vec![
            OscType::Int(1),
            OscType::Int(3),
            OscType::Int(0),
            OscType::Int(tracking),
        ],
    )
}

fn pos_message(addr: &str, name: &str) -> OscPacket {
    let mut args = vec![OscType::String(name.to_string())];
    args.extend([0.0; 7].map(OscType::Float));
    message(addr, args)
}

/// Puts `p` and `q` (Unity frame) into a Root/Pos or Bone/Pos message's float arguments.
fn set_transform(packet: &mut OscPacket, p: DVec3, q: DQuat) {
    if let OscPacket::Message(m) = packet {
        let values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w];
        for (arg, v) in m.args.iter_mut().skip(1).zip(values) {
            *arg = OscType::Float(v as f32);
        }
    }
}

fn set_int(packet: &mut OscPacket, index: usize, value: i32) {
    if let OscPacket::Message(m) = packet {
        if let Some(a) = m.args.get_mut(index) {
            *a = OscType::Int(value);
        }
    }
}

fn set_float(packet: &mut OscPacket, value: f32) {
    if let OscPacket::Message(m) = packet {
        if let Some(a) = m.args.get_mut(0) {
            *a = OscType::Float(value);
        }
    }
}

/// An OSC time tag for `us` microseconds on the tracker's clock (OSC's "immediately" is 1;
/// receivers apply VMC bundles on arrival).
fn time_tag(us: u64) -> OscTime {
    let seconds = (us / 1_000_000) as u32;
    let fractional = (((us % 1_000_000) as f64 / 1e6) * 4_294_967_296.0) as u32;
    OscTime::from((seconds, fractional))
}

impl VmcSender {
    /// A sender to `host:port` for poses of `skeleton`. A host that does not resolve is an error
    /// now; an unreachable one is not (UDP: the poses go out and are lost, the run goes on).
    pub fn open(host: &str, port: u16, skeleton: &Skeleton) -> Result<Self, Error> {
        let name = format!("vmc:{host}:{port}");
        let target = (host, port)
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| {
                Error::Unsupported(format!(
                    "output {name}: cannot resolve {host}; give the receiver's address (the machine running VSeeFace, Unity or Blender), for example vmc:127.0.0.1:39539"
                ))
            })?;
        let bind = if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let socket = UdpSocket::bind(bind).map_err(|e| Error::io(&name, e))?;
        let sources = bone_sources(skeleton).map_err(|e| {
            Error::Unsupported(format!(
                "output {name}: {e} (VMC needs the default humanoid)"
            ))
        })?;
        let mut content = vec![
            ok_message(1),
            message("/VMC/Ext/T", vec![OscType::Float(0.0)]),
            pos_message("/VMC/Ext/Root/Pos", "root"),
        ];
        content.extend(
            BONES
                .iter()
                .map(|(b, _, _)| pos_message("/VMC/Ext/Bone/Pos", b)),
        );
        let bundle = OscPacket::Bundle(OscBundle {
            timetag: time_tag(0),
            content,
        });
        let lost = OscPacket::Bundle(OscBundle {
            timetag: time_tag(0),
            content: vec![
                ok_message(0),
                message("/VMC/Ext/T", vec![OscType::Float(0.0)]),
            ],
        });
        tracing::info!("VMC: sending to {target}");
        Ok(VmcSender {
            socket,
            target,
            name,
            sources,
            bundle,
            lost,
            bytes: Vec::with_capacity(4096),
            first_emit_us: None,
        })
    }

    fn send_pose(&mut self, record: &PoseRecord) -> std::io::Result<()> {
        let first = *self.first_emit_us.get_or_insert(record.emit_us);
        let t = record.emit_us.saturating_sub(first) as f32 / 1e6;
        let tracking = i32::from(matches!(
            record.status,
            PoseStatus::Tracked | PoseStatus::Degraded
        ));
        let packet = if record.status == PoseStatus::Lost {
            &mut self.lost
        } else {
            &mut self.bundle
        };
        let OscPacket::Bundle(bundle) = packet else {
            return Err(std::io::Error::other("VMC: the bundle is not a bundle"));
        };
        if record.status != PoseStatus::Lost {
            let bones = bones_of(&self.sources, record);
            set_transform(&mut bundle.content[2], DVec3::ZERO, DQuat::IDENTITY);
            for (packet, (p, q)) in bundle.content[3..].iter_mut().zip(bones) {
                set_transform(packet, p, q);
            }
        }
        bundle.timetag = time_tag(record.capture_us);
        set_int(&mut bundle.content[0], 3, tracking);
        set_float(&mut bundle.content[1], t);
        self.bytes.clear();
        rosc::encoder::encode_into(packet, &mut self.bytes)
            .map_err(|e| std::io::Error::other(format!("OSC: {e:?}")))?;
        self.socket.send_to(&self.bytes, self.target).map(|_| ())
    }
}

impl Sink for VmcSender {
    fn describe(&self) -> String {
        format!("{} (VMC, OSC over UDP)", self.name)
    }

    fn connect(&mut self, _now_us: u64) -> bool {
        // UDP has no connection: the socket is always ready.
        true
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        match msg {
            Message::Pose(record) => match self.send_pose(record) {
                // Nobody listening (an ICMP error on some systems): the pose is lost, not the link.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(()),
                r => r,
            },
            // VMC has no counterpart of Hello and Status.
            Message::Hello(_) | Message::Status(_) => Ok(()),
        }
    }
}
