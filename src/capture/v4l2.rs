//! Capture from V4L2 devices (the `v4l` crate): opens a rig camera's node, sets its pixel
//! format, size and frame rate (refusing what the device cannot do), streams through a few
//! mmap buffers, and delivers each frame with the driver's sequence number, monotonic
//! timestamp and error flag. Also lists the devices of the machine for `rigtrack devices`.

use super::{CaptureError, FrameFormat, FrameMeta, FrameSource};
use rig_config::PixelFormat;
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::time::Duration;
use v4l::buffer::{Flags as BufferFlags, Type};
use v4l::capability::Flags as CapFlags;
use v4l::io::mmap::Stream;
use v4l::io::traits::{CaptureStream, Stream as _};
use v4l::video::Capture;
use v4l::{Device, FourCC, Fraction};

/// mmap buffers per camera: enough that a frame in hand never stalls the driver, few enough
/// that a late frame is dropped by the driver (and shows as a sequence gap) rather than queued.
pub const V4L2_BUFFERS: u32 = 4;

/// `ENODEV`: the device went away (unplugged).
const ENODEV: i32 = 19;
/// `EINVAL`: for VIDIOC_QBUF, a buffer index beyond those the driver granted.
const EINVAL: i32 = 22;
/// poll(2)'s "readable" event: for a capture node, a filled buffer waits to be dequeued.
const POLLIN: i16 = 0x0001;

/// The V4L2 FourCC of a rig pixel format.
pub fn fourcc(pf: PixelFormat) -> FourCC {
    match pf {
        PixelFormat::Yuyv => FourCC::new(b"YUYV"),
        PixelFormat::Grey => FourCC::new(b"GREY"),
    }
}

/// A V4L2 capture device streaming for one rig camera.
pub struct V4l2Camera {
    id: String,
    path: PathBuf,
    format: FrameFormat,
    // ManuallyDrop: the v4l stream panics in its Drop when stopping fails for any reason but
    // an unplugged device, so it is stopped and dropped (or, failing that, leaked) by hand.
    stream: ManuallyDrop<Stream<'static>>,
    // ManuallyDrop too: closing the device node unwraps close()'s result inside the crate.
    device: ManuallyDrop<Device>,
    /// Driver sequence numbers are 32-bit: wraps are counted to extend them.
    last_raw_sequence: Option<u32>,
    sequence_wraps: u64,
    /// The first frame's timestamp source was not CLOCK_MONOTONIC (reported once).
    warned_clock: bool,
    /// Streaming was turned on by [`FrameSource::start`].
    started: bool,
    /// The longest wait for a frame, milliseconds.
    timeout_ms: i32,
}

fn device_error(camera: &str, path: &Path, e: &std::io::Error, doing: &str) -> CaptureError {
    let hint = match e.raw_os_error() {
        Some(2) => {
            "no such device node (is the camera plugged in? `rigtrack devices` lists what there is)"
                .to_string()
        }
        Some(13) => "permission denied (add the user to the `video` group)".to_string(),
        Some(16) => "the device is busy (another program is streaming from it)".to_string(),
        Some(19) => "the device is gone (unplugged)".to_string(),
        Some(25) => "not a V4L2 device".to_string(),
        Some(22) => "the driver refused the request (EINVAL: Invalid argument)".to_string(),
        _ => e.to_string(),
    };
    CaptureError::Device {
        camera: camera.to_string(),
        device: path.display().to_string(),
        message: format!("{doing}: {hint}"),
    }
}

