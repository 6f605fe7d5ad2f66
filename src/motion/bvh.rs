//! BVH files: a parser that reports every defect with its line number, the mapping of a BVH
//! skeleton onto the tracker skeleton by joint name, and export of a pose sequence as BVH.

use super::clip::Motion;
use crate::body::{BodyModel, JointKind, Pose, ShapeKind, Skeleton};
use crate::geometry::rotation::{
    euler_zyx_to_quat, quat_to_euler_zyx, quat_to_rotvec, rotvec_to_quat,
};
use glam::{DQuat, DVec3};
use rig_config::BvhMapping;
use std::fmt::Write as _;
use std::path::Path;

/// A BVH problem, located in the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct BvhError {
    /// The file as named by the caller.
    pub file: String,
    /// 1-based line number (0 when the file could not be read at all).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// One channel of a BVH joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Translation along x, file units.
    Xposition,
    /// Translation along y, file units.
    Yposition,
    /// Translation along z, file units.
    Zposition,
    /// Rotation about x, degrees.
    Xrotation,
    /// Rotation about y, degrees.
    Yrotation,
    /// Rotation about z, degrees.
    Zrotation,
}

impl Channel {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "Xposition" => Channel::Xposition,
            "Yposition" => Channel::Yposition,
            "Zposition" => Channel::Zposition,
            "Xrotation" => Channel::Xrotation,
            "Yrotation" => Channel::Yrotation,
            "Zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }
}

/// A joint of a BVH hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The joint's name as written.
    pub name: String,
    /// Parent index; `None` for the root.
    pub parent: Option<usize>,
    /// Offset from the parent, file units.
    pub offset: DVec3,
    /// Channels in file order.
    pub channels: Vec<Channel>,
    /// Index of the joint's first channel in a frame's values.
    pub channel_start: usize,
    /// Line where the joint is declared.
    pub line: usize,
}

/// A parsed BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhFile {
    /// Joints, parents first.
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame.
    pub frame_time: f64,
    /// Values of every frame, `channel_count` per frame, in file order.
    pub values: Vec<f64>,
    /// Channels per frame.
    pub channel_count: usize,
    /// Line of the first frame.
    pub first_frame_line: usize,
}

impl BvhFile {
    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.values
            .len()
            .checked_div(self.channel_count)
            .unwrap_or(0)
    }

    /// The values of frame `i`.
    pub fn frame(&self, i: usize) -> &[f64] {
        &self.values[i * self.channel_count..(i + 1) * self.channel_count]
    }
}

/// Tokens with their line numbers.
struct Tokens<'a> {
    items: Vec<(&'a str, usize)>,
    pos: usize,
    file: &'a str,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn err(&self, line: usize, message: impl Into<String>) -> BvhError {
        BvhError {
            file: self.file.to_string(),
            line,
            message: message.into(),
        }
    }

    fn next(&mut self, what: &str) -> Result<(&'a str, usize), BvhError> {
        let t = self.items.get(self.pos).copied().ok_or_else(|| {
            self.err(
                self.last_line,
                format!("file ends where {what} was expected"),
            )
        })?;
        self.pos += 1;
        Ok(t)
    }

    fn expect(&mut self, word: &str) -> Result<usize, BvhError> {
        let (t, line) = self.next(&format!("`{word}`"))?;
        if t != word {
            return Err(self.err(line, format!("expected `{word}`, found `{t}`")));
        }
        Ok(line)
    }

    fn number(&mut self, what: &str) -> Result<f64, BvhError> {
        let (t, line) = self.next(what)?;
        let v: f64 = t
            .parse()
            .map_err(|_| self.err(line, format!("{what}: `{t}` is not a number")))?;
        if !v.is_finite() {
            return Err(self.err(line, format!("{what}: `{t}` is not a finite number")));
        }
        Ok(v)
    }
}

