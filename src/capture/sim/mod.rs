//! The simulated camera rig: the subject's (perturbed) body performing a motion, rendered
//! into every rig camera over a textured room, with sensor noise, illumination drift, soft
//! shadows, timestamp jitter and injected faults. Deterministic for a given seed. Exact
//! ground truth (pose and foreground masks) is available to tests and evaluation.

pub mod mesh;
pub mod random;
pub mod render;
pub mod scene;

use crate::body::{humanoid, BodyModel, BodyPart, HumanoidError, PlacedShape, Pose};
use crate::capture::{CaptureError, FrameFormat, FrameMeta, FrameSource};
use crate::geometry::PinholeCamera;
use crate::human::{HumanError, HumanSource, MeshSubject};
use crate::motion::Motion;
use glam::{Vec2, Vec3};
use mesh::MeshFrame;
use random::{hash, unit, NoiseTable, Stream};
use render::{render, CameraView, Clothing, Drawn, Lighting, Look, ShadowBlob, MAX_SHAPES};
use rig_config::faults::{CorruptionKind, DropRule};
use rig_config::{Rig, SegmentOverride, SimSettings, SubjectModel};
use scene::Scene;
use std::sync::Arc;

/// First timestamp of every simulated stream, microseconds (a monotonic clock never starts at 0).
const START_US: u64 = 1_000_000;

