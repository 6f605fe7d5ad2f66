//! The binary pose link over a serial port (`serial:PATH@BAUD`): COBS frames of
//! `firmware-host` messages, reconnecting with backoff when the port vanishes and comes back.

use super::sink::Sink;
use crate::Error;
use firmware_host::{encode_frame, Message, MAX_FRAME_LEN};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Backoff between reconnection attempts, microseconds.
const BACKOFF_MIN_US: u64 = 50_000;
const BACKOFF_MAX_US: u64 = 2_000_000;
/// Bytes per write call, so one write never blocks for long.
const WRITE_CHUNK: usize = 64;

/// The pose link on one serial device.
pub struct SerialLink {
    path: PathBuf,
    baud: u32,
    port: PortState,
}

enum PortState {
    Open(Box<dyn serialport::SerialPort>),
    /// Lost: reopened at `retry_at_us` at the earliest (the run's clock), then after twice
    /// `backoff_us`.
    Down {
        retry_at_us: u64,
        backoff_us: u64,
    },
    /// A write just failed: the next connect schedules the first retry.
    Lost,
}

impl SerialLink {
    /// Opens `path` (a udev symlink survives re-enumeration) at `baud`. A path that cannot be
    /// opened as a serial port now is an error: a run must not start writing nowhere.
    pub fn open(path: &Path, baud: u32) -> Result<Self, Error> {
        let port = open_port(path, baud).map_err(|e| {
            Error::Unsupported(format!(
                "output serial:{}@{baud}: cannot open it as a serial port ({e}); check that the path is the device (ls -l /dev/serial/by-id/) and that this user may open it (the dialout group)",
                path.display()
            ))
        })?;
        tracing::info!("pose link: {} open at {baud} baud", path.display());
        Ok(SerialLink {
            path: path.to_path_buf(),
            baud,
            port: PortState::Open(port),
        })
    }
}

fn open_port(path: &Path, baud: u32) -> serialport::Result<Box<dyn serialport::SerialPort>> {
    serialport::new(path.to_string_lossy(), baud)
        .timeout(Duration::from_millis(100))
        .open()
}

impl Sink for SerialLink {
    fn describe(&self) -> String {
        format!("{} at {} baud (pose link)", self.path.display(), self.baud)
    }

    fn connect(&mut self, now_us: u64) -> bool {
        let backoff_us = match &self.port {
            PortState::Open(_) => return true,
            PortState::Down { retry_at_us, .. } if now_us < *retry_at_us => return false,
            PortState::Down { backoff_us, .. } => *backoff_us,
            PortState::Lost => {
                self.port = PortState::Down {
                    retry_at_us: now_us + BACKOFF_MIN_US,
                    backoff_us: BACKOFF_MIN_US * 2,
                };
                return false;
            }
        };
        match open_port(&self.path, self.baud) {
            Ok(p) => {
                tracing::info!(
                    "pose link: {} open again at {} baud",
                    self.path.display(),
                    self.baud
                );
                self.port = PortState::Open(p);
                true
            }
            Err(_) => {
                self.port = PortState::Down {
                    retry_at_us: now_us + backoff_us,
                    backoff_us: (backoff_us * 2).min(BACKOFF_MAX_US),
                };
                false
            }
        }
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        let PortState::Open(port) = &mut self.port else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotConnected,
                "port not open",
            ));
        };
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(msg, &mut frame)
            .map_err(|_| std::io::Error::other("frame does not fit"))?;
        let result = frame[..n]
            .chunks(WRITE_CHUNK)
            .try_for_each(|chunk| port.write_all(chunk));
        if let Err(e) = &result {
            tracing::warn!(
                "pose link: {} lost ({e}); reconnecting with backoff",
                self.path.display()
            );
            self.port = PortState::Lost;
        }
        result
    }
}
