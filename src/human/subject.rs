//! The simulated person: the MakeHuman body built (targets), scaled to the subject's height,
//! turned into the tracker's frame, rigged on the tracker's 15-joint skeleton and posed by
//! dual-quaternion skinning.
//!
//! Rigging. The mesh gets a skeleton of its own with the tracker's joints, kinds and DoF
//! layout, its joint centres measured on the mesh (means of MakeHuman's joint vertices; the
//! root midway between the hips), so a motion's joint angles pose it directly and its joint
//! centres are the ground truth. The two rest poses differ: the tracker's skeleton stands with
//! straight limbs hanging down (DeepMimic's), MakeHuman's in an A pose with the arms 40° out
//! and the elbows bent. The mesh is bound at the pose of its own skeleton that puts the limbs
//! where the mesh has them (the *bind pose*: shoulders and hips turned onto the mesh's bones,
//! elbows and knees bent as the mesh's are), so the zero pose straightens them.
//!
//! Skinning. Dual quaternions, not linear blending: where two joints' weights meet (knees,
//! elbows, the shoulders, the spine), linear blending of the rigid transforms shrinks the skin
//! towards the joint as it bends (the "candy wrapper"), which thins exactly the silhouettes the
//! tracker looks at; blending the transforms as unit dual quaternions keeps it rigid. It costs
//! about twice as much per vertex, and the vertices are few.

use super::source::{HumanSource, TRACKER_JOINTS};
use super::HumanError;
use crate::body::kinematics::forward_kinematics;
use crate::body::skeleton::MAX_JOINTS;
use crate::body::{nominal_humanoid, BodyModel, Pose};
use crate::geometry::rotation::quat_to_rotvec;
use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};

/// Which cloth or skin a part of the body shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// Torso and upper arms.
    Shirt,
    /// Pelvis and legs.
    Trousers,
    /// Face, neck, forearms, hands.
    Skin,
    /// Feet.
    Shoes,
    /// The scalp.
    Hair,
}

/// A rigged, posable mesh of the subject.
#[derive(Debug, Clone)]
pub struct MeshSubject {
    /// The mesh's own skeleton (the tracker's joints at the mesh's joint centres), with the
    /// default shapes scaled to the subject for what needs shapes (floor shadows).
    pub body: BodyModel,
    /// The skin at the bind pose, metres, the tracker's world frame (y up, facing +x).
    bind: Vec<Vec3>,
    /// Per vertex, up to four (joint, weight).
    weights: Vec<[(u8, f32); 4]>,
    /// Triangles, indices into the vertices.
    triangles: Vec<[u32; 3]>,
    /// Per triangle, what it shows.
    regions: Vec<Region>,
    /// Inverse of each joint's world frame at the bind pose.
    bind_inverse: Vec<DAffine3>,
    /// The bind pose (the mesh as built is the skin at this pose).
    bind_pose: Pose,
    /// Height of the root above the floor at the zero pose, metres.
    standing_root_height: f64,
    /// MakeHuman's frame (decimetres) to the world: scale, the feet's height, the root's
    /// horizontal position (see [`place`](Self::place)).
    placement: (f64, f64, DVec3),
}

/// A unit dual quaternion (real, dual), f32: a rigid transform that blends.
#[derive(Debug, Clone, Copy)]
struct DualQuat {
    real: glam::Quat,
    dual: glam::Quat,
}

impl DualQuat {
    fn from_affine(m: &DAffine3) -> Self {
        let r = DQuat::from_mat3(&m.matrix3).normalize();
        let t = DQuat::from_xyzw(m.translation.x, m.translation.y, m.translation.z, 0.0);
        let d = t * r * 0.5;
        DualQuat {
            real: r.as_quat(),
            dual: d.as_quat(),
        }
    }
}

/// The joint's index in [`TRACKER_JOINTS`] order, as the humanoid lists them.
fn joint_position(source_joints: &[(String, DVec3)], name: &str) -> Result<DVec3, HumanError> {
    source_joints
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, p)| *p)
        .ok_or_else(|| HumanError::Asset(format!("the body has no joint centre for {name}")))
}