/// Why the simulated rig could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The rendered body could not be built.
    #[error("{0}")]
    Body(#[from] HumanoidError),
    /// The mesh subject could not be built.
    #[error("{0}")]
    Human(#[from] HumanError),
    /// The motion is empty.
    #[error("the motion has no frames")]
    EmptyMotion,
}

/// Everything the simulated cameras share: the rendered subject, the motion, the room's
/// per-camera views, settings and noise.
pub struct SimWorld {
    /// The skeleton (and shapes) of the body that is rendered, never the tracker's own model:
    /// the mesh subject's skeleton at its mesh's joint centres (the ground truth joint
    /// centres), or for `model = "primitives"` the rig's subject with seeded perturbations
    /// of segment lengths and radii.
    pub rendered_body: BodyModel,
    /// The mesh subject, when the rig's `sim.subject.model` is `mesh`.
    pub mesh: Option<MeshSubject>,
    /// The ground-truth motion at the rig rate, already adjusted to the rendered body.
    motion: Motion,
    /// Frame rate of `motion`, frames per second.
    motion_fps: f64,
    views: Vec<CameraView>,
    ids: Vec<String>,
    fps: Vec<f64>,
    settings: SimSettings,
    clothing: Clothing,
    noise: NoiseTable,
}

/// The seeded perturbation of the subject: every segment length and radius scaled by
/// (1 ± fraction), the sign drawn per segment.
pub fn perturbed_body(rig: &Rig) -> Result<BodyModel, HumanoidError> {
    let mut subject = rig.subject.clone();
    let nominal = humanoid(&subject)?;
    let s = &rig.sim;
    for (k, part) in BodyPart::ALL.into_iter().enumerate() {
        let sign = |salt: u64| {
            if hash(s.seed, Stream::Perturb, k as u64, salt) & 1 == 0 {
                1.0
            } else {
                -1.0
            }
        };
        let length = nominal.segment_length(part) * (1.0 + sign(0) * s.length_perturbation);
        let radius = nominal
            .shapes
            .iter()
            .find(|sh| sh.part == part)
            .map(|sh| match sh.kind {
                crate::body::ShapeKind::Capsule { radius, .. }
                | crate::body::ShapeKind::Sphere { radius, .. } => radius,
                crate::body::ShapeKind::Box { half_extents, .. } => half_extents.z,
            })
            .unwrap_or(0.05)
            * (1.0 + sign(1) * s.radius_perturbation);
        // `nominal` already includes the rig's own overrides, so these replace them.
        subject.segments.insert(
            part.segment_name().to_string(),
            SegmentOverride {
                length: Some(length),
                radius: Some(radius),
                pin: false,
            },
        );
    }
    humanoid(&subject)
}

impl SimWorld {
    /// Builds the simulated rig for `rig`: `motion` (for the tracker's skeleton; any frame
    /// rate) is resampled to the fastest camera's rate and re-rooted for the rendered body.
    /// Ray-casts each camera's background once (the costly part of start-up).
    pub fn new(rig: &Rig, motion: &Motion) -> Result<Self, SimError> {
        if motion.frames().is_empty() {
            return Err(SimError::EmptyMotion);
        }
        let tracker_body = humanoid(&rig.subject)?;
        let mesh = match rig.sim.subject.model {
            SubjectModel::Mesh => Some(MeshSubject::new(
                &HumanSource::embedded()?,
                &rig.sim.subject.build,
                rig.subject.height,
            )?),
            SubjectModel::Primitives => None,
        };
        let (rendered_body, standing) = match &mesh {
            Some(m) => (m.body.clone(), m.standing_root_height()),
            None => {
                let body = perturbed_body(rig)?;
                let standing = body.standing_root_height();
                (body, standing)
            }
        };
        let motion_fps = rig.max_fps();
        let mut motion = motion.resampled(&tracker_body.skeleton, motion_fps);
        // Keep the feet on the floor: the rendered legs are longer or shorter.
        let dy = standing - tracker_body.standing_root_height();
        let frames: Vec<Pose> = motion
            .frames()
            .iter()
            .map(|p| {
                let mut p = *p;
                p.set_root_translation(p.root_translation() + glam::DVec3::Y * dy);
                p
            })
            .collect();
        motion = Motion::new(motion.frame_time(), frames);
        let radius = rig
            .cameras
            .iter()
            .map(|c| PinholeCamera::from_rig(c).centre().length() as f32)
            .fold(0.0f32, f32::max);
        let scene = Scene::lab(rig.sim.seed, radius);
        let views = rig
            .cameras
            .iter()
            .map(|c| CameraView::new(PinholeCamera::from_rig(c), c.pixel_format, &scene))
            .collect();
        Ok(SimWorld {
            rendered_body,
            mesh,
            motion,
            motion_fps,
            views,
            ids: rig.cameras.iter().map(|c| c.id.clone()).collect(),
            fps: rig.cameras.iter().map(|c| c.fps).collect(),
            noise: NoiseTable::new(rig.sim.seed, rig.sim.noise_sigma),
            settings: rig.sim.clone(),
            clothing: Clothing::from(&rig.sim.clothing),
        })
    }

    /// Number of frames camera `camera` delivers before its end of stream: the empty frames,
    /// then the motion.
    pub fn frame_count(&self, camera: usize) -> u64 {
        self.settings.empty_frames
            + (self.motion.duration() * self.fps[camera] + 1e-6).floor() as u64
            + 1
    }

    /// Frames of the empty scene before the subject appears.
    pub fn empty_frames(&self) -> u64 {
        self.settings.empty_frames
    }

    /// The ground-truth pose of the rendered body at frame `frame` of camera `camera`;
    /// `None` while the scene is still empty.
    pub fn ground_truth_pose(&self, camera: usize, frame: u64) -> Option<Pose> {
        let frame = frame.checked_sub(self.settings.empty_frames)?;
        let t = frame as f64 / self.fps[camera];
        let k = ((t * self.motion_fps).round() as usize).min(self.motion.frames().len() - 1);
        Some(self.motion.frames()[k])
    }

    /// The ground-truth motion at the rig rate (poses of the rendered body).
    pub fn ground_truth_motion(&self) -> &Motion {
        &self.motion
    }

    /// Camera ids in rig order.
    pub fn camera_ids(&self) -> &[String] {
        &self.ids
    }

    /// The empty scene seen by camera `camera`, before illumination gain and noise.
    pub fn background(&self, camera: usize) -> &[u8] {
        self.views[camera].background()
    }

    /// The frame format of camera `camera`.
    pub fn format(&self, camera: usize) -> FrameFormat {
        self.views[camera].format
    }

    /// One frame source per camera.
    pub fn sources(self: &Arc<Self>) -> Vec<SimCamera> {
        (0..self.views.len())
            .map(|i| SimCamera::new(Arc::clone(self), i))
            .collect()
    }

    fn dropped(&self, camera: usize, frame: u64) -> bool {
        let id = &self.ids[camera];
        self.settings.drops.iter().any(|rule| match rule {
            DropRule::Window {
                cameras,
                first,
                last,
            } => cameras.matches(id) && (*first..=*last).contains(&frame),
            DropRule::Random { probability } => {
                unit(hash(self.settings.seed, Stream::Drop, camera as u64, frame)) < *probability
            }
        })
    }

    fn corruption(&self, camera: usize, frame: u64) -> Option<CorruptionKind> {
        let id = &self.ids[camera];
        self.settings
            .corruptions
            .iter()
            .find(|r| r.cameras.matches(id) && (r.first..=r.last).contains(&frame))
            .map(|r| r.kind)
    }

    /// How late frame `frame` of camera `camera` is handed over, microseconds.
    fn lateness_us(&self, camera: usize, frame: u64) -> u64 {
        let id = &self.ids[camera];
        self.settings
            .late
            .iter()
            .filter(|r| r.cameras.matches(id) && (r.first..=r.last).contains(&frame))
            .map(|r| r.delay_us)
            .max()
            .unwrap_or(0)
    }

    fn stopped(&self, camera: usize, frame: u64) -> bool {
        self.settings
            .stops
            .iter()
            .any(|s| s.camera == self.ids[camera] && frame >= s.from_frame)
    }

    /// Timestamp of frame `frame` of camera `camera`: nominal time, plus the camera's skew,
    /// plus uniform jitter within ±`jitter_us`.
    pub fn timestamp_us(&self, camera: usize, frame: u64) -> u64 {
        let nominal = START_US as f64 + frame as f64 * 1e6 / self.fps[camera];
        let skew = *self.settings.skew_us.get(&self.ids[camera]).unwrap_or(&0) as f64;
        let j = self.settings.jitter_us as f64;
        let jitter =
            (2.0 * unit(hash(
                self.settings.seed,
                Stream::Jitter,
                camera as u64,
                frame,
            )) - 1.0)
                * j;
        (nominal + skew + jitter).round().max(0.0) as u64
    }

    /// Buffers for rendering camera `camera`, sized once.
    pub fn scratch(&self, camera: usize) -> RenderScratch {
        let f = self.format(camera);
        RenderScratch {
            shapes: Vec::with_capacity(MAX_SHAPES),
            posed: vec![Vec3::ZERO; self.mesh.as_ref().map_or(0, MeshSubject::vertex_count)],
            frame: self.mesh.as_ref().map(|m| {
                MeshFrame::new(
                    f.width as usize,
                    f.height as usize,
                    m.vertex_count(),
                    m.triangles().len(),
                )
            }),
        }
    }

    /// Renders frame `frame` of camera `camera` into `out` and its exact mask into `mask`,
    /// using `scratch` (from [`scratch`](Self::scratch); an empty one is sized on first use).
    pub fn render_frame(
        &self,
        camera: usize,
        frame: u64,
        scratch: &mut RenderScratch,
        out: &mut [u8],
        mask: &mut [u8],
    ) {
        if self.mesh.is_some() && scratch.frame.is_none() {
            *scratch = self.scratch(camera);
        }
        let pose = self.ground_truth_pose(camera, frame);
        let shapes = &mut scratch.shapes;
        match &pose {
            Some(p) => self.rendered_body.place_shapes(p, shapes),
            None => shapes.clear(),
        }
        let t = frame as f64 / self.fps[camera];
        let s = &self.settings;
        let gain = 1.0
            + s.illumination_drift * (std::f64::consts::TAU * t / s.illumination_period_s).sin();
        let shadows = if let (true, Some(pose)) = (s.shadows, pose) {
            let root = pose.root_translation();
            let mut blobs = [None; 3];
            blobs[0] = Some(ShadowBlob {
                centre: Vec2::new(root.x as f32, root.z as f32),
                sigma: 0.28,
                strength: 0.35,
            });
            let mut k = 1;
            for sh in shapes.iter().filter(|sh| sh.part == BodyPart::Foot) {
                if let crate::body::ShapeKind::Box { centre, .. } = sh.kind {
                    if k < 3 {
                        blobs[k] = Some(ShadowBlob {
                            centre: Vec2::new(centre.x as f32, centre.z as f32),
                            sigma: 0.1,
                            strength: 0.3,
                        });
                        k += 1;
                    }
                }
            }
            blobs
        } else {
            [None; 3]
        };
        let light = Vec3::new(0.3, 1.0, 0.2).normalize();
        let look = Look {
            clothing: &self.clothing,
            lighting: Lighting {
                gain: gain as f32,
                light,
                shadows,
            },
            noise: &self.noise,
            noise_offset: hash(s.seed, Stream::Noise, camera as u64, frame) as usize,
        };
        let view = &self.views[camera];
        let drawn = match (&self.mesh, &mut scratch.frame, pose) {
            (Some(m), Some(mesh_frame), Some(pose)) => {
                m.skin(&pose, &mut scratch.posed);
                mesh_frame.draw(&view.camera, &scratch.posed, m.triangles(), light);
                Drawn::Mesh {
                    frame: mesh_frame,
                    regions: m.regions(),
                }
            }
            (Some(_), _, _) => Drawn::Shapes(&[]),
            (None, _, _) => Drawn::Shapes(&scratch.shapes),
        };
        render(view, drawn, &look, out, mask);
    }
}

/// What rendering one camera needs besides the world: the placed shapes, the posed mesh and
/// its rasterisation, all sized once ([`SimWorld::scratch`]).
#[derive(Default)]
pub struct RenderScratch {
    /// The rendered body's shapes at the frame's pose.
    pub shapes: Vec<PlacedShape>,
    /// The mesh's vertices at the frame's pose.
    pub posed: Vec<Vec3>,
    /// The mesh's rasterisation in this camera.
    pub frame: Option<MeshFrame>,
}

/// One simulated camera: a [`FrameSource`] that renders the shared world.
pub struct SimCamera {
    world: Arc<SimWorld>,
    camera: usize,
    next: u64,
    scratch: RenderScratch,
    mask: Vec<u8>,
    last_frame: Option<u64>,
}

impl SimCamera {
    /// The source for camera index `camera` of `world`.
    pub fn new(world: Arc<SimWorld>, camera: usize) -> Self {
        let pixels = world.format(camera).pixel_count();
        let scratch = world.scratch(camera);
        SimCamera {
            world,
            camera,
            next: 0,
            scratch,
            mask: vec![0; pixels],
            last_frame: None,
        }
    }

    /// The exact foreground mask (255 = subject) of the last delivered frame.
    pub fn last_mask(&self) -> &[u8] {
        &self.mask
    }

    /// The frame index (= sequence number) of the last delivered frame.
    pub fn last_frame(&self) -> Option<u64> {
        self.last_frame
    }

    /// The shared world.
    pub fn world(&self) -> &Arc<SimWorld> {
        &self.world
    }
}

impl FrameSource for SimCamera {
    fn camera_id(&self) -> &str {
        &self.world.ids[self.camera]
    }

    fn format(&self) -> FrameFormat {
        self.world.format(self.camera)
    }

    fn ground_truth_mask(&self) -> Option<&[u8]> {
        self.last_frame.map(|_| self.mask.as_slice())
    }

    fn ground_truth_pose(&self) -> Option<Pose> {
        self.last_frame
            .and_then(|f| self.world.ground_truth_pose(self.camera, f))
    }

    fn next_frame(&mut self, buf: &mut [u8]) -> Result<FrameMeta, CaptureError> {
        let w = &self.world;
        let c = self.camera;
        let bytes = w.format(c).check_buffer(&w.ids[c], buf)?;
        let total = w.frame_count(c);
        // Dropped frames are skipped: their sequence numbers never arrive, as with V4L2.
        while self.next < total && w.dropped(c, self.next) && !w.stopped(c, self.next) {
            self.next += 1;
        }
        if self.next >= total {
            return Err(CaptureError::EndOfStream {
                camera: w.ids[c].clone(),
            });
        }
        let frame = self.next;
        if w.stopped(c, frame) {
            return Err(CaptureError::Timeout {
                camera: w.ids[c].clone(),
            });
        }
        self.next += 1;
        w.render_frame(
            c,
            frame,
            &mut self.scratch,
            &mut buf[..bytes],
            &mut self.mask,
        );
        self.last_frame = Some(frame);
        let mut meta = FrameMeta {
            sequence: frame,
            timestamp_us: w.timestamp_us(c, frame),
            bytes_used: bytes,
            error_flag: false,
            monotonic_clock: false,
        };
        // Held back as a driver would: the call returns late, the timestamp is the frame's.
        let late_us = w.lateness_us(c, frame);
        if late_us > 0 {
            std::thread::sleep(std::time::Duration::from_micros(late_us));
        }
        match w.corruption(c, frame) {
            Some(CorruptionKind::Garbage) => {
                for (i, b) in buf[..bytes].iter_mut().enumerate() {
                    *b = hash(w.settings.seed, Stream::Garbage, frame, i as u64) as u8;
                }
            }
            Some(CorruptionKind::Truncate) => meta.bytes_used = bytes / 2,
            Some(CorruptionKind::ErrorFlag) => meta.error_flag = true,
            None => {}
        }
        Ok(meta)
    }
}
