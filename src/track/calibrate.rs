//! Actor calibration: the subject's body dimensions (segment lengths, radii, hip and shoulder
//! widths, [`DIMENSIONS`]) estimated from the silhouettes of the first seconds of tracking.
//!
//! Method (documented choice): on well-fitted frame sets, the same point-to-line constraints
//! ICP uses are linearised over the pose *and* the dimensions. The pose is marginalised out of
//! each frame set's equations (a Schur complement: what the pose could explain by moving is not
//! credited to the body's shape), the rest is summed over [`FRAMES_PER_ROUND`] frame sets of
//! different poses, and one damped Gauss–Newton step of the dimensions is taken, at most
//! [`MAX_STEP_M`] per dimension and within [`BOUNDS`] of the rig file's starting values. After
//! [`ROUNDS`] rounds (about four seconds at 60 fps) the model is frozen: a model that keeps
//! changing would let a wrong fit reshape the body to suit itself. A rig file can pin any
//! segment (`subject.segment.NAME.pin = true`) or turn calibration off (`subject.calibrate =
//! false`). Everything is sized at construction; nothing allocates.

// Dense normal equations read as index arithmetic; iterators would hide the bounds.
#![allow(clippy::needless_range_loop)]

use super::evidence::ViewEvidence;
use super::icp::Icp;
use crate::body::dimensions::DimensionMotion;
use crate::body::kinematics::forward_kinematics;
use crate::body::{BodyModel, Dimension, Pose, DIMENSIONS, DIMENSION_COUNT, MAX_DOF, MAX_JOINTS};
use glam::DAffine3;
use rig_config::Subject;

/// Well-fitted frame sets whose equations make one calibration step.
pub const FRAMES_PER_ROUND: u32 = 10;
/// Frame sets between two that are used (consecutive poses add little).
pub const FRAME_STRIDE: u32 = 2;
/// Steps before the model is frozen.
pub const ROUNDS: u32 = 12;
/// The largest change of one dimension in one step, metres.
pub const MAX_STEP_M: f64 = 0.03;
/// Each dimension stays within these factors of its starting value (lengths, radii, widths).
pub const BOUNDS: (f64, f64) = (0.7, 1.45);
/// Fewest cameras for calibration: with two, a segment's length trades against its pose.
pub const MIN_CAMERAS: usize = 3;
/// Least silhouette overlap of a frame set used for calibration.
pub const MIN_OVERLAP: f64 = 0.55;
/// Damping of the pose block when it is marginalised (px² per unit²): keeps DoF no view sees
/// from soaking up, or handing over, information.
const POSE_DAMPING: f64 = 100.0;
/// Damping of the dimensions (px² per m²): a dimension the views barely see stays put.
const DIMENSION_DAMPING: f64 = 1.0e5;

/// Where calibration is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationState {
    /// Collecting frame sets; `round` steps taken so far.
    Calibrating {
        /// Steps taken.
        round: u32,
    },
    /// Done: the model is fixed.
    Frozen,
    /// Switched off by the rig file: the model is the rig file's.
    Off,
    /// The rig has fewer than [`MIN_CAMERAS`] cameras: the model is the rig file's.
    TooFewCameras,
}

impl CalibrationState {
    /// `calibrating`, `frozen`, `off` or `off (fewer than 3 cameras)`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationState::Calibrating { .. } => "calibrating",
            CalibrationState::Frozen => "frozen",
            CalibrationState::Off => "off",
            CalibrationState::TooFewCameras => "off (fewer than 3 cameras)",
        }
    }
}

/// One estimated dimension, for reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DimensionEstimate {
    /// Which dimension.
    pub dimension: Dimension,
    /// The rig file's value (after its overrides), metres.
    pub start: f64,
    /// The current value, metres.
    pub value: f64,
    /// True when the rig file pins it (or the model lacks it): never changed.
    pub pinned: bool,
}

/// The actor calibration's state and buffers.
pub struct ActorCalibration {
    state: CalibrationState,
    active: [bool; DIMENSION_COUNT],
    start: [f64; DIMENSION_COUNT],
    /// Summed marginal information of the dimensions (px² per m²) and gradient (px² per m).
    info: [[f64; DIMENSION_COUNT]; DIMENSION_COUNT],
    gradient: [f64; DIMENSION_COUNT],
    frames: u32,
    since_used: u32,
    // Per-frame scratch.
    transforms: [DAffine3; MAX_JOINTS],
    motion: DimensionMotion,
    frame_info: [[f64; DIMENSION_COUNT]; DIMENSION_COUNT],
    frame_gradient: [f64; DIMENSION_COUNT],
    /// Per joint, Σ w Aᵀ J_d: the pose twist rows against the dimension columns (6 × dims).
    cross_by_joint: [[[f64; DIMENSION_COUNT]; 6]; MAX_JOINTS],
    cross_used: [bool; MAX_JOINTS],
    /// The pose–dimension block and, in the last column, the pose gradient.
    cross: [[f64; DIMENSION_COUNT + 1]; MAX_DOF],
}

