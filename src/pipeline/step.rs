//! One frame set in, masks and a pose out: the per-frame-set work every driver shares
//! (`rigtrack run`'s real-time loop, `rigtrack eval`, `rigtrack segment`, the tests). The
//! tracker plans the frame set ([`Tracker::request`]), each camera's [`Segmenter`] answers with
//! a [`SegmentedView`] into its slot here, and the tracker fits the pose to those values
//! (with the motion prior and the pose's status). A new per-frame stage goes here, once.

use crate::segment::stage::{segment_all, FrameIn, SegmentRequest, SegmentedView, Segmenter};
use crate::track::{TrackOutput, Tracker};
use crate::Error;
use rig_config::Rig;
use std::path::Path;

/// What one step made of a frame set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// The tracker's result (pose, status, fit).
    pub track: TrackOutput,
    /// True when too few backgrounds were learned before this frame set for a fitted pose:
    /// the frames went into learning and the pose means nothing yet.
    pub learning: bool,
}

/// The segmenters, their result slots and the tracker of one rig, sized at start-up.
pub struct FrameSetStep {
    segmenters: Vec<Segmenter>,
    views: Vec<SegmentedView>,
    tracker: Tracker,
    /// Segment the views on the pool's two threads (the machine has the cores).
    parallel: bool,
}

impl FrameSetStep {
    /// The step for `rig`'s cameras and subject (no motion prior; see
    /// [`tracker_mut`](Self::tracker_mut)).
    pub fn new(rig: &Rig) -> Result<Self, Error> {
        let tracker = Tracker::new(rig)?;
        let segmenters: Vec<Segmenter> = (0..rig.cameras.len())
            .map(|i| Segmenter::new(rig, i))
            .collect();
        let views = segmenters.iter().map(Segmenter::new_output).collect();
        Ok(FrameSetStep {
            segmenters,
            views,
            tracker,
            parallel: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
        })
    }

    /// The tracker (its model, its views' evidence).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The tracker, to set its prior, budget or refinement.
    pub fn tracker_mut(&mut self) -> &mut Tracker {
        &mut self.tracker
    }

    /// Every camera's segmentation stage.
    pub fn segmenters(&self) -> &[Segmenter] {
        &self.segmenters
    }

    /// Loads each camera's background from `dir/<camera id>.rtbg` instead of learning it.
    pub fn load_backgrounds(&mut self, rig: &Rig, dir: &Path) -> Result<(), Error> {
        for (s, camera) in self.segmenters.iter_mut().zip(&rig.cameras) {
            s.background_mut()
                .load(&dir.join(format!("{}.rtbg", camera.id)))?;
        }
        Ok(())
    }

    /// Saves camera `camera`'s learned background as `dir/<camera id>.rtbg`.
    pub fn save_background(&mut self, rig: &Rig, camera: usize, dir: &Path) -> Result<(), Error> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        if let (Some(s), Some(c)) = (self.segmenters.get_mut(camera), rig.cameras.get(camera)) {
            s.background_mut()
                .save(&dir.join(format!("{}.rtbg", c.id)))?;
        }
        Ok(())
    }

    /// The last frame set's segmentation, per camera.
    pub fn views(&self) -> &[SegmentedView] {
        &self.views
    }

    /// Cameras whose background is learned.
    pub fn views_ready(&self) -> usize {
        self.segmenters.iter().filter(|s| s.is_ready()).count()
    }

    /// Segments and tracks one frame set: `frames[c]` is camera c's frame, or `None` when it
    /// is missing or damaged.
    pub fn step(&mut self, frames: &[Option<FrameIn<'_>>]) -> StepOutput {
        let learning = self.views_ready() < self.tracker.min_views();
        let request = self.tracker.request();
        segment_all(
            &mut self.segmenters,
            &mut self.views,
            frames,
            request,
            self.parallel,
        );
        let track = self.tracker.track(&self.views);
        StepOutput { track, learning }
    }

    /// Segments one frame set as `request` asks, without tracking (`rigtrack segment`, which
    /// brings its own shape prior).
    pub fn segment_only(&mut self, frames: &[Option<FrameIn<'_>>], request: &SegmentRequest) {
        segment_all(
            &mut self.segmenters,
            &mut self.views,
            frames,
            request,
            self.parallel,
        );
    }
}
