//! pose-listen: the controller's side of the pose link, on a host. Opens a serial port, decodes
//! every frame, prints each pose (or JSON lines), and reports sequence gaps, damaged frames and
//! the measured rate. Reopens the port if it goes away.

use clap::Parser;
use firmware_host::json::to_json_line;
use firmware_host::{Decoder, FrameError, Message, PoseStatus, PROTOCOL_VERSION};
use std::io::{ErrorKind, Read, Write};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Listen to a rigtrack pose link.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Serial device, for example /dev/ttyUSB0 or a pseudo-terminal.
    #[arg(long)]
    port: String,
    /// Baud rate.
    #[arg(long, default_value_t = 921_600)]
    baud: u32,
    /// Print JSON lines (one object per message) instead of text.
    #[arg(long)]
    json: bool,
    /// Stop after this many poses.
    #[arg(long)]
    count: Option<u64>,
    /// Give up after this many seconds without any byte (0: never).
    #[arg(long, default_value_t = 0.0)]
    idle_timeout: f64,
}

/// What the listener has seen.
#[derive(Default)]
struct Stats {
    poses: u64,
    gaps: u64,
    missing: u64,
    damaged: u64,
    last_seq: Option<u32>,
    /// Restarts seen: a Hello followed by a sequence that went back (a new run).
    restarts: u64,
    /// The layout of the sender's poses: its Hello's DoF count, once a Hello of this
    /// protocol version has arrived.
    dof_count: Option<u8>,
    /// A Hello arrived since the last pose (a sequence that goes back after it is a restart).
    hello_since_pose: bool,
    /// Poses ignored: after a Hello of another protocol version, or not of the Hello's layout.
    refused: u64,
    /// The sender speaks another protocol version (its Hello's): its poses are refused.
    foreign_version: Option<u16>,
    window_start: Option<Instant>,
    window_poses: u64,
    first: Option<Instant>,
}

fn status_name(s: PoseStatus) -> &'static str {
    match s {
        PoseStatus::Tracked => "TRACKED",
        PoseStatus::Predicted => "PREDICTED",
        PoseStatus::Degraded => "DEGRADED",
        PoseStatus::Lost => "LOST",
    }
}

/// Handles one decoded frame; an error means the output is gone (its reader closed it).
fn on_frame(
    r: Result<Message, FrameError>,
    args: &Args,
    stats: &mut Stats,
    out: &mut impl Write,
) -> std::io::Result<()> {
    let now = Instant::now();
    match r {
        Err(e) => {
            stats.damaged += 1;
            eprintln!("damaged frame: {e}");
        }
        Ok(m) => {
            if let Message::Hello(h) = &m {
                stats.hello_since_pose = true;
                if h.protocol_version == PROTOCOL_VERSION {
                    stats.dof_count = Some(h.dof_count);
                    stats.foreign_version = None;
                } else if stats.foreign_version != Some(h.protocol_version) {
                    // PROTOCOL.md: a receiver refuses a sender of another version.
                    eprintln!(
                        "refused: the sender speaks protocol version {} and this listener {PROTOCOL_VERSION}; its poses are ignored until a Hello of version {PROTOCOL_VERSION} (update pose-listen or the tracker)",
                        h.protocol_version
                    );
                    stats.foreign_version = Some(h.protocol_version);
                    stats.dof_count = None;
                }
            }
            if let Message::Pose(p) = &m {
                if stats.foreign_version.is_some() {
                    stats.refused += 1;
                    return Ok(());
                }
                if stats
                    .dof_count
                    .is_some_and(|n| usize::from(n) != p.dofs.len())
                {
                    stats.refused += 1;
                    eprintln!(
                        "refused: pose {} carries {} values, the Hello said {}; waiting for a Hello of its layout",
                        p.seq,
                        p.dofs.len(),
                        stats.dof_count.unwrap_or(0)
                    );
                    return Ok(());
                }
                stats.first.get_or_insert(now);
                if let Some(last) = stats.last_seq {
                    let expected = last.wrapping_add(1);
                    let ahead = p.seq.wrapping_sub(expected);
                    if p.seq == expected {
                        // In order.
                    } else if ahead < 1 << 31 {
                        stats.gaps += 1;
                        stats.missing += u64::from(ahead);
                        eprintln!("gap: {ahead} pose(s) missing before seq {}", p.seq);
                    } else {
                        // Behind the last: the sender began again (a new run sends its Hello
                        // first and counts from 0), not four billion poses lost.
                        stats.restarts += 1;
                        eprintln!(
                            "restart: the sequence went from {last} back to {}{}",
                            p.seq,
                            if stats.hello_since_pose {
                                " after a Hello (a new run)"
                            } else {
                                " without a Hello"
                            }
                        );
                    }
                }
                stats.hello_since_pose = false;
                stats.last_seq = Some(p.seq);
                stats.poses += 1;
                stats.window_poses += 1;
                let start = *stats.window_start.get_or_insert(now);
                if now.duration_since(start) >= Duration::from_secs(1) {
                    let rate = stats.window_poses as f64 / now.duration_since(start).as_secs_f64();
                    eprintln!("rate: {rate:.1} poses/s");
                    stats.window_start = Some(now);
                    stats.window_poses = 0;
                }
            }
            if args.json {
                return writeln!(out, "{}", to_json_line(&m));
            }
            return match &m {
                Message::Hello(h) => writeln!(
                    out,
                    "hello: protocol {} (this listener speaks {PROTOCOL_VERSION}), skeleton {}, {} DoF (names hash {:#010x}), {:.1} Hz",
                    h.protocol_version,
                    h.skeleton_id,
                    h.dof_count,
                    h.dof_names_hash,
                    h.nominal_rate_mhz as f64 / 1000.0
                ),
                Message::Pose(p) => writeln!(
                    out,
                    "pose {:>7} {:<9} views {} iter {} residual {:.2} px root ({:.3}, {:.3}, {:.3}) m latency {:.1} ms",
                    p.seq,
                    status_name(p.status),
                    p.views_used,
                    p.icp_iterations,
                    p.residual,
                    p.root_position[0],
                    p.root_position[1],
                    p.root_position[2],
                    p.emit_us.saturating_sub(p.capture_us) as f64 / 1000.0
                ),
                Message::Status(s) => writeln!(
                    out,
                    "status: up {:.1} s, queue drops {}, link drops {}, camera drops {:?}",
                    s.uptime_ms as f64 / 1000.0,
                    s.queue_drops,
                    s.link_drops,
                    s.camera_drops.as_slice()
                ),
            };
        }
    }
    Ok(())
}