impl ActorCalibration {
    /// Calibration of `model` (the rig file's body, after its overrides) for `subject` seen
    /// by `cameras` cameras: the segments it pins stay as they are; `subject.calibrate = false`
    /// turns it off, and so do fewer than [`MIN_CAMERAS`] cameras.
    pub fn new(model: &BodyModel, subject: &Subject, cameras: usize) -> Self {
        let mut active = [false; DIMENSION_COUNT];
        let mut start = [0.0; DIMENSION_COUNT];
        for (k, &d) in DIMENSIONS.iter().enumerate() {
            start[k] = model.dimension(d);
            let pinned = subject
                .segments
                .get(d.segment().segment_name())
                .is_some_and(|o| o.pin);
            active[k] = start[k] > 0.0 && !pinned;
        }
        ActorCalibration {
            state: if !subject.calibrate {
                CalibrationState::Off
            } else if cameras < MIN_CAMERAS {
                CalibrationState::TooFewCameras
            } else {
                CalibrationState::Calibrating { round: 0 }
            },
            active,
            start,
            info: [[0.0; DIMENSION_COUNT]; DIMENSION_COUNT],
            gradient: [0.0; DIMENSION_COUNT],
            frames: 0,
            since_used: 0,
            transforms: [DAffine3::IDENTITY; MAX_JOINTS],
            motion: DimensionMotion::default(),
            frame_info: [[0.0; DIMENSION_COUNT]; DIMENSION_COUNT],
            frame_gradient: [0.0; DIMENSION_COUNT],
            cross_by_joint: [[[0.0; DIMENSION_COUNT]; 6]; MAX_JOINTS],
            cross_used: [false; MAX_JOINTS],
            cross: [[0.0; DIMENSION_COUNT + 1]; MAX_DOF],
        }
    }

    /// Where calibration is.
    pub fn state(&self) -> CalibrationState {
        self.state
    }

    /// Every dimension with its starting and current value.
    pub fn estimates(&self, model: &BodyModel) -> [DimensionEstimate; DIMENSION_COUNT] {
        let mut out = [DimensionEstimate {
            dimension: DIMENSIONS[0],
            start: 0.0,
            value: 0.0,
            pinned: true,
        }; DIMENSION_COUNT];
        for (k, e) in out.iter_mut().enumerate() {
            *e = DimensionEstimate {
                dimension: DIMENSIONS[k],
                start: self.start[k],
                value: model.dimension(DIMENSIONS[k]),
                pinned: !self.active[k],
            };
        }
        out
    }

    /// Uses one fitted frame set (`pose` on `views`, silhouette overlap `overlap`) if
    /// calibration is still collecting and the fit is good enough; after a round's frame sets,
    /// steps `model`'s dimensions. Returns true when the model changed.
    pub fn observe(
        &mut self,
        model: &mut BodyModel,
        icp: &mut Icp,
        views: &[ViewEvidence],
        pose: &Pose,
        overlap: f64,
    ) -> bool {
        let CalibrationState::Calibrating { round } = self.state else {
            return false;
        };
        self.since_used += 1;
        if self.since_used < FRAME_STRIDE
            || overlap < MIN_OVERLAP
            || views.iter().any(|v| !v.usable)
            || !pose.is_finite()
        {
            return false;
        }
        if !self.add_frame(model, icp, views, pose) {
            return false;
        }
        self.since_used = 0;
        self.frames += 1;
        if self.frames < FRAMES_PER_ROUND {
            return false;
        }
        let changed = self.step(model);
        self.frames = 0;
        self.info = [[0.0; DIMENSION_COUNT]; DIMENSION_COUNT];
        self.gradient = [0.0; DIMENSION_COUNT];
        self.state = if round + 1 >= ROUNDS {
            CalibrationState::Frozen
        } else {
            CalibrationState::Calibrating { round: round + 1 }
        };
        changed
    }