/// The rotation taking local −y onto `along` (a bone's direction) with local +x towards
/// `towards` (made perpendicular): the frame of a limb joint whose child bends about local z.
fn limb_frame(along: DVec3, towards: DVec3) -> DMat3 {
    let y = -along.normalize();
    let mut x = towards - towards.dot(y) * y;
    if x.length_squared() < 1e-12 {
        x = DVec3::X - DVec3::X.dot(y) * y;
    }
    let x = x.normalize();
    let z = x.cross(y);
    DMat3::from_cols(x, y, z)
}

impl MeshSubject {
    /// Builds `source` with the targets `build` (name, weight 0…1) and scales it to `height`
    /// metres (floor to the top of the head).
    pub fn new(
        source: &HumanSource,
        build: &[(String, f64)],
        height: f64,
    ) -> Result<Self, HumanError> {
        if !(height.is_finite() && height > 0.5 && height < 3.0) {
            return Err(HumanError::Asset(format!(
                "subject height {height} m is not a person's"
            )));
        }
        let built = built_positions(source, build)?;
        // MakeHuman faces +z with its left at +x; the tracker's world faces +x with the body's
        // right at +z: a turn of +90° about y. Then metres, feet on the floor, centred.
        let skin = &built[..source.body_count];
        let (lo, hi) = skin.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
        let scale = height / (hi - lo).max(1e-9);
        let place = |p: DVec3| DVec3::new(p.z, p.y - lo, -p.x) * scale;
        let placed: Vec<DVec3> = built.iter().map(|&p| place(p)).collect();
        let centres: Vec<(String, DVec3)> = source
            .joints
            .iter()
            .map(|(name, vs)| {
                let sum: DVec3 = vs.iter().map(|&v| placed[v as usize]).sum();
                (name.clone(), sum / vs.len().max(1) as f64)
            })
            .collect();
        let p = |name: &str| joint_position(&centres, name);
        let root = (p("right_hip")? + p("left_hip")?) / 2.0;
        let shift = DVec3::new(root.x, 0.0, root.z);
        let centre = |name: &str| -> Result<DVec3, HumanError> {
            Ok(if name == "root" { root } else { p(name)? } - shift)
        };

        // The mesh's skeleton: the tracker's joints, offsets measured on the mesh. Rest frames
        // are parallel to the world, limbs hanging straight down from their joints.
        let mut body = nominal_humanoid().map_err(|e| HumanError::Asset(e.to_string()))?;
        body.scale_uniformly(height / body.height());
        let skeleton = body.skeleton.clone();
        let names: Vec<String> = skeleton.joints().iter().map(|j| j.name.clone()).collect();
        let index = |name: &str| {
            names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| HumanError::Asset(format!("the humanoid has no joint {name}")))
        };
        let limb_child = |name: &str| match name {
            "right_elbow" => Some("right_shoulder"),
            "right_wrist" => Some("right_elbow"),
            "left_elbow" => Some("left_shoulder"),
            "left_wrist" => Some("left_elbow"),
            "right_knee" => Some("right_hip"),
            "right_ankle" => Some("right_knee"),
            "left_knee" => Some("left_hip"),
            "left_ankle" => Some("left_knee"),
            _ => None,
        };
        {
            let joints = body.skeleton.joints_mut();
            for j in joints.iter_mut() {
                let name = j.name.clone();
                j.offset = match (name.as_str(), limb_child(&name)) {
                    ("root", _) => DVec3::ZERO,
                    (_, Some(parent)) => {
                        DVec3::new(0.0, -(centre(&name)? - centre(parent)?).length(), 0.0)
                    }
                    (_, None) => {
                        let parent = match name.as_str() {
                            "chest" | "right_hip" | "left_hip" => "root",
                            _ => "chest",
                        };
                        centre(&name)? - centre(parent)?
                    }
                };
            }
        }
        // The bind pose: the root where the mesh's is, each limb turned onto the mesh's bones.
        let sk = &body.skeleton;
        let mut bind_pose = Pose::zero(sk);
        let mut v = bind_pose.values().to_vec();
        v[0..3].copy_from_slice(&centre("root")?.to_array());
        bind_pose = Pose::from_values(&v).unwrap_or(bind_pose);
        for (upper, lower, end, bend_forward) in [
            ("right_shoulder", "right_elbow", "right_wrist", true),
            ("left_shoulder", "left_elbow", "left_wrist", true),
            ("right_hip", "right_knee", "right_ankle", false),
            ("left_hip", "left_knee", "left_ankle", false),
        ] {
            let (a, b, c) = (centre(upper)?, centre(lower)?, centre(end)?);
            let (u, f) = ((b - a).normalize(), (c - b).normalize());
            // Elbows bend their forearm towards local +x (forwards); knees' plane is the body's
            // sagittal plane, the shank behind (flexion negative).
            let frame = if bend_forward {
                limb_frame(u, f)
            } else {
                limb_frame(u, DVec3::X)
            };
            let local_f = frame.transpose() * f;
            let angle = local_f.x.atan2(-local_f.y);
            bind_pose.set_ball(sk, index(upper)?, quat_to_rotvec(DQuat::from_mat3(&frame)));
            bind_pose.set_hinge(sk, index(lower)?, angle);
            // Feet flat, pointing forwards: the ankle undoes the leg's turn.
            if end.ends_with("ankle") {
                let leg = frame * DMat3::from_rotation_z(angle);
                bind_pose.set_ball(
                    sk,
                    index(end)?,
                    quat_to_rotvec(DQuat::from_mat3(&leg.transpose())),
                );
            }
        }
        let mut frames = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics(sk, &bind_pose, &mut frames);
        let bind_inverse: Vec<DAffine3> = frames[..sk.joints().len()]
            .iter()
            .map(|f| f.inverse())
            .collect();

