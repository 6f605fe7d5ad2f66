//! The validated rig: what the rest of rigtrack consumes. Every value here has passed the
//! checks in `validate`, so users of these types need not re-check ranges.

use glam::{DMat3, DVec3};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Body segments whose length or radius the subject section may override.
pub const SEGMENT_NAMES: &[&str] = &[
    "pelvis",
    "torso",
    "head",
    "thigh",
    "shank",
    "foot",
    "upper_arm",
    "forearm",
    "hand",
];

/// A complete, validated rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Human-readable rig name.
    pub name: String,
    /// Free-form description.
    pub description: String,
    /// The cameras, in file order (index = camera index everywhere in rigtrack).
    pub cameras: Vec<Camera>,
    /// The capture volume.
    pub volume: Volume,
    /// Frame-set synchronisation settings.
    pub sync: SyncSettings,
    /// The tracked person's body dimensions.
    pub subject: Subject,
    /// Pose-estimation settings.
    pub tracker: TrackerSettings,
    /// Motion-database prior settings.
    pub prior: PriorSettings,
    /// Where poses go: every `[[output]]` entry (one `[output]` table is one entry), each
    /// written by its own thread from its own queue.
    pub outputs: Vec<OutputSink>,
    /// The simulated-camera backend's settings (used by `sim` cameras).
    pub sim: SimSettings,
    /// Segmentation settings.
    pub segmentation: SegmentationSettings,
}

/// The default skin locus's BT.601 Cb range (`segmentation.skin_cb`): Chai and Ngan's (1999)
/// box, which holds skin of most tones under white light.
pub const DEFAULT_SKIN_CB: [u8; 2] = [77, 127];
/// The default skin locus's BT.601 Cr range (`segmentation.skin_cr`), as [`DEFAULT_SKIN_CB`].
pub const DEFAULT_SKIN_CR: [u8; 2] = [133, 173];

/// Background-model segmentation and level-set refinement settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentationSettings {
    /// Frames of the empty scene the background is learned from.
    pub learn_frames: u32,
    /// Decision threshold on log(p1 / p2); above it a pixel is foreground.
    pub threshold: f64,
    /// Darkest luma ratio (pixel / background) still explained as a shadow, 0–1.
    pub shadow_min_ratio: f64,
    /// Floor on the per-pixel standard deviation, grey levels (guards against noise-free pixels).
    pub min_sigma: f64,
    /// Per-frame blending rate of the background update where a pixel is background, 0–1.
    pub update_rate: f64,
    /// Foreground blobs smaller than this are removed, pixels.
    pub min_blob_area: u32,
    /// Narrow-band level-set steps per frame (0 disables refinement).
    pub level_set_steps: u32,
    /// Curvature weight ν of the level-set energy.
    pub level_set_nu: f64,
    /// Shape-prior weight λ pulling Φ towards the projected model's signed distance.
    pub level_set_lambda: f64,
    /// Run the level set at half resolution.
    pub level_set_half_resolution: bool,
    /// Least colour gradient (3×3 Sobel over luma and chroma, grey levels × 8) of an edge
    /// inside the silhouette, which the tracker matches a limb seen in front of the body to;
    /// 0: no edges.
    pub edge_threshold: f64,
    /// Find the skin inside the silhouette (colour frames), whose outline the tracker matches
    /// the forearms, hands and head to.
    pub skin: bool,
    /// The skin locus's BT.601 Cb range, inclusive, 0–255.
    pub skin_cb: [u8; 2],
    /// The skin locus's BT.601 Cr range, inclusive, 0–255.
    pub skin_cr: [u8; 2],
}

/// How BVH files map onto the tracker skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhMapping {
    /// Multiplies BVH offsets and positions to give metres (0.01 for centimetres).
    pub unit_scale: f64,
    /// Tracker joint name → BVH joint name, for joints whose names differ.
    pub joints: BTreeMap<String, String>,
    /// BVH joints with no tracker counterpart; their rotations fold into the next mapped
    /// joint below them.
    pub ignore: Vec<String>,
}