/// Parses BVH text. `file` names the source in errors.
pub fn parse_bvh(text: &str, file: &str) -> Result<BvhFile, BvhError> {
    let motion_at = text
        .lines()
        .position(|l| l.trim() == "MOTION")
        .ok_or_else(|| BvhError {
            file: file.to_string(),
            line: text.lines().count().max(1),
            message: "no MOTION section (is this a BVH file?)".to_string(),
        })?;
    let mut items = Vec::new();
    for (i, line) in text.lines().enumerate().take(motion_at) {
        items.extend(line.split_whitespace().map(|t| (t, i + 1)));
    }
    let mut tokens = Tokens {
        items,
        pos: 0,
        file,
        last_line: motion_at + 1,
    };
    tokens.expect("HIERARCHY")?;
    let mut joints: Vec<BvhJoint> = Vec::new();
    let (root_kw, line) = tokens.next("`ROOT`")?;
    if root_kw != "ROOT" {
        return Err(tokens.err(line, format!("expected `ROOT`, found `{root_kw}`")));
    }
    let mut channel_count = 0;
    parse_joint(&mut tokens, &mut joints, None, line, &mut channel_count)?;
    if let Some(&(t, line)) = tokens.items.get(tokens.pos) {
        return Err(tokens.err(
            line,
            format!("unexpected `{t}` after the root joint's closing brace"),
        ));
    }

    let mut lines = text.lines().enumerate().skip(motion_at + 1);
    let mut header = |key: &str| -> Result<(String, usize), BvhError> {
        let (i, l) = lines.next().ok_or_else(|| BvhError {
            file: file.to_string(),
            line: motion_at + 1,
            message: format!("file ends before `{key}`"),
        })?;
        let rest = l.trim().strip_prefix(key).ok_or_else(|| BvhError {
            file: file.to_string(),
            line: i + 1,
            message: format!("expected `{key}`, found `{}`", l.trim()),
        })?;
        Ok((rest.trim().to_string(), i + 1))
    };
    let (frames_text, frames_line) = header("Frames:")?;
    let frames: usize = frames_text.parse().map_err(|_| BvhError {
        file: file.to_string(),
        line: frames_line,
        message: format!("Frames: `{frames_text}` is not a frame count"),
    })?;
    let (time_text, time_line) = header("Frame Time:")?;
    let frame_time: f64 = time_text
        .parse()
        .ok()
        .filter(|t: &f64| t.is_finite() && *t > 0.0)
        .ok_or_else(|| BvhError {
            file: file.to_string(),
            line: time_line,
            message: format!("Frame Time: `{time_text}` is not a positive number of seconds"),
        })?;
    if frames == 0 {
        return Err(BvhError {
            file: file.to_string(),
            line: frames_line,
            message: "the file declares 0 frames".to_string(),
        });
    }
    let mut values = Vec::with_capacity(frames.saturating_mul(channel_count).min(1 << 24));
    let mut read = 0;
    let mut last_line = time_line;
    let first_frame_line = time_line + 1;
    for (i, l) in lines {
        if l.trim().is_empty() {
            continue;
        }
        let line = i + 1;
        last_line = line;
        if read == frames {
            return Err(BvhError {
                file: file.to_string(),
                line,
                message: format!("more frames than the {frames} declared"),
            });
        }
        let before = values.len();
        for (k, t) in l.split_whitespace().enumerate() {
            let v: f64 = t.parse().map_err(|_| BvhError {
                file: file.to_string(),
                line,
                message: format!("value {} (`{t}`) is not a number", k + 1),
            })?;
            if !v.is_finite() {
                let (joint, channel) = channel_name(&joints, k);
                return Err(BvhError {
                    file: file.to_string(),
                    line,
                    message: format!(
                        "value {} ({joint} {channel}) is `{t}`, not a finite number",
                        k + 1
                    ),
                });
            }
            values.push(v);
        }
        let found = values.len() - before;
        if found != channel_count {
            return Err(BvhError {
                file: file.to_string(),
                line,
                message: format!("frame {read} has {found} values; the hierarchy declares {channel_count} channels"),
            });
        }
        read += 1;
    }
    if read < frames {
        return Err(BvhError {
            file: file.to_string(),
            line: last_line,
            message: format!(
                "truncated: the file ends after {read} of the {frames} declared frames"
            ),
        });
    }
    Ok(BvhFile {
        joints,
        frame_time,
        values,
        channel_count,
        first_frame_line,
    })
}