    /// Adds one frame set's marginal equations of the dimensions; false when it had too few
    /// correspondences or its pose block could not be solved.
    fn add_frame(
        &mut self,
        model: &BodyModel,
        icp: &mut Icp,
        views: &[ViewEvidence],
        pose: &Pose,
    ) -> bool {
        forward_kinematics(&model.skeleton, pose, &mut self.transforms);
        self.motion.update(model, &self.transforms);
        self.frame_info = [[0.0; DIMENSION_COUNT]; DIMENSION_COUNT];
        self.frame_gradient = [0.0; DIMENSION_COUNT];
        self.cross_used = [false; MAX_JOINTS];
        let (active, motion, transforms) = (&self.active, &self.motion, &self.transforms);
        let (info, gradient) = (&mut self.frame_info, &mut self.frame_gradient);
        let (cross_by_joint, cross_used) = (&mut self.cross_by_joint, &mut self.cross_used);
        let lin = icp.linearise_visiting(model, views, pose, |cp, row| {
            // J_d = A_t · dX/dθ, A_t the derivative of the residual by a translation of X.
            let mut jd = [[0.0f64; DIMENSION_COUNT]; 3];
            let mut any = false;
            for k in 0..DIMENSION_COUNT {
                if !active[k] {
                    continue;
                }
                let dx = motion.point(model, transforms, k, cp.shape, cp.world, cp.outward);
                if dx == glam::DVec3::ZERO {
                    continue;
                }
                any = true;
                for (r, jd_row) in jd.iter_mut().enumerate() {
                    jd_row[k] = row.a[r][3] * dx.x + row.a[r][4] * dx.y + row.a[r][5] * dx.z;
                }
            }
            if !any {
                return;
            }
            let w = row.weight;
            for p in 0..DIMENSION_COUNT {
                let (j0, j1, j2) = (jd[0][p] * w, jd[1][p] * w, jd[2][p] * w);
                if j0 == 0.0 && j1 == 0.0 && j2 == 0.0 {
                    continue;
                }
                gradient[p] += j0 * row.r.x + j1 * row.r.y + j2 * row.r.z;
                for q in 0..DIMENSION_COUNT {
                    info[p][q] += j0 * jd[0][q] + j1 * jd[1][q] + j2 * jd[2][q];
                }
            }
            let j = cp.joint.min(MAX_JOINTS - 1);
            if !cross_used[j] {
                cross_by_joint[j] = [[0.0; DIMENSION_COUNT]; 6];
                cross_used[j] = true;
            }
            for t in 0..6 {
                let (a0, a1, a2) = (row.a[0][t] * w, row.a[1][t] * w, row.a[2][t] * w);
                for q in 0..DIMENSION_COUNT {
                    cross_by_joint[j][t][q] += a0 * jd[0][q] + a1 * jd[1][q] + a2 * jd[2][q];
                }
            }
        });
        if lin.correspondences < super::icp::MIN_CORRESPONDENCES {
            return false;
        }
        // Fold the per-joint cross sums through each joint chain's twists: H_pd[c] = Σ tᶜ·C_j.
        let dofs = lin.eq.len();
        for row in self.cross.iter_mut().take(dofs) {
            *row = [0.0; DIMENSION_COUNT + 1];
        }
        for j in 0..MAX_JOINTS {
            if !self.cross_used[j] {
                continue;
            }
            for &c in &lin.columns[j][..lin.column_counts[j]] {
                if c >= dofs {
                    continue;
                }
                let t = &lin.twists[c];
                for q in 0..DIMENSION_COUNT {
                    self.cross[c][q] += (0..6)
                        .map(|p| t[p] * self.cross_by_joint[j][p][q])
                        .sum::<f64>();
                }
            }
        }
        for (c, g) in lin.eq.gradient().iter().enumerate() {
            self.cross[c][DIMENSION_COUNT] = *g;
        }
        // The pose's own information, marginalised: X = (H_pp + μI)⁻¹ [H_pd | g_p].
        let mut x = self.cross;
        if lin
            .eq
            .solve_columns(POSE_DAMPING, &mut x, DIMENSION_COUNT + 1)
            .is_err()
        {
            return false;
        }
        for p in 0..DIMENSION_COUNT {
            let mut g = self.frame_gradient[p];
            for c in 0..dofs {
                g -= self.cross[c][p] * x[c][DIMENSION_COUNT];
            }
            self.gradient[p] += g;
            for q in 0..DIMENSION_COUNT {
                let mut s = self.frame_info[p][q];
                for c in 0..dofs {
                    s -= self.cross[c][p] * x[c][q];
                }
                self.info[p][q] += s;
            }
        }
        true
    }

    /// One damped Gauss–Newton step of the active dimensions from the round's sums, capped
    /// and bounded; returns true when the model changed.
    fn step(&mut self, model: &mut BodyModel) -> bool {
        // The active dimensions' system, packed.
        let mut index = [0usize; DIMENSION_COUNT];
        let mut n = 0;
        for k in 0..DIMENSION_COUNT {
            if self.active[k] && self.info[k][k] > 0.0 {
                index[n] = k;
                n += 1;
            }
        }
        if n == 0 {
            return false;
        }
        let mut eq = super::solver::NormalEquations::new(n);
        for a in 0..n {
            for b in a..n {
                let v = if a == b {
                    // Half the diagonal again as Levenberg–Marquardt damping.
                    1.5 * self.info[index[a]][index[a]] + DIMENSION_DAMPING
                } else {
                    // The sums are symmetric up to rounding: use their mean.
                    0.5 * (self.info[index[a]][index[b]] + self.info[index[b]][index[a]])
                };
                eq.set(a, b, v);
            }
            eq.set_gradient(a, self.gradient[index[a]]);
        }
        let mut delta = [0.0f64; MAX_DOF];
        if eq.solve(0.0, 0.0, &mut delta).is_err() {
            return false;
        }
        let mut changed = false;
        for a in 0..n {
            let k = index[a];
            let d = DIMENSIONS[k];
            let current = model.dimension(d);
            let step = delta[a].clamp(-MAX_STEP_M, MAX_STEP_M);
            let (lo, hi) = (self.start[k] * BOUNDS.0, self.start[k] * BOUNDS.1);
            let next = (current + step).clamp(lo, hi);
            if next.is_finite() && (next - current).abs() > 1e-6 {
                model.set_dimension(d, next);
                changed = true;
            }
        }
        changed
    }
}
