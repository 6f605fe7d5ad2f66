//! A procedural gait: walking or jogging at a given speed and step frequency, optionally
//! turning, for the default humanoid. It is the embedded default motion (so the product runs
//! without any data files) and an extra source of prior clips.
//!
//! The feet follow explicit world trajectories (planted during stance, lifted on an arc in
//! swing), the root bobs and sways, and two-link leg IK turns the foot targets into hip and
//! knee angles, so the feet really plant; the arms counter-swing against the legs.

use super::clip::Motion;
use crate::body::{BodyModel, Pose};
use crate::geometry::rotation::quat_to_rotvec;
use glam::{DQuat, DVec3};
use std::f64::consts::{PI, TAU};

/// Walking or jogging.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitStyle {
    /// Double support, stance ~60 % of the cycle.
    Walk,
    /// A flight phase, stance ~38 % of the cycle.
    Jog,
}

/// Parameters of the generated gait.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitParams {
    /// Walk or jog.
    pub style: GaitStyle,
    /// Forward speed, metres per second.
    pub speed: f64,
    /// Steps per second (two steps make one stride).
    pub step_frequency: f64,
    /// Turning rate, radians per second (positive turns left, about +y).
    pub turn_rate: f64,
    /// Length of the generated motion, seconds.
    pub duration: f64,
    /// Frame rate of the generated motion, frames per second.
    pub fps: f64,
    /// Initial heading, radians about +y (0 faces +x).
    pub heading: f64,
}

impl GaitParams {
    /// A comfortable walk: 1.2 m/s at 1.8 steps/s, straight, 10 s at 60 fps.
    pub fn walking() -> Self {
        GaitParams {
            style: GaitStyle::Walk,
            speed: 1.2,
            step_frequency: 1.8,
            turn_rate: 0.0,
            duration: 10.0,
            fps: 60.0,
            heading: 0.0,
        }
    }

    /// An easy jog: 2.6 m/s at 2.7 steps/s.
    pub fn jogging() -> Self {
        GaitParams {
            style: GaitStyle::Jog,
            speed: 2.6,
            step_frequency: 2.7,
            ..Self::walking()
        }
    }

    /// Stride period, seconds.
    fn stride_period(&self) -> f64 {
        2.0 / self.step_frequency
    }

    fn stance_fraction(&self) -> f64 {
        match self.style {
            GaitStyle::Walk => 0.6,
            GaitStyle::Jog => 0.38,
        }
    }
}

/// Body dimensions the gait needs.
struct Legs {
    thigh: f64,
    shank: f64,
    /// Hip offsets from the root (right, left), metres.
    hips: [DVec3; 2],
    /// Height of the ankle above the sole, metres.
    ankle_height: f64,
    index: GaitJoints,
}

/// Joint indices in the skeleton.
struct GaitJoints {
    hips: [usize; 2],
    knees: [usize; 2],
    ankles: [usize; 2],
    shoulders: [usize; 2],
    elbows: [usize; 2],
    chest: usize,
    neck: usize,
}

/// Why a gait could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaitError {
    /// The skeleton lacks a joint the gait drives.
    #[error("the body model has no joint `{0}`; the procedural gait needs the default humanoid")]
    MissingJoint(String),
    /// A parameter is out of range.
    #[error("gait parameter {what} must be {range} (got {value})")]
    BadParameter {
        /// Which parameter.
        what: &'static str,
        /// The accepted range.
        range: &'static str,
        /// The value given.
        value: f64,
    },
}

fn legs(model: &BodyModel) -> Result<Legs, GaitError> {
    let sk = &model.skeleton;
    let idx = |n: &str| {
        sk.joint_index(n)
            .ok_or_else(|| GaitError::MissingJoint(n.to_string()))
    };
    let index = GaitJoints {
        hips: [idx("right_hip")?, idx("left_hip")?],
        knees: [idx("right_knee")?, idx("left_knee")?],
        ankles: [idx("right_ankle")?, idx("left_ankle")?],
        shoulders: [idx("right_shoulder")?, idx("left_shoulder")?],
        elbows: [idx("right_elbow")?, idx("left_elbow")?],
        chest: idx("chest")?,
        neck: idx("neck")?,
    };
    let j = sk.joints();
    let thigh = j[index.knees[0]].offset.length();
    let shank = j[index.ankles[0]].offset.length();
    let ankle_height = model.standing_root_height() - thigh - shank;
    Ok(Legs {
        thigh,
        shank,
        hips: [j[index.hips[0]].offset, j[index.hips[1]].offset],
        ankle_height,
        index,
    })
}

