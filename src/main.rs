//! The `rigtrack` command line.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// rigtrack: real-time markerless motion capture for lab camera rigs.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the tracker in real time: capture (or simulate, or replay) every camera, track each
    /// frame set, and stream the poses. With no command at all, runs this on the embedded
    /// default rig (four simulated cameras and a walking subject).
    Run {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Stop after this many frame sets (default: until the sources end, or Ctrl-C).
        #[arg(long)]
        frames: Option<u64>,
        /// Where poses go: serial:PATH@BAUD, jsonl:PATH or stdout (default: the rig's output).
        #[arg(long)]
        output: Option<String>,
        /// Write the tracked motion as BVH to FILE at the end.
        #[arg(long)]
        record_bvh: Option<PathBuf>,
        /// Pace simulated and replayed cameras at FACTOR times real time, or `max` (as fast as
        /// the tracker goes, no frame skipped). V4L2 cameras keep their own rate.
        #[arg(long, default_value = "1")]
        replay_speed: String,
        /// Write the run summary as JSON to FILE.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// The motion-database prior: on (default) or off.
        #[arg(long, default_value = "on", value_parser = ["on", "off"])]
        prior: String,
        /// Write a CSV row per pose record to FILE: its seq, capture time, status and the
        /// CRC-32 of each camera's frame (which images a pose came from).
        #[arg(long)]
        frame_log: Option<PathBuf>,
        /// Load each camera's background from DIR/CAMERA.rtbg (`rigtrack segment
        /// --save-background DIR` writes them) instead of learning it from the first frames.
        #[arg(long)]
        load_background: Option<PathBuf>,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Capture from every camera through the synchronizer without tracking, and report drops
    /// (sequence gaps), whether sequence numbers rise and timestamps are monotonic, how far
    /// apart the frames of a set were taken, and each camera's delivery delay.
    CaptureCheck {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Frame sets to capture.
        #[arg(long, default_value_t = 100)]
        frames: u64,
        /// Print the report as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// List the machine's V4L2 devices with their formats, frame sizes and rates (what a rig
    /// file's cameras can ask for).
    Devices,
    /// Validate rig files: prints `ok: FILE (N cameras)` or every problem with file:line:column.
    /// Exit status 0 when all are valid, 1 when any is not.
    CheckRig {
        /// Rig files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Summarise a rig: cameras, coverage of the capture volume, the body model.
    Describe {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
    },
    /// Record a simulated rig: every camera's frames as PNG with an index of sequence numbers
    /// and timestamps, the ground truth (poses, exact masks), and DIR/rig.toml to replay it.
    Record {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Frame sets to record (default: the whole motion).
        #[arg(long)]
        frames: Option<u64>,
        /// Also write each camera's raw frames back to back to DIR/CAMERA/frames.raw (for
        /// `v4l2-ctl --stream-out-mmap --stream-from=FILE` into a V4L2 output device).
        #[arg(long)]
        raw: bool,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Stream a motion's poses over an output at the camera rate, flagged PREDICTED (they are
    /// not measurements): for bringing up a downstream controller before the tracker runs.
    Stream {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Where poses go: serial:PATH@BAUD, jsonl:PATH or stdout (default: the rig's output).
        #[arg(long)]
        output: Option<String>,
        /// Poses to send (default: the whole motion once).
        #[arg(long)]
        frames: Option<u64>,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Segment every camera: learn the background from the first frames, write each view's
    /// mask as PNG, and print the F1 per camera when the source has ground truth.
    Segment {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Output directory (DIR/CAMERA/SEQUENCE.png).
        #[arg(long)]
        out: PathBuf,
        /// Frames to segment per camera after the background is learned.
        #[arg(long, default_value_t = 120)]
        frames: u64,
        /// Level-set refinement's shape prior: off, true (the true pose of a simulated
        /// source) or perturbed (the true pose moved 5 cm and turned 10 degrees).
        #[arg(long, default_value = "off", value_parser = ["off", "true", "perturbed"])]
        refine: String,
        /// Save each camera's learned background as DIR/CAMERA.rtbg.
        #[arg(long)]
        save_background: Option<PathBuf>,
        /// Load each camera's background from DIR/CAMERA.rtbg instead of learning it.
        #[arg(long)]
        load_background: Option<PathBuf>,
        /// Also write DIR/CAMERA/SEQUENCE-overlay.png: the frame with the mask on it (missed
        /// subject pixels red and false positives blue when the source has ground truth, the
        /// mask's outline green otherwise).
        #[arg(long)]
        overlay: bool,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Evaluate the tracker: run the simulated rig on a motion, track it from the first frame
    /// set with automatic initialisation, and compare with the ground truth.
    Eval {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Frame sets to evaluate (default: the whole motion), at the rig's camera rate.
        #[arg(long)]
        frames: Option<u64>,
        /// First frame set of the motion to evaluate, at the rig's camera rate.
        #[arg(long, default_value_t = 0)]
        start: u64,
        /// Sensor noise, grey levels (default: the rig's `sim.noise_sigma`).
        #[arg(long)]
        noise: Option<f64>,
        /// Shape difference of the rendered subject: segment lengths by +-FRAC and radii by
        /// +-3*FRAC (default: the rig's `sim` perturbations).
        #[arg(long)]
        perturb: Option<f64>,
        /// Frame drops, comma separated, frame sets counted from the first evaluated one:
        /// all:60-70, cam1:10-20, random:0.1.
        #[arg(long)]
        drop: Option<String>,
        /// Seed of the simulation (default: the rig's `sim.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Print the metrics as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Write metrics.json, frames.csv, knees.png and overlay images into DIR.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Refine each mask by the level set pulled towards the predicted pose.
        #[arg(long)]
        refine_masks: bool,
        /// The motion-database prior: on (default) or off (constant-velocity prediction).
        #[arg(long, default_value = "on", value_parser = ["on", "off"])]
        prior: String,
        /// The prior's database, comma separated BVH files (default: the rig's
        /// `prior.motions`); the built-in gait is always added. Must not hold the evaluated
        /// motion.
        #[arg(long, value_delimiter = ',')]
        prior_motions: Option<Vec<PathBuf>>,
        /// Give each frame set the rig's time budget (`tracker.budget_ms`) as `rigtrack run`
        /// does; the accuracy then depends on this machine's speed.
        #[arg(long)]
        budget: bool,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Write one frame of every simulated camera as a PNG, to see what the tracker sees.
    Preview {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Output directory (one CAMERA_ID.png per camera).
        #[arg(long)]
        out: PathBuf,
        /// Frame to render, counted at the camera rate.
        #[arg(long, default_value_t = 0)]
        frame: u64,
        /// Scale of the written images (0.5 = half size).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        #[command(flatten)]
        motion: MotionArgs,
    },
}

/// Which motion a simulated rig performs.
#[derive(clap::Args)]
struct MotionArgs {
    /// BVH motion file (default: the built-in procedural walk).
    #[arg(long)]
    motion: Option<PathBuf>,
    /// Play a cyclic clip N times, each repetition continuing from the last.
    #[arg(long = "loop", default_value_t = 1)]
    loops: usize,
    /// Keep the BVH's own coordinates instead of centring it in the capture volume.
    #[arg(long)]
    keep_coordinates: bool,
    /// Seconds of procedural walk to generate.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
}

/// Restores the default action for SIGPIPE, which Rust's runtime ignores: output piped into
/// `head` then ends the process quietly, like any Unix tool, instead of `println!` panicking on
/// the broken pipe.
fn default_sigpipe() {
    use nix::sys::signal::{signal, SigHandler, Signal};
    // SAFETY: called first thing in main, before any other thread exists, and installs the
    // kernel's default action (no Rust handler runs in signal context), so nothing can race
    // with or observe a half-installed handler.
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
}

fn main() -> ExitCode {
    default_sigpipe();
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Run {
            rig,
            frames,
            output,
            record_bvh,
            replay_speed,
            summary,
            prior,
            frame_log,
            load_background,
            motion,
        }) => {
            let request = RunRequest {
                rig,
                frames,
                output,
                record_bvh,
                replay_speed,
                summary,
                prior: prior == "on",
                frame_log,
                load_background,
                default_run: false,
            };
            report(run(request, &motion))
        }
        Some(Command::CheckRig { files }) => check_rigs(&files),
        Some(Command::CaptureCheck {
            rig,
            frames,
            json,
            motion,
        }) => report(capture_check(rig, frames, json, &motion)),
        Some(Command::Devices) => {
            print!(
                "{}",
                rigtrack::capture::v4l2::devices_text(&rigtrack::capture::v4l2::list_devices())
            );
            ExitCode::SUCCESS
        }
        Some(Command::Describe { rig }) => describe(rig),
        Some(Command::Record {
            rig,
            out,
            frames,
            raw,
            motion,
        }) => report(record(
            rig,
            &out,
            rigtrack::record::RecordOptions {
                frames,
                progress: true,
                raw,
            },
            &motion,
        )),
        Some(Command::Preview {
            rig,
            out,
            frame,
            scale,
            motion,
        }) => report(preview(rig, &out, frame, scale, &motion)),
        Some(Command::Segment {
            rig,
            out,
            frames,
            refine,
            save_background,
            load_background,
            overlay,
            motion,
        }) => {
            let files = rigtrack::segment::run::BackgroundFiles {
                load: load_background.as_deref(),
                save: save_background.as_deref(),
            };
            let masks = rigtrack::segment::run::MaskFiles {
                dir: Some(&out),
                overlays: overlay,
            };
            report(segment(rig, masks, frames, &refine, &files, &motion))
        }
        Some(Command::Stream {
            rig,
            output,
            frames,
            motion,
        }) => report(stream(rig, output, frames, &motion)),
        Some(Command::Eval {
            rig,
            frames,
            start,
            noise,
            perturb,
            drop,
            seed,
            json,
            report: report_dir,
            refine_masks,
            prior,
            prior_motions,
            budget,
            motion,
        }) => {
            let drops = match drop.as_deref().map(rig_config::faults::parse_drop_list) {
                Some(Err(e)) => {
                    eprintln!("error: --drop: {e}");
                    return ExitCode::from(2);
                }
                Some(Ok(d)) => d,
                None => Vec::new(),
            };
            let options = rigtrack::eval::EvalOptions {
                frames,
                start,
                noise,
                perturb,
                drops,
                seed,
                report: report_dir,
                refine_masks,
                progress: true,
                prior: prior == "on",
                prior_motions,
                motion_file: motion.motion.clone(),
                budget,
            };
            report(eval(rig, &options, json, &motion))
        }
        None => {
            eprintln!(
                "rigtrack {}: no command given, so running the embedded default: four simulated cameras (sim-4cam) watching a generated walking subject, tracked in real time. Ctrl-C stops; `rigtrack --help` lists the commands.",
                env!("CARGO_PKG_VERSION")
            );
            let request = RunRequest {
                rig: None,
                frames: None,
                output: None,
                record_bvh: None,
                replay_speed: "1".into(),
                summary: None,
                prior: true,
                frame_log: None,
                load_background: None,
                default_run: true,
            };
            let motion = MotionArgs {
                motion: None,
                loops: 1,
                keep_coordinates: false,
                duration: 20.0,
            };
            report(run(request, &motion))
        }
    }
}

fn check_rigs(files: &[PathBuf]) -> ExitCode {
    let mut all_ok = true;
    for file in files {
        match rig_config::load_rig(file) {
            Ok(rig) => println!("ok: {} ({} cameras)", file.display(), rig.cameras.len()),
            Err(e) => {
                all_ok = false;
                eprintln!("{e}");
            }
        }
    }
    if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

fn describe(rig: Option<PathBuf>) -> ExitCode {
    let loaded = match &rig {
        Some(path) => rig_config::load_rig(path),
        None => rig_config::default_rig(),
    };
    let result = loaded
        .map_err(rigtrack::Error::from)
        .and_then(|r| rigtrack::summary::describe(&r));
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}

/// Prints an error and maps the outcome to an exit status.
fn report(result: Result<(), rigtrack::Error>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

/// The rig file's text, name and validated rig (the embedded default when `path` is None).
fn load_rig_text(
    path: Option<&PathBuf>,
) -> Result<(String, String, rig_config::Rig), rigtrack::Error> {
    match path {
        None => Ok((
            rig_config::DEFAULT_RIG_TOML.to_string(),
            rig_config::DEFAULT_RIG_NAME.to_string(),
            rig_config::default_rig()?,
        )),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| rigtrack::Error::io(p, e))?;
            let rig = rig_config::load_rig(p)?;
            Ok((text, p.display().to_string(), rig))
        }
    }
}

/// Opens every camera of `rig`; simulated cameras render the chosen motion.
fn open_sources(
    rig: &rig_config::Rig,
    args: &MotionArgs,
) -> Result<Vec<Box<dyn rigtrack::capture::FrameSource>>, rigtrack::Error> {
    let world = if rig
        .cameras
        .iter()
        .any(|c| c.source == rig_config::CameraSource::Sim)
    {
        let motion = choose_motion(rig, args)?;
        Some(std::sync::Arc::new(rigtrack::capture::sim::SimWorld::new(
            rig, &motion,
        )?))
    } else {
        None
    };
    rigtrack::capture::open_rig_sources(rig, world.as_ref())
}

fn choose_motion(
    rig: &rig_config::Rig,
    args: &MotionArgs,
) -> Result<rigtrack::motion::Motion, rigtrack::Error> {
    let choice = rigtrack::motion::select::MotionChoice {
        file: args.motion.as_deref(),
        loops: args.loops,
        keep_coordinates: args.keep_coordinates,
        duration: args.duration,
    };
    let (motion, placement) = rigtrack::motion::select::rig_motion(rig, &choice)?;
    if let Some(w) = placement.warning {
        eprintln!("warning: {w}");
    }
    Ok(motion)
}

fn eval(
    rig: Option<PathBuf>,
    options: &rigtrack::eval::EvalOptions,
    json: bool,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    let (_, _, rig) = load_rig_text(rig.as_ref())?;
    let motion = choose_motion(&rig, args)?;
    let rig = rigtrack::eval::eval_rig(&rig, options);
    let motion = rigtrack::eval::eval_motion(&rig, &motion, options)?;
    let run = rigtrack::eval::run_eval(&rig, &motion, options)?;
    let m = &run.metrics;
    if json {
        println!("{}", m.to_json());
    } else {
        println!(
            "{} frame sets: {} tracked ({} of them degraded), {} predicted, {} lost",
            m.frames, m.frames_tracked, m.frames_degraded, m.frames_predicted, m.frames_lost
        );
        println!(
            "knee error {:.2} deg (in drops: {}), elbow {:.2} deg, all joints {:.2} deg",
            m.knee_mae_deg,
            match (m.knee_mae_deg_drops, m.recovery_sets) {
                (Some(v), Some(k)) => format!("{v:.2} deg, recovered {k} frame sets after"),
                (Some(v), None) => format!("{v:.2} deg"),
                _ => "no drops".to_string(),
            },
            m.elbow_mae_deg,
            m.joint_mae_deg
        );
        println!(
            "joint positions {:.1} mm, root {:.1} mm; {:.1} frame sets/s; track {:.2} ms p50, {:.2} ms p99",
            m.mpjpe_mm, m.root_err_mm, m.fps, m.track_ms_p50, m.track_ms_p99
        );
    }
    if let Some(dir) = &options.report {
        eprintln!("report written to {}", dir.display());
    }
    Ok(())
}

fn record(
    rig: Option<PathBuf>,
    out: &std::path::Path,
    options: rigtrack::record::RecordOptions,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    let (text, name, rig) = load_rig_text(rig.as_ref())?;
    let motion = choose_motion(&rig, args)?;
    let summary = rigtrack::record::record(&rig, &text, &name, &motion, out, options)?;
    println!(
        "recorded {} frame sets from {} cameras into {} (frames written per camera: {:?}, missing: {:?})",
        summary.frame_sets,
        rig.cameras.len(),
        out.display(),
        summary.frames_written,
        summary.frames_missing
    );
    println!(
        "rig file that replays the recording: {}",
        summary.rig_file.display()
    );
    Ok(())
}

fn preview(
    rig: Option<PathBuf>,
    out: &std::path::Path,
    frame: u64,
    scale: f64,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    let (_, _, rig) = load_rig_text(rig.as_ref())?;
    if !(scale > 0.0 && scale <= 4.0) {
        return Err(rigtrack::Error::Unsupported(format!(
            "--scale must be within 0 ... 4 (got {scale})"
        )));
    }
    let motion = choose_motion(&rig, args)?;
    let world = std::sync::Arc::new(rigtrack::capture::sim::SimWorld::new(&rig, &motion)?);
    for path in rigtrack::preview::write_previews(&world, frame, scale, out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn stream(
    rig: Option<PathBuf>,
    output: Option<String>,
    frames: Option<u64>,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    let (_, _, rig) = load_rig_text(rig.as_ref())?;
    let sink = match output {
        None => rig.output.clone(),
        Some(spec) => {
            let sink = rig_config::parse_output_sink(&spec, std::path::Path::new("."))
                .map_err(|m| rigtrack::Error::Unsupported(format!("--output: {m}")))?;
            if let rig_config::OutputSink::Serial { baud, .. } = &sink {
                rig_config::check_link_budget(*baud, rig.max_fps())
                    .map_err(|m| rigtrack::Error::Unsupported(format!("--output: {m}")))?;
            }
            sink
        }
    };
    let motion = choose_motion(&rig, args)?;
    let summary = rigtrack::stream::stream_motion(&rig, &motion, &sink, frames)?;
    eprintln!(
        "streamed {} poses (status PREDICTED): {} written, {} dropped",
        summary.poses, summary.sent, summary.dropped
    );
    Ok(())
}

fn segment(
    rig: Option<PathBuf>,
    masks: rigtrack::segment::run::MaskFiles<'_>,
    frames: u64,
    refine: &str,
    files: &rigtrack::segment::run::BackgroundFiles<'_>,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    use rigtrack::segment::run::Refine;
    let refine = match refine {
        "true" => Refine::TruePose,
        "perturbed" => Refine::PerturbedPose {
            metres: 0.05,
            degrees: 10.0,
        },
        _ => Refine::Off,
    };
    let (_, _, rig) = load_rig_text(rig.as_ref())?;
    let mut sources = open_sources(&rig, args)?;
    let results = rigtrack::segment::run::segment_rig(
        &rig,
        &mut sources,
        masks,
        frames,
        refine,
        files,
        true,
    )?;
    let mut all = rigtrack::segment::MaskScore::default();
    let mut all_refined = rigtrack::segment::MaskScore::default();
    let (mut any, mut any_refined) = (false, false);
    for r in &results {
        match &r.score {
            Some(s) => {
                any = true;
                all.add(s);
                print!(
                    "{}: {} frames, fast mask F1 {:.4} (precision {:.4}, recall {:.4})",
                    r.id,
                    r.frames,
                    s.f1(),
                    s.precision(),
                    s.recall()
                );
                if let Some(rs) = &r.refined_score {
                    any_refined = true;
                    all_refined.add(rs);
                    print!(
                        ", refined F1 {:.4} (precision {:.4}, recall {:.4})",
                        rs.f1(),
                        rs.precision(),
                        rs.recall()
                    );
                }
                println!();
            }
            None => println!("{}: {} frames (no ground truth)", r.id, r.frames),
        }
    }
    if any {
        print!("all cameras: fast mask F1 {:.4}", all.f1());
        if any_refined {
            print!(", refined F1 {:.4}", all_refined.f1());
        }
        println!();
    }
    if refine != Refine::Off && !any_refined {
        eprintln!(
            "warning: --refine needs a simulated source's true pose; the masks are the fast masks"
        );
    }
    if let Some(dir) = masks.dir {
        let what = if masks.overlays {
            "masks and overlays (SEQUENCE-overlay.png)"
        } else {
            "masks"
        };
        println!("{what} written under {}", dir.display());
    }
    Ok(())
}

/// What `rigtrack run` was asked for.
struct RunRequest {
    rig: Option<PathBuf>,
    frames: Option<u64>,
    output: Option<String>,
    record_bvh: Option<PathBuf>,
    replay_speed: String,
    summary: Option<PathBuf>,
    prior: bool,
    frame_log: Option<PathBuf>,
    load_background: Option<PathBuf>,
    /// The no-argument run: poses go to a file when stdout is a terminal.
    default_run: bool,
}

/// The output to use: `--output`, else the rig's; a terminal on stdout gets the status line and
/// the poses go to ./rigtrack-poses.jsonl instead (60 JSON lines a second are not readable).
fn run_output(
    rig: &rig_config::Rig,
    spec: Option<&str>,
    default_run: bool,
) -> Result<rig_config::OutputSink, rigtrack::Error> {
    use std::io::IsTerminal;
    let sink = match spec {
        None => rig.output.clone(),
        Some(spec) => {
            let sink = rig_config::parse_output_sink(spec, std::path::Path::new("."))
                .map_err(|m| rigtrack::Error::Unsupported(format!("--output: {m}")))?;
            if let rig_config::OutputSink::Serial { baud, .. } = &sink {
                rig_config::check_link_budget(*baud, rig.max_fps())
                    .map_err(|m| rigtrack::Error::Unsupported(format!("--output: {m}")))?;
            }
            return Ok(sink);
        }
    };
    if default_run && sink == rig_config::OutputSink::Stdout && std::io::stdout().is_terminal() {
        let path = PathBuf::from("rigtrack-poses.jsonl");
        std::fs::File::create(&path).map_err(|e| rigtrack::Error::io(&path, e))?;
        return Ok(rig_config::OutputSink::JsonLines(path));
    }
    Ok(sink)
}

/// Ctrl-C or SIGTERM sets `stop` (the loop ends at the next frame set, flushes its output and
/// releases the devices); a second one ends the process at once.
fn stop_on_signals(
    stop: &std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Result<(), rigtrack::Error> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(signal, stop.clone()))
            .map_err(|e| rigtrack::Error::io("signal handler", e))?;
    }
    Ok(())
}

fn parse_pace(speed: &str) -> Result<rigtrack::pipeline::Pace, rigtrack::Error> {
    if speed == "max" {
        return Ok(rigtrack::pipeline::Pace::Max);
    }
    match speed.parse::<f64>() {
        Ok(f) if f > 0.0 && f <= 100.0 => Ok(rigtrack::pipeline::Pace::Timestamps(f)),
        _ => Err(rigtrack::Error::Unsupported(format!(
            "--replay-speed: expected a factor within 0 ... 100 or `max`, got `{speed}`"
        ))),
    }
}

fn run(request: RunRequest, args: &MotionArgs) -> Result<(), rigtrack::Error> {
    use std::io::IsTerminal;
    let pace = parse_pace(&request.replay_speed)?;
    let (_, _, rig) = load_rig_text(request.rig.as_ref())?;
    let output = run_output(&rig, request.output.as_deref(), request.default_run)?;
    let sources = open_sources(&rig, args)?;
    let mut options = rigtrack::pipeline::RunOptions::new(&rig);
    options.frames = request.frames;
    options.pace = pace;
    options.output = output;
    options.record_bvh = request.record_bvh.clone();
    options.prior = request.prior;
    options.frame_log = request.frame_log.clone();
    options.background_dir = request.load_background.clone();
    options.status_line = std::io::stderr().is_terminal();
    stop_on_signals(&options.stop)?;
    eprintln!(
        "rig {}: {} cameras at {} fps; poses -> {}",
        rig.name,
        rig.cameras.len(),
        rig.max_fps(),
        rigtrack::pipeline::run::describe(&options.output)
    );
    let summary = rigtrack::pipeline::run(&rig, sources, options)?;
    eprint!("{}", summary.to_text());
    if let Some(path) = &request.summary {
        std::fs::write(path, summary.to_json() + "\n").map_err(|e| rigtrack::Error::io(path, e))?;
        eprintln!("summary written to {}", path.display());
    }
    if let Some(path) = &request.record_bvh {
        eprintln!("tracked motion written to {}", path.display());
    }
    Ok(())
}

fn capture_check(
    rig: Option<PathBuf>,
    frames: u64,
    json: bool,
    args: &MotionArgs,
) -> Result<(), rigtrack::Error> {
    let (_, _, rig) = load_rig_text(rig.as_ref())?;
    let sources = open_sources(&rig, args)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    stop_on_signals(&stop)?;
    let report = rigtrack::pipeline::check::capture_check(&rig, sources, frames, stop)?;
    if json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