/// Settings of the simulated camera backend.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Seed of every random choice (noise, jitter, perturbation, random drops).
    pub seed: u64,
    /// Per-pixel sensor noise, standard deviation in grey levels (0–255 scale).
    pub noise_sigma: f64,
    /// Amplitude of the slow global illumination drift, as a fraction of luma.
    pub illumination_drift: f64,
    /// Period of the illumination drift, seconds.
    pub illumination_period_s: f64,
    /// Soft floor shadows under the subject.
    pub shadows: bool,
    /// Timestamp jitter, ± microseconds (uniform).
    pub jitter_us: u32,
    /// Fraction by which rendered segment lengths differ from the tracker's model.
    pub length_perturbation: f64,
    /// Fraction by which rendered segment radii differ from the tracker's model.
    pub radius_perturbation: f64,
    /// Frame drops.
    pub drops: Vec<crate::faults::DropRule>,
    /// Frame corruptions.
    pub corruptions: Vec<crate::faults::CorruptRule>,
    /// Cameras that stop delivering.
    pub stops: Vec<crate::faults::StopRule>,
    /// Frames handed over late.
    pub late: Vec<crate::faults::LateRule>,
    /// Constant timestamp skew per camera id, microseconds.
    pub skew_us: BTreeMap<String, i64>,
    /// Frames of the empty scene before the subject appears (for learning the background).
    pub empty_frames: u64,
    /// The simulated subject's clothing colours.
    pub clothing: SimClothing,
    /// The subject's body.
    pub subject: SimSubject,
}

/// Colours of the simulated subject's clothing and skin, RGB 0–255 each, before lighting.
/// The defaults are close to the room's on purpose (shirt near the wall paint, trousers near
/// the floor), to test segmentation where colour barely separates subject from room.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimClothing {
    /// Torso and upper arms.
    pub shirt: [f64; 3],
    /// Pelvis and legs.
    pub trousers: [f64; 3],
    /// Head, forearms and hands.
    pub skin: [f64; 3],
    /// Feet.
    pub shoes: [f64; 3],
    /// The scalp (the mesh subject only).
    pub hair: [f64; 3],
}

/// What the tracker's body model starts from (before the rig file's overrides and actor
/// calibration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyTemplate {
    /// The MakeHuman base body's proportions, with shapes fitted to its skin (the default).
    MakeHuman,
    /// The DeepMimic humanoid of the motion clips (spheres, capsules and boxes).
    DeepMimic,
}

/// What the simulated subject's body is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubjectModel {
    /// The MakeHuman body mesh, skinned (the default): a person, not the tracker's shapes.
    Mesh,
    /// The tracker's own shapes (spheres, capsules, boxes) with the `sim` perturbations: for
    /// comparison and for tests that need the old subject.
    Primitives,
}

/// The simulated subject: its model and, for the mesh, its build.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSubject {
    /// Mesh or primitives.
    pub model: SubjectModel,
    /// Build targets and their weights (0 … 1), names from [`BUILD_TARGETS`]; empty: the
    /// base mesh.
    pub build: Vec<(String, f64)>,
}

/// The MakeHuman build targets the mesh subject can blend (`[sim.subject] build`).
pub const BUILD_TARGETS: [&str; 8] = [
    "african-male-young",
    "asian-female-young",
    "caucasian-female-young",
    "caucasian-male-young",
    "universal-female-young-averagemuscle-minweight",
    "universal-female-young-minmuscle-maxweight",
    "universal-male-young-averagemuscle-maxweight",
    "universal-male-young-maxmuscle-averageweight",
];

impl Rig {
    /// The highest camera rate in the rig, frames per second.
    pub fn max_fps(&self) -> f64 {
        self.cameras.iter().map(|c| c.fps).fold(0.0, f64::max)
    }
}