/// Forward direction for heading ψ (0 → +x).
fn forward(psi: f64) -> DVec3 {
    DVec3::new(psi.cos(), 0.0, -psi.sin())
}

/// Right-hand direction for heading ψ (0 → +z).
fn right(psi: f64) -> DVec3 {
    DVec3::new(psi.sin(), 0.0, psi.cos())
}

/// The gait path: heading and ground position of the root at time t.
fn path(p: &GaitParams, t: f64) -> (f64, DVec3) {
    let psi = p.heading + p.turn_rate * t;
    if p.turn_rate.abs() < 1e-9 {
        return (psi, forward(p.heading) * p.speed * t);
    }
    let k = p.speed / p.turn_rate;
    let pos = DVec3::new(
        k * (psi.sin() - p.heading.sin()),
        0.0,
        k * (psi.cos() - p.heading.cos()),
    );
    (psi, pos)
}

/// Two-link IK in a plane: thigh angle α (from −y towards +x) and knee angle k ≤ 0 that put
/// the ankle at (x, y) from the hip; out-of-reach targets are met as closely as possible.
fn two_link(l1: f64, l2: f64, x: f64, y: f64) -> (f64, f64) {
    let d = (x * x + y * y)
        .sqrt()
        .clamp((l1 - l2).abs() + 1e-6, l1 + l2 - 1e-6);
    let cos_k = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let k = -cos_k.acos();
    let phi = x.atan2(-y);
    let alpha = phi - (l2 * k.sin()).atan2(l1 + l2 * k.cos());
    (alpha, k)
}

/// Generates the gait for `model` (the default humanoid or a scaled copy).
pub fn generate(model: &BodyModel, p: &GaitParams) -> Result<Motion, GaitError> {
    for (what, value, ok, range) in [
        (
            "speed",
            p.speed,
            (0.0..=6.0).contains(&p.speed),
            "within 0 ... 6 m/s",
        ),
        (
            "step_frequency",
            p.step_frequency,
            (0.5..=4.0).contains(&p.step_frequency),
            "within 0.5 ... 4 steps/s",
        ),
        (
            "turn_rate",
            p.turn_rate,
            p.turn_rate.abs() <= 2.0,
            "within -2 ... 2 rad/s",
        ),
        (
            "duration",
            p.duration,
            p.duration > 0.0 && p.duration <= 3600.0,
            "within 0 ... 3600 s",
        ),
        (
            "fps",
            p.fps,
            p.fps > 0.0 && p.fps <= 1000.0,
            "within 0 ... 1000",
        ),
    ] {
        if !(ok && value.is_finite()) {
            return Err(GaitError::BadParameter { what, range, value });
        }
    }
    let legs = legs(model)?;
    let n = (p.duration * p.fps).floor() as usize + 1;
    let mut frames = Vec::with_capacity(n);
    for i in 0..n {
        frames.push(pose_at(model, &legs, p, i as f64 / p.fps));
    }
    Ok(Motion::new(1.0 / p.fps, frames))
}

/// World ankle position of foot `f` (0 right, 1 left) at time t, and its swing progress
/// (`None` in stance).
fn ankle_target(legs: &Legs, p: &GaitParams, f: usize, t: f64) -> (DVec3, Option<f64>) {
    let period = p.stride_period();
    let beta = p.stance_fraction();
    let offset = 0.5 * f as f64;
    let cycle_pos = t / period - offset;
    let c = cycle_pos.floor();
    let phase = cycle_pos - c;
    let side = if f == 0 { 1.0 } else { -1.0 };
    let half_width = legs.hips[0].z.abs();
    let plant = |cycle: f64| {
        let t_mid = (cycle + beta / 2.0 + offset) * period;
        let (psi, pos) = path(p, t_mid);
        pos + right(psi) * side * half_width + DVec3::Y * legs.ankle_height
    };
    if phase < beta {
        return (plant(c), None);
    }
    let u = (phase - beta) / (1.0 - beta);
    let from = plant(c);
    let to = plant(c + 1.0);
    let s = 0.5 - 0.5 * (PI * u).cos();
    let lift = match p.style {
        GaitStyle::Walk => 0.1,
        GaitStyle::Jog => 0.2,
    } * (PI * u).sin();
    (from + (to - from) * s + DVec3::Y * lift, Some(u))
}