        // Skinning weights name TRACKER_JOINTS indices; the humanoid lists the same joints.
        let mut remap = [0u8; TRACKER_JOINTS.len()];
        for (k, name) in TRACKER_JOINTS.iter().enumerate() {
            remap[k] = index(name)? as u8;
        }
        let weights: Vec<[(u8, f32); 4]> = source
            .skin
            .iter()
            .map(|w| w.map(|(j, x)| (remap[j as usize], x)))
            .collect();
        let bind: Vec<Vec3> = placed[..source.body_count]
            .iter()
            .map(|&q| (q - shift).as_vec3())
            .collect();
        let mut triangles = Vec::with_capacity(source.quads.len() * 2);
        for q in &source.quads {
            triangles.push([q[0], q[1], q[2]]);
            if q[3] != q[2] {
                triangles.push([q[0], q[2], q[3]]);
            }
        }
        let regions = regions(&bind, &weights, &triangles, &names, centre("neck")?);
        let mut subject = MeshSubject {
            body,
            bind,
            weights,
            triangles,
            regions,
            bind_inverse,
            bind_pose,
            standing_root_height: 0.0,
            placement: (scale, lo, shift),
        };
        // The floor under the zero pose (straight limbs are longer than the bent A pose).
        let zero = Pose::zero(&subject.body.skeleton);
        let mut out = vec![Vec3::ZERO; subject.vertex_count()];
        subject.skin(&zero, &mut out);
        let lowest = out.iter().map(|p| p.y).fold(f32::MAX, f32::min);
        subject.standing_root_height = -f64::from(lowest);
        Ok(subject)
    }

    /// Skin vertices.
    pub fn vertex_count(&self) -> usize {
        self.bind.len()
    }

    /// How much vertex `vertex` follows joint `joint` of [`body`](Self::body)'s skeleton
    /// (0 … 1; the weights of a vertex sum to one).
    pub fn weight(&self, vertex: usize, joint: usize) -> f32 {
        self.weights.get(vertex).map_or(0.0, |w| {
            w.iter()
                .filter(|(j, _)| *j as usize == joint)
                .map(|(_, x)| x)
                .sum()
        })
    }

    /// The skin's triangles (indices into the vertices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// What each triangle shows.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// The pose at which the skin is the built mesh.
    pub fn bind_pose(&self) -> &Pose {
        &self.bind_pose
    }

    /// The skin at the bind pose (the built, scaled, turned mesh), metres.
    pub fn bind_vertices(&self) -> &[Vec3] {
        &self.bind
    }

    /// Where a point of MakeHuman's frame (decimetres, facing +z) is in the subject's bind
    /// pose: turned +90° about y to face +x, scaled to the subject's height, the feet on the
    /// floor and the root above the origin.
    pub fn place(&self, p: DVec3) -> DVec3 {
        let (scale, lo, shift) = self.placement;
        DVec3::new(p.z, p.y - lo, -p.x) * scale - shift
    }

    /// Height of the root above the floor when standing at the zero pose, metres.
    pub fn standing_root_height(&self) -> f64 {
        self.standing_root_height
    }

    /// Poses the skin at `pose` (of [`body`](Self::body)'s skeleton) into `out` (one entry per
    /// vertex), by dual-quaternion skinning. Allocates nothing.
    pub fn skin(&self, pose: &Pose, out: &mut [Vec3]) {
        let sk = &self.body.skeleton;
        let n = sk.joints().len();
        let mut frames = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics(sk, pose, &mut frames);
        let mut dq = [DualQuat {
            real: glam::Quat::IDENTITY,
            dual: glam::Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        }; MAX_JOINTS];
        for j in 0..n {
            dq[j] = DualQuat::from_affine(&(frames[j] * self.bind_inverse[j]));
        }
        for ((o, &p), w) in out.iter_mut().zip(&self.bind).zip(&self.weights) {
            let first = dq[w[0].0 as usize].real;
            let (mut real, mut dual) = (glam::Vec4::ZERO, glam::Vec4::ZERO);
            for &(j, x) in w {
                if x == 0.0 {
                    continue;
                }
                let d = &dq[j as usize];
                // Antipodal quaternions are the same rotation: blend on one hemisphere.
                let s = if d.real.dot(first) < 0.0 { -x } else { x };
                real += glam::Vec4::from(d.real) * s;
                dual += glam::Vec4::from(d.dual) * s;
            }
            let len = real.length();
            if len < 1e-12 {
                *o = p;
                continue;
            }
            let r = glam::Quat::from_vec4(real / len);
            let d = glam::Quat::from_vec4(dual / len);
            let t = (d * r.conjugate()) * 2.0;
            *o = r * p + Vec3::new(t.x, t.y, t.z);
        }
    }
}