fn channel_name(joints: &[BvhJoint], k: usize) -> (String, &'static str) {
    for j in joints {
        if k >= j.channel_start && k < j.channel_start + j.channels.len() {
            return (j.name.clone(), j.channels[k - j.channel_start].name());
        }
    }
    ("?".to_string(), "?")
}

fn parse_joint(
    t: &mut Tokens<'_>,
    joints: &mut Vec<BvhJoint>,
    parent: Option<usize>,
    line: usize,
    channel_count: &mut usize,
) -> Result<(), BvhError> {
    let (name, _) = t.next("a joint name")?;
    if joints.iter().any(|j| j.name == name) {
        return Err(t.err(line, format!("joint `{name}` is declared twice")));
    }
    t.expect("{")?;
    t.expect("OFFSET")?;
    let offset = DVec3::new(
        t.number("OFFSET x")?,
        t.number("OFFSET y")?,
        t.number("OFFSET z")?,
    );
    let ch_line = t.expect("CHANNELS")?;
    let n = t.number("CHANNELS count")?;
    if !(0.0..=6.0).contains(&n) || n.fract() != 0.0 {
        return Err(t.err(ch_line, format!("CHANNELS count must be 0 ... 6 (got {n})")));
    }
    let mut channels = Vec::with_capacity(n as usize);
    for _ in 0..n as usize {
        let (c, cl) = t.next("a channel name")?;
        let ch = Channel::parse(c).ok_or_else(|| t.err(cl, format!("unknown channel `{c}`")))?;
        if channels.contains(&ch) {
            return Err(t.err(cl, format!("channel `{c}` appears twice in joint `{name}`")));
        }
        channels.push(ch);
    }
    let index = joints.len();
    joints.push(BvhJoint {
        name: name.to_string(),
        parent,
        offset,
        channel_start: *channel_count,
        channels,
        line,
    });
    *channel_count += n as usize;
    loop {
        let (kw, kl) = t.next("`JOINT`, `End Site` or `}`")?;
        match kw {
            "JOINT" => parse_joint(t, joints, Some(index), kl, channel_count)?,
            "End" => {
                t.expect("Site")?;
                t.expect("{")?;
                t.expect("OFFSET")?;
                for axis in ["x", "y", "z"] {
                    t.number(&format!("End Site OFFSET {axis}"))?;
                }
                t.expect("}")?;
            }
            "}" => return Ok(()),
            other => {
                return Err(t.err(
                    kl,
                    format!("expected `JOINT`, `End Site` or `}}`, found `{other}`"),
                ))
            }
        }
    }
}

/// The BVH joint a tracker joint maps to.
fn bvh_name<'a>(mapping: &'a BvhMapping, tracker_name: &'a str) -> &'a str {
    mapping
        .joints
        .get(tracker_name)
        .map_or(tracker_name, String::as_str)
}

/// The local rotation of a BVH joint in frame `values`, channels applied in file order.
fn local_rotation(joint: &BvhJoint, values: &[f64]) -> DQuat {
    let mut q = DQuat::IDENTITY;
    for (k, ch) in joint.channels.iter().enumerate() {
        let a = values[joint.channel_start + k].to_radians();
        q *= match ch {
            Channel::Xrotation => DQuat::from_rotation_x(a),
            Channel::Yrotation => DQuat::from_rotation_y(a),
            Channel::Zrotation => DQuat::from_rotation_z(a),
            _ => DQuat::IDENTITY,
        };
    }
    q
}