/// One camera of the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Unique identifier used in logs and recordings.
    pub id: String,
    /// Where frames come from.
    pub source: CameraSource,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Nominal frame rate, frames per second.
    pub fps: f64,
    /// Pixel format delivered by the source.
    pub pixel_format: PixelFormat,
    /// Pinhole intrinsics and lens distortion.
    pub intrinsics: Intrinsics,
    /// World → camera transform.
    pub extrinsics: Extrinsics,
}

/// Where a camera's frames come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CameraSource {
    /// A V4L2 capture device node such as `/dev/video0`.
    V4l2(PathBuf),
    /// The simulated-camera backend.
    Sim,
    /// A recording made by `rigtrack record`, resolved against the rig file's directory.
    Replay(PathBuf),
}

/// Pixel formats rigtrack can segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// Packed 4:2:2 Y0 U Y1 V, 2 bytes per pixel.
    Yuyv,
    /// 8-bit luma only, 1 byte per pixel.
    Grey,
}

impl PixelFormat {
    /// The FourCC-style name used in rig files and by V4L2.
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Yuyv => "YUYV",
            PixelFormat::Grey => "GREY",
        }
    }

    /// Bytes per pixel of a frame in this format.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Yuyv => 2,
            PixelFormat::Grey => 1,
        }
    }
}

/// The lens model a camera's distortion coefficients belong to (OpenCV's three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LensModel {
    /// Brown–Conrady: radial k1 k2 k3, tangential p1 p2 (OpenCV's default five).
    #[default]
    Pinhole,
    /// OpenCV's rational model: the radial factor (1 + k1 r² + k2 r⁴ + k3 r⁶) /
    /// (1 + k4 r² + k5 r⁴ + k6 r⁶), tangential p1 p2 (`CALIB_RATIONAL_MODEL`, eight
    /// coefficients).
    Rational,
    /// Kannala–Brandt fisheye (`cv::fisheye`): the angle θ from the axis maps to the image
    /// radius θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸); p1 p2 k5 k6 unused.
    Fisheye,
}

impl LensModel {
    /// The rig file's name: `pinhole`, `rational` or `fisheye`.
    pub fn name(self) -> &'static str {
        match self {
            LensModel::Pinhole => "pinhole",
            LensModel::Rational => "rational",
            LensModel::Fisheye => "fisheye",
        }
    }
}

/// Lens distortion coefficients (OpenCV order and meaning) of one [`LensModel`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Which model the coefficients belong to.
    pub model: LensModel,
    /// Radial coefficient of r² (fisheye: of θ²).
    pub k1: f64,
    /// Radial coefficient of r⁴ (fisheye: of θ⁴).
    pub k2: f64,
    /// First tangential coefficient (not fisheye).
    pub p1: f64,
    /// Second tangential coefficient (not fisheye).
    pub p2: f64,
    /// Radial coefficient of r⁶ (fisheye: of θ⁶).
    pub k3: f64,
    /// Rational: the denominator's coefficient of r²; fisheye: the coefficient of θ⁸.
    pub k4: f64,
    /// Rational: the denominator's coefficient of r⁴.
    pub k5: f64,
    /// Rational: the denominator's coefficient of r⁶.
    pub k6: f64,
}