impl V4l2Camera {
    /// Opens `path` for camera `id`, sets `format` at `fps` frames per second, and starts
    /// streaming with `timeout` as the longest wait for a frame.
    pub fn open(
        id: &str,
        path: &Path,
        format: FrameFormat,
        fps: f64,
        timeout: Duration,
    ) -> Result<Self, CaptureError> {
        let err = |e: &std::io::Error, doing: &str| device_error(id, path, e, doing);
        let refuse = |message: String| CaptureError::Device {
            camera: id.to_string(),
            device: path.display().to_string(),
            message,
        };
        let device = Device::with_path(path).map_err(|e| err(&e, "cannot open"))?;
        let caps = super::v4l2_query::query_caps(&device)
            .map_err(|e| err(&e, "cannot query its capabilities"))?;
        let flags = CapFlags::from(caps.flags);
        if !flags.contains(CapFlags::VIDEO_CAPTURE) {
            return Err(refuse(format!(
                "{} ({}) is not a video capture device (an output node?)",
                caps.card, caps.driver
            )));
        }
        if !flags.contains(CapFlags::STREAMING) {
            return Err(refuse(format!(
                "{} ({}) cannot stream (no mmap streaming I/O)",
                caps.card, caps.driver
            )));
        }
        let want = fourcc(format.pixel_format);
        let asked = v4l::Format::new(format.width, format.height, want);
        let got = Capture::set_format(&device, &asked)
            .map_err(|e| err(&e, "cannot set the pixel format"))?;
        if got.width != format.width || got.height != format.height || got.fourcc != want {
            return Err(refuse(format!(
                "the device cannot capture {}x{} {}: it offers {}x{} {} instead (`rigtrack devices` lists its modes)",
                format.width,
                format.height,
                format.pixel_format.name(),
                got.width,
                got.height,
                got.fourcc
            )));
        }
        if (got.size as usize) < format.frame_bytes()
            || got.stride as usize != format.frame_bytes() / format.height as usize
        {
            return Err(refuse(format!(
                "the device's frames are padded ({} bytes per line, {} per frame); rigtrack needs packed {}x{} {} lines",
                got.stride,
                got.size,
                format.width,
                format.height,
                format.pixel_format.name()
            )));
        }
        let millihertz = (fps * 1000.0).round().clamp(1.0, u32::MAX as f64) as u32;
        let params = Capture::set_params(
            &device,
            &v4l::video::capture::Parameters::new(Fraction::new(1000, millihertz)),
        )
        .map_err(|e| err(&e, "cannot set the frame rate"))?;
        let interval = params.interval;
        let actual = if interval.numerator > 0 {
            f64::from(interval.denominator) / f64::from(interval.numerator)
        } else {
            0.0
        };
        if (actual - fps).abs() > 0.01 * fps {
            return Err(refuse(format!(
                "the device cannot run at {fps} fps at {}x{} {}: it gives {actual:.2} fps (`rigtrack devices` lists its rates)",
                format.width,
                format.height,
                format.pixel_format.name()
            )));
        }
        let stream = Stream::with_buffers(&device, Type::VideoCapture, V4L2_BUFFERS)
            .map_err(|e| err(&e, "cannot map its streaming buffers"))?;
        // No timeout inside the stream: its `next()` re-queues the buffer it returned last
        // before it waits, so after a timed-out wait the next call would queue that buffer a
        // second time (EINVAL, and the camera would be lost). `next_frame` waits itself first.
        Ok(V4l2Camera {
            id: id.to_string(),
            path: path.to_path_buf(),
            format,
            stream: ManuallyDrop::new(stream),
            device: ManuallyDrop::new(device),
            last_raw_sequence: None,
            sequence_wraps: 0,
            warned_clock: false,
            started: false,
            timeout_ms: timeout.as_millis().clamp(1, i32::MAX as u128) as i32,
        })
    }

    /// The device node.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn extend_sequence(&mut self, raw: u32) -> u64 {
        if let Some(last) = self.last_raw_sequence {
            // A big step backwards is a wrap of the 32-bit counter.
            if raw < last && last - raw > u32::MAX / 2 {
                self.sequence_wraps += 1;
            }
        }
        self.last_raw_sequence = Some(raw);
        (self.sequence_wraps << 32) | u64::from(raw)
    }
}

impl Drop for V4l2Camera {
    fn drop(&mut self) {
        let stopped = self.stream.stop();
        let (id, path) = (&self.id, &self.path);
        let stream = &mut self.stream;
        let device = &mut self.device;
        // The crate's drops can panic (a failed close is unwrapped): contained here, so
        // releasing a camera never takes the process down.
        let released = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            match &stopped {
                // SAFETY: the stream is dropped exactly once, here, and never used again; its
                // own Drop stops it again, which succeeds (or fails with ENODEV, which it
                // ignores) after a successful or ENODEV stop.
                Ok(()) => unsafe { ManuallyDrop::drop(stream) },
                Err(e) if e.raw_os_error() == Some(ENODEV) => unsafe {
                    // SAFETY: as above.
                    ManuallyDrop::drop(stream)
                },
                // Its Drop would stop again and panic on the error: leave the buffers mapped
                // (the camera is being shut down anyway) rather than panic.
                Err(_) => {}
            }
            // SAFETY: the device is dropped exactly once, here, and never used again.
            unsafe { ManuallyDrop::drop(device) }
        }));
        if let Err(e) = &stopped {
            tracing::warn!(
                "camera {id}: {} could not be stopped cleanly ({e})",
                path.display()
            );
        }
        if released.is_err() {
            tracing::warn!("camera {id}: {} was not released cleanly", path.display());
        }
    }
}