fn pose_at(model: &BodyModel, legs: &Legs, p: &GaitParams, t: f64) -> Pose {
    let sk = &model.skeleton;
    let ix = &legs.index;
    let mut pose = Pose::zero(sk);
    let period = p.stride_period();
    let beta = p.stance_fraction();
    let phase_r = (t / period).rem_euclid(1.0);
    let leg = legs.thigh + legs.shank;
    let (psi, ground) = path(p, t);
    // Root height: walking is lowest at heel strike, jogging at mid-stance.
    let y = match p.style {
        GaitStyle::Walk => {
            legs.ankle_height + 0.99 * leg - 0.045 * 0.5 * (1.0 + (2.0 * TAU * phase_r).cos())
        }
        GaitStyle::Jog => {
            legs.ankle_height
                + 0.93 * leg
                + 0.06 * 0.5 * (1.0 - (2.0 * TAU * (phase_r - beta / 2.0)).cos())
        }
    };
    // Lateral sway towards the stance foot, largest at its mid-stance.
    let sway = match p.style {
        GaitStyle::Walk => 0.025,
        GaitStyle::Jog => 0.015,
    } * (TAU * (phase_r - beta / 2.0)).cos();
    // Pelvis yaw swings the hip of the forward leg forward.
    let pelvis_yaw = 0.07 * (TAU * (phase_r - beta / 2.0 - 0.25)).sin();
    let root_pos = ground + right(psi) * sway + DVec3::Y * y;
    let root_rot = DQuat::from_rotation_y(psi + pelvis_yaw);
    pose.set_root_translation(root_pos);
    pose.set_root_rotation(quat_to_rotvec(root_rot));

    let mut hip_flexion = [0.0; 2];
    for (f, flexion) in hip_flexion.iter_mut().enumerate() {
        let (target, swing) = ankle_target(legs, p, f, t);
        let hip_world = root_pos + root_rot * legs.hips[f];
        let a = root_rot.inverse() * (target - hip_world);
        let gamma = (-a.z).atan2(-a.y);
        let vy = -(a.y * a.y + a.z * a.z).sqrt();
        let (alpha, knee) = two_link(legs.thigh, legs.shank, a.x, vy);
        *flexion = alpha;
        let q_hip = DQuat::from_rotation_x(gamma) * DQuat::from_rotation_z(alpha);
        pose.set_ball(sk, ix.hips[f], quat_to_rotvec(q_hip));
        pose.set_hinge(sk, ix.knees[f], knee);
        // Foot level with the ground in stance; toe-off then a slight lift of the toes in swing.
        let pitch = match swing {
            None => 0.0,
            Some(u) => -0.35 * (PI * u.min(0.5) * 2.0).sin().max(0.0) * (1.0 - u) + 0.1 * u,
        };
        let q_above = root_rot * q_hip * DQuat::from_rotation_z(knee);
        let q_ankle =
            q_above.inverse() * DQuat::from_rotation_y(psi) * DQuat::from_rotation_z(pitch);
        pose.set_ball(sk, ix.ankles[f], quat_to_rotvec(q_ankle));
    }

    // Arms counter-swing: each arm follows the opposite leg's hip flexion.
    let (swing_gain, elbow_base, abduction) = match p.style {
        GaitStyle::Walk => (0.55, 0.25, 0.12),
        GaitStyle::Jog => (0.9, 1.35, 0.15),
    };
    for (f, side) in [(0usize, -1.0), (1usize, 1.0)] {
        let arm_swing = swing_gain * hip_flexion[1 - f];
        let q = DQuat::from_rotation_x(side * abduction) * DQuat::from_rotation_z(arm_swing);
        pose.set_ball(sk, ix.shoulders[f], quat_to_rotvec(q));
        pose.set_hinge(sk, ix.elbows[f], elbow_base + 0.25 * arm_swing.max(0.0));
    }
    // The chest counter-rotates the pelvis and leans into a jog; the head faces the path.
    let lean = match p.style {
        GaitStyle::Walk => -0.03,
        GaitStyle::Jog => -0.12,
    };
    let chest_yaw = -1.6 * pelvis_yaw;
    let q_chest = DQuat::from_rotation_y(chest_yaw) * DQuat::from_rotation_z(lean);
    pose.set_ball(sk, ix.chest, quat_to_rotvec(q_chest));
    let q_neck = DQuat::from_rotation_z(-lean) * DQuat::from_rotation_y(-(pelvis_yaw + chest_yaw));
    pose.set_ball(sk, ix.neck, quat_to_rotvec(q_neck));
    pose
}