impl Distortion {
    /// Applies the distortion to normalised image coordinates (x/z, y/z), returning distorted
    /// normalised coordinates. This defines what the rig-file coefficients mean (OpenCV's
    /// `projectPoints` and `fisheye::projectPoints`).
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = match self.model {
            LensModel::Pinhole => 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)),
            LensModel::Rational => {
                (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))
                    / (1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6)))
            }
            LensModel::Fisheye => {
                let r = r2.sqrt();
                if r < 1e-12 {
                    return (x, y);
                }
                return {
                    let s = self.radial_image_radius(r) / r;
                    (x * s, y * s)
                };
            }
        };
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// The distorted radius (normalised) of a point at undistorted radius `r`, tangential
    /// terms left out: the mapping the fold-over check needs to be increasing.
    pub fn radial_image_radius(&self, r: f64) -> f64 {
        let r2 = r * r;
        match self.model {
            LensModel::Pinhole => r * (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))),
            LensModel::Rational => {
                r * (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))
                    / (1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6)))
            }
            LensModel::Fisheye => {
                let t = r.atan();
                let t2 = t * t;
                t * (1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4))))
            }
        }
    }

    /// True when the model maps normalised coordinates onto themselves (a pinhole or
    /// rational lens with every coefficient zero; a fisheye lens never does).
    pub fn is_zero(&self) -> bool {
        self.model != LensModel::Fisheye
            && [
                self.k1, self.k2, self.p1, self.p2, self.k3, self.k4, self.k5, self.k6,
            ]
            .iter()
            .all(|&c| c == 0.0)
    }
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels from the left edge.
    pub cx: f64,
    /// Principal point y, pixels from the top edge.
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Intrinsics {
    /// Projects a point in camera coordinates (OpenCV: x right, y down, z forward, metres) to
    /// pixels, or `None` when it is not in front of the camera.
    pub fn project_camera_point(&self, p: DVec3) -> Option<(f64, f64)> {
        if p.z.is_nan() || p.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.distortion.apply(p.x / p.z, p.y / p.z);
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }
}

/// World → camera rigid transform: `X_cam = rotation · X_world + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrinsics {
    /// Rotation world → camera as an axis-angle vector (OpenCV `rvec`), radians.
    pub rotation_vector: DVec3,
    /// Translation world → camera, metres.
    pub translation: DVec3,
}

impl Extrinsics {
    /// The rotation matrix of `rotation_vector`.
    pub fn rotation_matrix(&self) -> DMat3 {
        let angle = self.rotation_vector.length();
        if angle < 1e-12 {
            return DMat3::IDENTITY;
        }
        DMat3::from_axis_angle(self.rotation_vector / angle, angle)
    }

    /// Transforms a world point (metres) into camera coordinates.
    pub fn world_to_camera(&self, p: DVec3) -> DVec3 {
        self.rotation_matrix() * p + self.translation
    }

    /// The camera centre in world coordinates, metres.
    pub fn centre(&self) -> DVec3 {
        -(self.rotation_matrix().transpose() * self.translation)
    }
}

/// Axis-aligned capture volume in world coordinates, metres, y up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Volume {
    /// Minimum corner.
    pub min: DVec3,
    /// Maximum corner.
    pub max: DVec3,
}

impl Volume {
    /// The centre of the box.
    pub fn centre(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths along x, y, z.
    pub fn size(&self) -> DVec3 {
        self.max - self.min
    }
}

/// Frame-set synchronisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncSettings {
    /// Frames whose timestamps differ by at most this much form one frame set, microseconds.
    pub tolerance_us: u32,
    /// How many cameras may be missing before a frame set counts as dropped.
    pub max_missing: usize,
}

/// Override of one body segment's nominal dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentOverride {
    /// Segment length, metres (joint to joint, or the shape's extent for end segments).
    pub length: Option<f64>,
    /// Segment radius, metres.
    pub radius: Option<f64>,
    /// Actor calibration leaves this segment's dimensions (for the pelvis and torso also the
    /// hip and shoulder widths) as the rig file sets them.
    pub pin: bool,
}

/// The tracked person's dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    /// Standing height, floor to head top, metres. Scales the nominal body uniformly.
    pub height: f64,
    /// Per-segment overrides applied after the uniform scale, keyed by [`SEGMENT_NAMES`].
    pub segments: BTreeMap<String, SegmentOverride>,
    /// The body model the tracker starts from.
    pub template: BodyTemplate,
    /// Estimate the body's dimensions from the first seconds of tracking (actor calibration),
    /// starting from these values; `false`: track with them as they are.
    pub calibrate: bool,
    /// How BVH motion files map onto the tracker skeleton.
    pub bvh: BvhMapping,
}