fn open(args: &Args) -> Result<Box<dyn serialport::SerialPort>, serialport::Error> {
    serialport::new(&args.port, args.baud)
        .timeout(Duration::from_millis(200))
        .open()
}

fn main() -> ExitCode {
    let args = Args::parse();
    let mut port = match open(&args) {
        Ok(p) => Some(p),
        Err(e) => {
            eprintln!("error: cannot open {}: {e}", args.port);
            return ExitCode::from(1);
        }
    };
    let mut decoder = Decoder::new();
    let mut stats = Stats::default();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut buf = [0u8; 4096];
    let mut last_byte = Instant::now();
    'listen: loop {
        if args.count.is_some_and(|c| stats.poses >= c) {
            break;
        }
        if args.idle_timeout > 0.0 && last_byte.elapsed().as_secs_f64() > args.idle_timeout {
            eprintln!("no data for {:.1} s; stopping", args.idle_timeout);
            break;
        }
        let Some(p) = port.as_mut() else {
            std::thread::sleep(Duration::from_millis(250));
            if let Ok(p) = open(&args) {
                eprintln!("port {} is back", args.port);
                port = Some(p);
            }
            continue;
        };
        match p.read(&mut buf) {
            Ok(0) => {}
            Ok(n) => {
                last_byte = Instant::now();
                for &b in &buf[..n] {
                    if let Some(r) = decoder.feed(b) {
                        if let Err(e) = on_frame(r, &args, &mut stats, &mut out) {
                            eprintln!("output closed ({e}); stopping");
                            break 'listen;
                        }
                        if args.count.is_some_and(|c| stats.poses >= c) {
                            break;
                        }
                    }
                }
            }
            Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::Interrupted => {}
            Err(e) => {
                eprintln!(
                    "port {} went away ({e}); waiting for it to come back",
                    args.port
                );
                port = None;
            }
        }
    }
    let _ = out.flush();
    let secs = stats.first.map_or(0.0, |f| f.elapsed().as_secs_f64());
    eprintln!(
        "received {} poses in {:.2} s ({:.1} poses/s), {} gap(s) with {} pose(s) missing, {} damaged frame(s), {} restart(s), {} refused pose(s)",
        stats.poses,
        secs,
        if secs > 0.0 { stats.poses as f64 / secs } else { 0.0 },
        stats.gaps,
        stats.missing,
        stats.damaged,
        stats.restarts,
        stats.refused
    );
    ExitCode::SUCCESS
}