/// The rotation vector of `q` closest to `previous` among its equivalents (avoids flips of
/// the sign and of the axis at π between frames).
fn continuous_rotvec(q: DQuat, previous: Option<DVec3>) -> DVec3 {
    let r = quat_to_rotvec(q);
    let Some(prev) = previous else { return r };
    let angle = r.length();
    if angle < 1e-9 {
        return r;
    }
    let axis = r / angle;
    // r and r − 2π·axis describe the same rotation.
    let alt = axis * (angle - 2.0 * std::f64::consts::PI);
    if (alt - prev).length_squared() < (r - prev).length_squared() {
        alt
    } else {
        r
    }
}

/// Maps a parsed BVH onto `skeleton` by joint name (see [`BvhMapping`]). Root positions are
/// scaled by `mapping.unit_scale` and by the ratio of the skeleton's leg length to the BVH's,
/// so a taller or shorter body keeps its feet on the floor.
pub fn bvh_to_motion(
    bvh: &BvhFile,
    skeleton: &Skeleton,
    mapping: &BvhMapping,
    file: &str,
) -> Result<Motion, BvhError> {
    let err = |line: usize, message: String| BvhError {
        file: file.to_string(),
        line,
        message,
    };
    let find = |name: &str| bvh.joints.iter().position(|j| j.name == name);
    // Tracker joint → BVH joint index (fixed tracker joints may be absent: wrists are End Sites).
    let mut source: Vec<Option<usize>> = Vec::with_capacity(skeleton.joints().len());
    for joint in skeleton.joints() {
        let name = bvh_name(mapping, &joint.name);
        let found = find(name);
        if found.is_none() && joint.kind != JointKind::Fixed {
            return Err(err(1, format!(
                "the BVH has no joint `{name}` for tracker joint `{}`; map it with subject.bvh.joints.{} = \"BVH name\"",
                joint.name, joint.name
            )));
        }
        source.push(found);
    }
    if source[0] != Some(0) {
        return Err(err(
            bvh.joints[0].line,
            format!(
                "the BVH root `{}` must map to the tracker root `{}`",
                bvh.joints[0].name,
                skeleton.joints()[0].name
            ),
        ));
    }
    for (i, bj) in bvh.joints.iter().enumerate() {
        if !source.contains(&Some(i)) && !mapping.ignore.contains(&bj.name) {
            return Err(err(bj.line, format!(
                "BVH joint `{}` has no tracker counterpart; map it in subject.bvh.joints or list it in subject.bvh.ignore",
                bj.name
            )));
        }
    }
    // Each mapped joint's chain of BVH joints up to (not including) its tracker parent's.
    let mut chains: Vec<Vec<usize>> = Vec::with_capacity(skeleton.joints().len());
    for (ti, joint) in skeleton.joints().iter().enumerate() {
        let mut chain = Vec::new();
        if let (Some(mut b), Some(parent)) = (source[ti], joint.parent) {
            let stop = source[parent];
            loop {
                chain.push(b);
                match bvh.joints[b].parent {
                    Some(p) if Some(p) == stop => break,
                    Some(p) if mapping.ignore.contains(&bvh.joints[p].name) => b = p,
                    _ => {
                        return Err(err(bvh.joints[source[ti].unwrap_or(0)].line, format!(
                            "BVH joint `{}` is not below the BVH joint of tracker joint `{}` (only ignored joints may lie between)",
                            bvh.joints[source[ti].unwrap_or(0)].name,
                            skeleton.joints()[parent].name
                        )))
                    }
                }
            }
            chain.reverse();
        } else if let Some(b) = source[ti] {
            chain.push(b);
        }
        chains.push(chain);
    }
    let leg_ratio = leg_length_ratio(bvh, skeleton, mapping);
    let root = &bvh.joints[0];
    let mut frames = Vec::with_capacity(bvh.frame_count());
    let mut previous: Option<Pose> = None;
    for f in 0..bvh.frame_count() {
        let values = bvh.frame(f);
        let mut pose = Pose::zero(skeleton);
        let mut position = DVec3::ZERO;
        for (k, ch) in root.channels.iter().enumerate() {
            let v = values[root.channel_start + k];
            match ch {
                Channel::Xposition => position.x = v,
                Channel::Yposition => position.y = v,
                Channel::Zposition => position.z = v,
                _ => {}
            }
        }
        pose.set_root_translation(position * mapping.unit_scale * leg_ratio);
        for (ti, joint) in skeleton.joints().iter().enumerate() {
            let q = chains[ti].iter().fold(DQuat::IDENTITY, |acc, &b| {
                acc * local_rotation(&bvh.joints[b], values)
            });
            let s = joint.dof_start;
            let prev = previous.as_ref();
            match joint.kind {
                JointKind::Root => {
                    let r = continuous_rotvec(q, prev.map(|p| p.root_rotation()));
                    pose.set_root_rotation(r);
                }
                JointKind::Ball => {
                    let p = prev.map(|p| DVec3::from_slice(&p.values()[s..s + 3]));
                    pose.values_mut()[s..s + 3]
                        .copy_from_slice(&continuous_rotvec(q, p).to_array());
                }
                JointKind::Hinge { axis } => {
                    // The twist of q about the hinge axis (swing–twist decomposition).
                    let q = if q.w < 0.0 { -q } else { q };
                    let mut angle = 2.0 * DVec3::new(q.x, q.y, q.z).dot(axis).atan2(q.w);
                    if let Some(p) = prev {
                        let tau = std::f64::consts::TAU;
                        angle += ((p.values()[s] - angle) / tau).round() * tau;
                    }
                    pose.values_mut()[s] = angle;
                }
                JointKind::Fixed => {}
            }
        }
        previous = Some(pose);
        frames.push(pose);
    }
    Ok(Motion::new(bvh.frame_time, frames))
}