impl Subject {
    /// A subject of the given height with no overrides and the default BVH mapping
    /// (same joint names, centimetres).
    pub fn with_height(height: f64) -> Self {
        Subject {
            height,
            segments: BTreeMap::new(),
            template: BodyTemplate::MakeHuman,
            calibrate: true,
            bvh: BvhMapping::default(),
        }
    }
}

impl Default for BvhMapping {
    fn default() -> Self {
        BvhMapping {
            unit_scale: 0.01,
            joints: BTreeMap::new(),
            ignore: Vec::new(),
        }
    }
}

/// Pose-estimation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSettings {
    /// Upper bound on ICP iterations per frame set.
    pub max_iterations: u32,
    /// Fewest usable views for image-based tracking; below it the prior's prediction is used.
    pub min_views: usize,
    /// Time the real-time loop gives one frame set, microseconds from the start of its
    /// tracking: ICP stops early rather than run past it (the pose is then flagged DEGRADED).
    /// Half the fastest camera's frame period unless the rig file says; 0: no limit.
    pub budget_us: u32,
    /// A live `rigtrack run` asks for the tracking and output threads to be scheduled
    /// SCHED_FIFO at this priority (1 … 99), so other work on the cores cannot delay a frame
    /// set; 0: normal scheduling. Needs root or CAP_SYS_NICE; without it the run goes on at
    /// normal priority.
    pub realtime_priority: u8,
    /// A fitted pose is flagged DEGRADED while the ICP residual, averaged over the last frame
    /// sets (see the tracker), is above this, pixels; 0 (the default): never. Rig-specific.
    pub suspect_residual_px: f64,
    /// Weight of a match between a limb's outline seen in front of the body and an edge inside
    /// the silhouette (see `segmentation.edge_threshold`), relative to a match on the
    /// silhouette's outline (dimensionless); 0: the interior is not used.
    pub edge_weight: f64,
    /// Fewest usable views for the tracker's forearm-twist check (a bent forearm turned the
    /// wrong way round the upper arm); 0: never. Four views leave the twist ambiguous.
    pub twist_min_views: usize,
}

impl TrackerSettings {
    /// The per-frame-set time budget, `None` when the rig sets none (`budget_ms = 0`).
    pub fn budget(&self) -> Option<std::time::Duration> {
        (self.budget_us > 0).then(|| std::time::Duration::from_micros(u64::from(self.budget_us)))
    }
}

/// Motion-database prior settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PriorSettings {
    /// BVH clips of the motion database, resolved against the rig file's directory. Empty means
    /// the built-in procedural gait.
    pub motions: Vec<PathBuf>,
    /// Weight of the prediction's soft term in the ICP energy (dimensionless).
    pub weight: f64,
    /// Step between the speed scales of the database's copies, which span 0.5 … 2.
    pub scale_step: f64,
    /// Tracked frames compared with the database when matching (m).
    pub match_frames: usize,
}

/// Where pose records are written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OutputSink {
    /// JSON lines on standard output.
    Stdout,
    /// No output (benchmarks).
    None,
    /// JSON lines appended to a file.
    JsonLines(PathBuf),
    /// The binary pose link over a serial port.
    Serial {
        /// Device path, for example `/dev/ttyUSB0`.
        path: PathBuf,
        /// Baud rate, bits per second.
        baud: u32,
    },
    /// The VMC protocol (OSC over UDP) to a Unity, Unreal or Blender receiver or VSeeFace.
    Vmc {
        /// Receiver host name or address, for example `127.0.0.1`.
        host: String,
        /// Receiver UDP port (VMC receivers listen on 39539 by default).
        port: u16,
    },
    /// ROS 2 topics over DDS (JointState, TF, the pose status) under a namespace.
    Ros2 {
        /// The topics' namespace, for example `/rigtrack`.
        prefix: String,
    },
}