impl FrameSource for V4l2Camera {
    fn camera_id(&self) -> &str {
        &self.id
    }

    fn start(&mut self) -> Result<(), CaptureError> {
        if self.started {
            return Ok(());
        }
        // The v4l stream's first `next()` would queue every buffer and turn streaming on, and
        // each later one re-queues the buffer it returned before (buffer 0 at first). Queueing
        // buffers 1.. here and turning streaming on lets the rig's cameras start together; the
        // first `next()` then queues buffer 0 itself.
        for index in 1..V4L2_BUFFERS as usize {
            if let Err(e) = CaptureStream::queue(&mut *self.stream, index) {
                // The driver granted fewer buffers than asked for: fine, the rest are queued.
                if e.raw_os_error() == Some(EINVAL) && index > 1 {
                    break;
                }
                return Err(device_error(
                    &self.id,
                    &self.path,
                    &e,
                    "cannot queue its buffers",
                ));
            }
        }
        self.stream
            .start()
            .map_err(|e| device_error(&self.id, &self.path, &e, "cannot start streaming"))?;
        self.started = true;
        Ok(())
    }

    fn format(&self) -> FrameFormat {
        self.format
    }

    fn next_frame(&mut self, buf: &mut [u8]) -> Result<FrameMeta, CaptureError> {
        let needed = self.format.check_buffer(&self.id, buf)?;
        // Wait for a filled buffer before touching the stream: a timeout then leaves the
        // buffers exactly as they were, and `next()` below never blocks.
        match self.stream.handle().poll(POLLIN, self.timeout_ms) {
            Ok(0) => {
                return Err(CaptureError::Timeout {
                    camera: self.id.clone(),
                })
            }
            Ok(_) => {}
            // A signal woke the wait: as a timeout, the caller simply asks again.
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {
                return Err(CaptureError::Timeout {
                    camera: self.id.clone(),
                })
            }
            Err(e) => return Err(device_error(&self.id, &self.path, &e, "streaming failed")),
        }
        let (bytes, meta) = match self.stream.next() {
            Ok(x) => x,
            Err(e) => return Err(device_error(&self.id, &self.path, &e, "streaming failed")),
        };
        let used = (meta.bytesused as usize).min(bytes.len()).min(needed);
        buf[..used].copy_from_slice(&bytes[..used]);
        let flags = meta.flags;
        let timestamp_us = (meta.timestamp.sec.max(0) as u64) * 1_000_000
            + meta.timestamp.usec.clamp(0, 999_999) as u64;
        let raw_sequence = meta.sequence;
        let monotonic = flags & BufferFlags::TIMESTAMP_MASK == BufferFlags::TIMESTAMP_MONOTONIC;
        if !monotonic && !self.warned_clock {
            self.warned_clock = true;
            tracing::warn!(
                "camera {}: {} does not stamp frames with the monotonic clock; frame sets are grouped by its own timestamps",
                self.id,
                self.path.display()
            );
        }
        let sequence = self.extend_sequence(raw_sequence);
        Ok(FrameMeta {
            sequence,
            timestamp_us,
            bytes_used: used,
            error_flag: flags.contains(BufferFlags::ERROR),
            monotonic_clock: monotonic,
        })
    }
}

/// One capture mode of a device.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceMode {
    /// FourCC of the pixel format.
    pub fourcc: String,
    /// The format's description from the driver.
    pub description: String,
    /// Frame sizes, pixels, each with its frame rates (frames per second; empty when the
    /// driver gives a range, described in `rates_note`).
    pub sizes: Vec<(u32, u32, Vec<f64>)>,
}

