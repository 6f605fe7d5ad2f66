//! The joint tree: joint types, offsets, limits and the DoF layout of the pose vector.

use glam::DVec3;

/// Capacity for joints; fixed so per-frame buffers can be arrays.
pub const MAX_JOINTS: usize = 24;

/// How a joint moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// The free root: 3 translations (metres, world frame) then a rotation vector (radians).
    Root,
    /// A ball joint: a rotation vector (radians) in the parent-aligned joint frame, 3 DoF.
    Ball,
    /// A hinge about a unit axis of the joint frame, 1 DoF (radians).
    Hinge {
        /// Unit rotation axis in the joint frame.
        axis: DVec3,
    },
    /// No DoF (an end joint that carries a shape, such as a wrist).
    Fixed,
}

impl JointKind {
    /// Number of pose values the joint owns.
    pub fn dof_count(self) -> usize {
        match self {
            JointKind::Root => 6,
            JointKind::Ball => 3,
            JointKind::Hinge { .. } => 1,
            JointKind::Fixed => 0,
        }
    }
}

/// One joint of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name (DeepMimic's names for the default humanoid).
    pub name: String,
    /// Index of the parent joint; `None` only for the root.
    pub parent: Option<usize>,
    /// Position of the joint in its parent's frame at rest, metres. Rest frames are parallel
    /// to the world frame (as in BVH), so the rest position is the sum of offsets.
    pub offset: DVec3,
    /// The joint type.
    pub kind: JointKind,
    /// Limits per DoF, radians (translations: metres), as (low, high). Unused entries are
    /// (−∞, ∞).
    pub limits: [(f64, f64); 3],
    /// Index of the joint's first value in the pose vector.
    pub dof_start: usize,
}

/// A kinematic tree whose joints are listed parents before children.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    joints: Vec<Joint>,
    dof_names: Vec<String>,
}

/// Why a joint list is not a usable skeleton.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkeletonError {
    /// The first joint must be the only root.
    #[error("joint {index} ({name}): the first joint must be the Root and the only one without a parent")]
    BadRoot {
        /// Joint index.
        index: usize,
        /// Joint name.
        name: String,
    },
    /// A parent must come before its child.
    #[error("joint {index} ({name}): its parent must be listed before it")]
    ParentOrder {
        /// Joint index.
        index: usize,
        /// Joint name.
        name: String,
    },
    /// Too many joints or DoF for the fixed-size buffers.
    #[error(
        "{joints} joints / {dofs} DoF exceed the capacity ({max_joints} joints, {max_dofs} DoF)"
    )]
    TooLarge {
        /// Joints given.
        joints: usize,
        /// DoF given.
        dofs: usize,
        /// Joint capacity.
        max_joints: usize,
        /// DoF capacity.
        max_dofs: usize,
    },
}

impl Skeleton {
    /// Builds a skeleton, assigning each joint's `dof_start` and the DoF names
    /// (`root_tx, root_ty, root_tz, root_rx, root_ry, root_rz`, `<joint>_x/_y/_z` for ball
    /// joints, `<joint>` for hinges).
    pub fn new(mut joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        let mut dof_names = Vec::new();
        for (index, joint) in joints.iter_mut().enumerate() {
            let is_root = joint.kind == JointKind::Root;
            let root_ok = if index == 0 {
                is_root && joint.parent.is_none()
            } else {
                !is_root && joint.parent.is_some()
            };
            if !root_ok {
                return Err(SkeletonError::BadRoot {
                    index,
                    name: joint.name.clone(),
                });
            }
            if joint.parent.is_some_and(|p| p >= index) {
                return Err(SkeletonError::ParentOrder {
                    index,
                    name: joint.name.clone(),
                });
            }
            joint.dof_start = dof_names.len();
            match joint.kind {
                JointKind::Root => {
                    for s in ["tx", "ty", "tz", "rx", "ry", "rz"] {
                        dof_names.push(format!("{}_{s}", joint.name));
                    }
                }
                JointKind::Ball => {
                    for s in ["x", "y", "z"] {
                        dof_names.push(format!("{}_{s}", joint.name));
                    }
                }
                JointKind::Hinge { .. } => dof_names.push(joint.name.clone()),
                JointKind::Fixed => {}
            }
        }
        if joints.len() > MAX_JOINTS || dof_names.len() > super::MAX_DOF {
            return Err(SkeletonError::TooLarge {
                joints: joints.len(),
                dofs: dof_names.len(),
                max_joints: MAX_JOINTS,
                max_dofs: super::MAX_DOF,
            });
        }
        Ok(Skeleton { joints, dof_names })
    }

    /// The joints, parents before children.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Mutable access for scaling offsets; the tree structure cannot change through it.
    pub(crate) fn joints_mut(&mut self) -> &mut [Joint] {
        &mut self.joints
    }

    /// Number of values in a pose vector of this skeleton.
    pub fn dof_count(&self) -> usize {
        self.dof_names.len()
    }

    /// The name of each pose value, in pose-vector order.
    pub fn dof_names(&self) -> &[String] {
        &self.dof_names
    }

    /// The index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The first pose column of the joint called `name` (its DoF start).
    pub fn dof_start_of(&self, name: &str) -> Option<usize> {
        self.joint_index(name).map(|j| self.joints[j].dof_start)
    }

    /// The indices of the joints from the root down to `joint` inclusive, written into `out`;
    /// returns how many were written.
    pub fn chain(&self, joint: usize, out: &mut [usize; MAX_JOINTS]) -> usize {
        let mut n = 0;
        let mut j = Some(joint);
        while let Some(i) = j {
            out[n] = i;
            n += 1;
            j = self.joints[i].parent;
        }
        out[..n].reverse();
        n
    }

    /// Rest position of every joint in world coordinates (the summed offsets), metres.
    pub fn rest_positions(&self) -> Vec<DVec3> {
        let mut out: Vec<DVec3> = Vec::with_capacity(self.joints.len());
        for joint in &self.joints {
            let base = joint.parent.map_or(DVec3::ZERO, |p| out[p]);
            out.push(base + joint.offset);
        }
        out
    }
}