/// Ratio of the skeleton's hip-to-ankle length to the BVH's (1 when either is unknown).
fn leg_length_ratio(bvh: &BvhFile, skeleton: &Skeleton, mapping: &BvhMapping) -> f64 {
    let leg = |name_knee: &str, name_ankle: &str| -> Option<(f64, f64)> {
        let tk = skeleton.joint_index(name_knee)?;
        let ta = skeleton.joint_index(name_ankle)?;
        let model = skeleton.joints()[tk].offset.length() + skeleton.joints()[ta].offset.length();
        let bk = bvh
            .joints
            .iter()
            .find(|j| j.name == bvh_name(mapping, name_knee))?;
        let ba = bvh
            .joints
            .iter()
            .find(|j| j.name == bvh_name(mapping, name_ankle))?;
        let file = (bk.offset.length() + ba.offset.length()) * mapping.unit_scale;
        (file > 1e-6).then_some((model, file))
    };
    leg("right_knee", "right_ankle").map_or(1.0, |(m, f)| m / f)
}

/// Reads a BVH file and maps it onto `skeleton`.
pub fn load_bvh_motion(
    path: &Path,
    skeleton: &Skeleton,
    mapping: &BvhMapping,
) -> Result<Motion, BvhError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| BvhError {
        file: name.clone(),
        line: 0,
        message: format!("cannot read the BVH file: {e}"),
    })?;
    let bvh = parse_bvh(&text, &name)?;
    bvh_to_motion(&bvh, skeleton, mapping, &name)
}

/// The End Site of a leaf joint: the far point of its shape (head top, toe), or 10 cm along −y.
fn end_site(model: &BodyModel, joint: usize) -> DVec3 {
    match model
        .shapes
        .iter()
        .find(|s| s.joint == joint)
        .map(|s| s.kind)
    {
        Some(ShapeKind::Sphere { centre, radius }) => centre + DVec3::Y * radius,
        Some(ShapeKind::Box {
            centre,
            half_extents,
        }) => centre + DVec3::new(half_extents.x, -half_extents.y, 0.0),
        Some(ShapeKind::Capsule { b, radius, .. }) => b - DVec3::Y * radius,
        None => DVec3::new(0.0, -0.1, 0.0),
    }
}