/// A V4L2 device node as `rigtrack devices` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceInfo {
    /// The node, e.g. /dev/video0.
    pub path: PathBuf,
    /// The card name from the driver.
    pub card: String,
    /// The driver name.
    pub driver: String,
    /// The bus (USB port, platform).
    pub bus: String,
    /// Can capture video.
    pub capture: bool,
    /// Can output video (e.g. vivid's loopback output).
    pub output: bool,
    /// Capture modes (empty for output-only nodes).
    pub modes: Vec<DeviceMode>,
    /// Why the node could not be queried, if it could not.
    pub error: Option<String>,
}

/// Every V4L2 node of the machine (from /sys/class/video4linux), with its formats, sizes and
/// rates. A node that cannot be opened is listed with the reason.
pub fn list_devices() -> Vec<DeviceInfo> {
    let mut nodes: Vec<PathBuf> = v4l::context::enum_devices()
        .iter()
        .map(|n| n.path().to_path_buf())
        .collect();
    nodes.sort();
    nodes.iter().map(|p| describe_device(p)).collect()
}

/// The capabilities and capture modes of the node at `path`.
pub fn describe_device(path: &Path) -> DeviceInfo {
    let mut info = DeviceInfo {
        path: path.to_path_buf(),
        card: String::new(),
        driver: String::new(),
        bus: String::new(),
        capture: false,
        output: false,
        modes: Vec::new(),
        error: None,
    };
    let device = match Device::with_path(path) {
        Ok(d) => d,
        Err(e) => {
            info.error = Some(device_error("-", path, &e, "cannot open").to_string());
            return info;
        }
    };
    match super::v4l2_query::query_caps(&device) {
        Ok(c) => {
            let flags = CapFlags::from(c.flags);
            info.card = c.card;
            info.driver = c.driver;
            info.bus = c.bus;
            info.capture = flags.contains(CapFlags::VIDEO_CAPTURE);
            info.output = flags.contains(CapFlags::VIDEO_OUTPUT);
        }
        Err(e) => {
            info.error = Some(format!("cannot query its capabilities: {e}"));
            return info;
        }
    }
    if !info.capture {
        return info;
    }
    let formats = match super::v4l2_query::capture_formats(&device) {
        Ok(f) => f,
        Err(e) => {
            info.error = Some(format!("cannot list its formats: {e}"));
            return info;
        }
    };
    for (fourcc, description) in formats {
        let mut mode = DeviceMode {
            fourcc: fourcc.str().unwrap_or("????").to_string(),
            description,
            sizes: Vec::new(),
        };
        for size in Capture::enum_framesizes(&device, fourcc).unwrap_or_default() {
            for d in size.size.to_discrete() {
                let rates = Capture::enum_frameintervals(&device, fourcc, d.width, d.height)
                    .unwrap_or_default()
                    .into_iter()
                    .filter_map(|i| match i.interval {
                        v4l::frameinterval::FrameIntervalEnum::Discrete(fr) if fr.numerator > 0 => {
                            Some(f64::from(fr.denominator) / f64::from(fr.numerator))
                        }
                        _ => None,
                    })
                    .collect();
                mode.sizes.push((d.width, d.height, rates));
            }
        }
        info.modes.push(mode);
    }
    info
}

/// `rigtrack devices` output for `devices`.
pub fn devices_text(devices: &[DeviceInfo]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    if devices.is_empty() {
        s += "no V4L2 devices (/sys/class/video4linux is empty): plug a camera in, or load a driver such as vivid\n";
        return s;
    }
    for d in devices {
        let kind = match (d.capture, d.output) {
            (true, true) => "capture+output",
            (true, false) => "capture",
            (false, true) => "output",
            (false, false) => "other",
        };
        let _ = writeln!(
            s,
            "{}: {} [{}] driver {} bus {}",
            d.path.display(),
            if d.card.is_empty() { "?" } else { &d.card },
            kind,
            if d.driver.is_empty() { "?" } else { &d.driver },
            if d.bus.is_empty() { "?" } else { &d.bus }
        );
        if let Some(e) = &d.error {
            let _ = writeln!(s, "    {e}");
        }
        for m in &d.modes {
            let _ = writeln!(s, "    {} ({})", m.fourcc, m.description);
            for (w, h, rates) in &m.sizes {
                let rates: Vec<String> = rates.iter().map(|r| format!("{r:.2}")).collect();
                let _ = writeln!(
                    s,
                    "        {w}x{h} @ {} fps",
                    if rates.is_empty() {
                        "any".to_string()
                    } else {
                        rates.join(", ")
                    }
                );
            }
        }
    }
    s
}
