//! Frame sources: the [`FrameSource`] trait every camera backend implements (V4L2, simulated,
//! replayed), frame formats and metadata, and pixel conversions. A new camera backend is one
//! module here implementing [`FrameSource`] and one arm in [`open_rig_sources`].

pub mod pixels;
pub mod replay;
pub mod sim;
pub mod v4l2;
pub mod v4l2_query;

use rig_config::{CameraSource, PixelFormat, Rig};
use std::sync::Arc;

/// Size and pixel format of a camera's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameFormat {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixel format.
    pub pixel_format: PixelFormat,
}

impl FrameFormat {
    /// Bytes of one full frame.
    pub fn frame_bytes(&self) -> usize {
        self.width as usize * self.height as usize * self.pixel_format.bytes_per_pixel()
    }

    /// Pixels of one frame.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The bytes of one frame, or [`CaptureError::BufferTooSmall`] for camera `camera` when
    /// `buf` cannot hold them: the check every backend's `next_frame` starts with.
    pub fn check_buffer(&self, camera: &str, buf: &[u8]) -> Result<usize, CaptureError> {
        let needed = self.frame_bytes();
        if buf.len() < needed {
            return Err(CaptureError::BufferTooSmall {
                camera: camera.to_string(),
                needed,
                given: buf.len(),
            });
        }
        Ok(needed)
    }
}

/// What came with a frame, besides its bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameMeta {
    /// Driver sequence number: counts every frame the camera produced, so a gap means drops.
    pub sequence: u64,
    /// Capture time on the monotonic clock, microseconds.
    pub timestamp_us: u64,
    /// Valid bytes in the buffer (less than a full frame means a short, unusable buffer).
    pub bytes_used: usize,
    /// The driver flagged the buffer as damaged (V4L2's `V4L2_BUF_FLAG_ERROR`).
    pub error_flag: bool,
    /// The timestamp is on CLOCK_MONOTONIC (V4L2's `V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`), so it
    /// compares with arrival times; simulated and replayed frames carry a clock of their own.
    pub monotonic_clock: bool,
}

/// Why a frame could not be delivered.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// No frame arrived in time (a camera that stopped delivering).
    #[error("camera {camera}: no frame within the timeout")]
    Timeout {
        /// Camera id.
        camera: String,
    },
    /// The source has no more frames (the end of a simulated motion or of a recording).
    #[error("camera {camera}: end of stream")]
    EndOfStream {
        /// Camera id.
        camera: String,
    },
    /// The caller's buffer cannot hold a frame.
    #[error(
        "camera {camera}: frame buffer of {given} bytes is smaller than a frame ({needed} bytes)"
    )]
    BufferTooSmall {
        /// Camera id.
        camera: String,
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        given: usize,
    },
    /// A V4L2 device cannot be opened, cannot do what the rig asks, or failed while
    /// streaming (unplugged, driver error).
    #[error("camera {camera}: {device}: {message}")]
    Device {
        /// Camera id.
        camera: String,
        /// The device node.
        device: String,
        /// What went wrong, and what to do about it.
        message: String,
    },
    /// A recording is unreadable or does not match the rig.
    #[error("{file}: {message}")]
    Recording {
        /// The file at fault.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// A camera backend: delivers frames one at a time into caller-owned buffers (so the
/// pipeline's frame pool, sized at start-up, owns all frame memory).
pub trait FrameSource: Send {
    /// The camera's id from the rig file.
    fn camera_id(&self) -> &str;

    /// Size and pixel format of the frames.
    fn format(&self) -> FrameFormat;

    /// Writes the next frame into `buf` (at least [`FrameFormat::frame_bytes`] long) and
    /// returns its metadata.
    fn next_frame(&mut self, buf: &mut [u8]) -> Result<FrameMeta, CaptureError>;

    /// Starts delivering (V4L2: queues the buffers and turns streaming on). The pipeline starts
    /// every camera back to back just before its capture threads, so free-running devices
    /// begin their frame clocks together; a source that is not started starts with its first
    /// [`next_frame`](Self::next_frame).
    fn start(&mut self) -> Result<(), CaptureError> {
        Ok(())
    }

    /// Reads the rest of the stream into memory when it fits in `budget_bytes`, so playing
    /// it back costs no decoding (recordings replayed at full speed); returns the bytes used,
    /// 0 when the source does not preload (live and simulated cameras) or it does not fit.
    fn preload(&mut self, budget_bytes: usize) -> Result<usize, CaptureError> {
        let _ = budget_bytes;
        Ok(0)
    }

    /// The exact foreground mask of the last delivered frame (255 = subject), when the source
    /// knows it: simulated cameras and recordings of them. Real cameras return `None`.
    fn ground_truth_mask(&self) -> Option<&[u8]> {
        None
    }

    /// The ground-truth pose of the last delivered frame (of the rendered body), when the
    /// source knows it: simulated cameras. Real cameras return `None`.
    fn ground_truth_pose(&self) -> Option<crate::body::Pose> {
        None
    }
}

/// Opens one frame source per rig camera: simulated cameras render `world` (required when the
/// rig has any), replayed cameras read their recording, V4L2 cameras are opened, set to the
/// rig's format and rate, and started.
pub fn open_rig_sources(
    rig: &Rig,
    world: Option<&Arc<sim::SimWorld>>,
) -> Result<Vec<Box<dyn FrameSource>>, crate::Error> {
    let mut out: Vec<Box<dyn FrameSource>> = Vec::with_capacity(rig.cameras.len());
    for (i, cam) in rig.cameras.iter().enumerate() {
        let format = FrameFormat {
            width: cam.width,
            height: cam.height,
            pixel_format: cam.pixel_format,
        };
        match &cam.source {
            CameraSource::Sim => {
                let world = world.ok_or_else(|| {
                    crate::Error::Unsupported(format!("camera {}: a simulated camera needs a simulated world (a motion to render)", cam.id))
                })?;
                out.push(Box::new(sim::SimCamera::new(Arc::clone(world), i)));
            }
            CameraSource::Replay(dir) => {
                out.push(Box::new(replay::ReplaySource::open(&cam.id, dir, format)?))
            }
            CameraSource::V4l2(dev) => {
                // Long enough for a slow camera's frame, short enough to notice a stalled one.
                let timeout = std::time::Duration::from_secs_f64((5.0 / cam.fps).max(0.25));
                out.push(Box::new(v4l2::V4l2Camera::open(
                    &cam.id, dev, format, cam.fps, timeout,
                )?))
            }
        }
    }
    Ok(out)
}