/// The built body: `source`'s positions plus each target times its weight, decimetres.
fn built_positions(
    source: &HumanSource,
    build: &[(String, f64)],
) -> Result<Vec<DVec3>, HumanError> {
    let mut out: Vec<DVec3> = source
        .positions
        .iter()
        .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect();
    for (name, weight) in build {
        let target = source
            .targets
            .iter()
            .find(|t| &t.name == name)
            .ok_or_else(|| {
                HumanError::Asset(format!(
                    "no build target {name:?}; the targets are: {}",
                    source.target_names().join(", ")
                ))
            })?;
        if !(0.0..=1.0).contains(weight) {
            return Err(HumanError::Asset(format!(
                "build target {name}: weight {weight} is not within 0 ... 1"
            )));
        }
        for (v, d) in &target.deltas {
            if let Some(p) = out.get_mut(*v as usize) {
                *p += DVec3::new(d[0] as f64, d[1] as f64, d[2] as f64) * *weight;
            }
        }
    }
    Ok(out)
}

/// Each triangle's region from its vertices' dominant joints: trousers on the pelvis and legs,
/// shoes on the feet, a shirt with short sleeves, skin elsewhere, hair on the scalp (head
/// vertices high on the head or behind its crown).
fn regions(
    bind: &[Vec3],
    weights: &[[(u8, f32); 4]],
    triangles: &[[u32; 3]],
    names: &[String],
    neck: DVec3,
) -> Vec<Region> {
    let head_top = bind.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    let neck = neck.as_vec3();
    let head = (head_top - neck.y).max(1e-3);
    // The head's centre front to back: the mean of its vertices above the chin.
    let vertex_region = |i: usize| -> Region {
        let dominant = weights[i]
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |w| w.0 as usize);
        let name = names.get(dominant).map_or("root", String::as_str);
        match name {
            "root" | "right_hip" | "left_hip" | "right_knee" | "left_knee" => Region::Trousers,
            "right_ankle" | "left_ankle" => Region::Shoes,
            "chest" | "right_shoulder" | "left_shoulder" => Region::Shirt,
            "neck" => {
                let p = bind[i];
                let up = (p.y - neck.y) / head;
                let back = neck.x - p.x;
                if up > 0.72 || (up > 0.4 && back > 0.02) {
                    Region::Hair
                } else {
                    Region::Skin
                }
            }
            _ => Region::Skin,
        }
    };
    let per_vertex: Vec<Region> = (0..bind.len()).map(vertex_region).collect();
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| per_vertex[i as usize]);
            if b == c {
                b
            } else {
                a
            }
        })
        .collect()
}