/// Writes `motion` of `model`'s skeleton as BVH text in `1 / unit_scale` units per metre
/// (centimetres for 0.01), with the DeepMimic channel layout: the root `Xposition Yposition
/// Zposition Zrotation Yrotation Xrotation`, every other moving joint `Zrotation Yrotation
/// Xrotation`. Fixed joints become their parent's End Site.
pub fn write_bvh(motion: &Motion, model: &BodyModel, unit_scale: f64) -> String {
    let skeleton = &model.skeleton;
    let per_metre = 1.0 / unit_scale;
    let joints = skeleton.joints();
    let mut out = String::from("HIERARCHY\n");
    fn children(joints: &[crate::body::Joint], j: usize) -> Vec<usize> {
        (0..joints.len())
            .filter(|&c| joints[c].parent == Some(j))
            .collect()
    }
    fn write_joint(out: &mut String, model: &BodyModel, j: usize, depth: usize, per_metre: f64) {
        let joints = model.skeleton.joints();
        let pad = "  ".repeat(depth);
        let o = joints[j].offset * per_metre;
        let kw = if depth == 0 { "ROOT" } else { "JOINT" };
        let _ = writeln!(
            out,
            "{pad}{kw} {}\n{pad}{{\n{pad}  OFFSET {:.6} {:.6} {:.6}",
            joints[j].name, o.x, o.y, o.z
        );
        let channels = if joints[j].kind == JointKind::Root {
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
        } else {
            "CHANNELS 3 Zrotation Yrotation Xrotation"
        };
        let _ = writeln!(out, "{pad}  {channels}");
        let kids = children(joints, j);
        let moving: Vec<usize> = kids
            .iter()
            .copied()
            .filter(|&c| joints[c].kind != JointKind::Fixed)
            .collect();
        for &c in &moving {
            write_joint(out, model, c, depth + 1, per_metre);
        }
        let fixed: Vec<usize> = kids
            .iter()
            .copied()
            .filter(|&c| joints[c].kind == JointKind::Fixed)
            .collect();
        let site = if let Some(&f) = fixed.first() {
            Some(joints[f].offset)
        } else if moving.is_empty() {
            Some(end_site(model, j))
        } else {
            None
        };
        if let Some(s) = site {
            let s = s * per_metre;
            let _ = writeln!(
                out,
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {:.6} {:.6} {:.6}\n{pad}  }}",
                s.x, s.y, s.z
            );
        }
        let _ = writeln!(out, "{pad}}}");
    }
    write_joint(&mut out, model, 0, 0, per_metre);
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {:.10}",
        motion.frames().len(),
        motion.frame_time()
    );
    for pose in motion.frames() {
        let mut line = String::new();
        let t = pose.root_translation() * per_metre;
        let _ = write!(line, "{:.6} {:.6} {:.6}", t.x, t.y, t.z);
        for joint in joints.iter() {
            let v = &pose.values()[joint.dof_start..joint.dof_start + joint.kind.dof_count()];
            let q = match joint.kind {
                JointKind::Root => rotvec_to_quat(DVec3::new(v[3], v[4], v[5])),
                JointKind::Ball => rotvec_to_quat(DVec3::new(v[0], v[1], v[2])),
                JointKind::Hinge { axis } => DQuat::from_axis_angle(axis, v[0]),
                JointKind::Fixed => continue,
            };
            let (z, y, x) = match joint.kind {
                // A z hinge writes its angle unwrapped, so flexion past ±180° survives.
                JointKind::Hinge { axis } if axis == DVec3::Z => (v[0], 0.0, 0.0),
                _ => quat_to_euler_zyx(q),
            };
            let _ = write!(
                line,
                " {:.6} {:.6} {:.6}",
                z.to_degrees(),
                y.to_degrees(),
                x.to_degrees()
            );
        }
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// The BVH reading of an Euler triple in degrees (exposed for tests of the convention).
pub fn bvh_rotation_deg(z: f64, y: f64, x: f64) -> DQuat {
    euler_zyx_to_quat(z.to_radians(), y.to_radians(), x.to_radians())
}
