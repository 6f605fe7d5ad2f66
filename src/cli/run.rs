//! `rigtrack run` (and the command-less default run): the real-time tracker.

use super::common::{open_sources, stop_on_signals, MotionArgs, OutputArgs, RigArg};
use rig_config::OutputSink;
use rigtrack::Error;
use std::io::IsTerminal;
use std::path::PathBuf;

/// `run`'s options.
#[derive(clap::Args, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Stop after this many frame sets (default: until the sources end, or Ctrl-C).
    #[arg(long)]
    pub frames: Option<u64>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Write the tracked motion as BVH to FILE at the end.
    #[arg(long)]
    pub record_bvh: Option<PathBuf>,
    /// Write the tracked joint centres and virtual markers (mm, y up) as C3D to FILE (*.c3d)
    /// at the end.
    #[arg(long)]
    pub record_c3d: Option<PathBuf>,
    /// Write the same as OpenSim's TRC text to FILE at the end.
    #[arg(long)]
    pub record_trc: Option<PathBuf>,
    /// Pace simulated and replayed cameras at FACTOR times real time, or `max` (as fast as
    /// the tracker goes, no frame skipped). V4L2 cameras keep their own rate.
    #[arg(long, default_value = "1")]
    pub replay_speed: String,
    /// Write the run summary as JSON to FILE.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// The motion-database prior: on (default) or off.
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub prior: String,
    /// Write a CSV row per pose record to FILE: its seq, capture time, status and the
    /// CRC-32 of each camera's frame (which images a pose came from).
    #[arg(long)]
    pub frame_log: Option<PathBuf>,
    /// Load each camera's background from DIR/CAMERA.rtbg (`rigtrack segment
    /// --save-background DIR` writes them) instead of learning it from the first frames.
    #[arg(long)]
    pub load_background: Option<PathBuf>,
    #[command(flatten)]
    pub motion: MotionArgs,
}

impl RunArgs {
    /// What the command-less run does: the embedded rig in real time, its outputs.
    pub fn default_run() -> Self {
        RunArgs {
            rig: RigArg::default(),
            frames: None,
            output: OutputArgs::default(),
            record_bvh: None,
            record_c3d: None,
            record_trc: None,
            replay_speed: "1".into(),
            summary: None,
            prior: "on".into(),
            frame_log: None,
            load_background: None,
            motion: MotionArgs::default(),
        }
    }
}

/// The outputs to use: `--output`, else the rig's. In the command-less run a terminal on
/// stdout gets the status line and the poses go to ./rigtrack-poses.jsonl instead (60 JSON
/// lines a second are not readable).
fn run_outputs(
    rig: &rig_config::Rig,
    args: &OutputArgs,
    default_run: bool,
) -> Result<Vec<OutputSink>, Error> {
    if let Some(asked) = args.sinks(rig)? {
        return Ok(asked);
    }
    let mut sinks = rig.outputs.clone();
    if default_run && std::io::stdout().is_terminal() {
        for sink in sinks.iter_mut().filter(|s| **s == OutputSink::Stdout) {
            let path = PathBuf::from("rigtrack-poses.jsonl");
            std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?;
            *sink = OutputSink::JsonLines(path);
        }
    }
    Ok(sinks)
}

fn parse_pace(speed: &str) -> Result<rigtrack::pipeline::Pace, Error> {
    if speed == "max" {
        return Ok(rigtrack::pipeline::Pace::Max);
    }
    match speed.parse::<f64>() {
        Ok(f) if f > 0.0 && f <= 100.0 => Ok(rigtrack::pipeline::Pace::Timestamps(f)),
        _ => Err(Error::Unsupported(format!(
            "--replay-speed: expected a factor within 0 ... 100 or `max`, got `{speed}`"
        ))),
    }
}

/// Runs the tracker until the sources end, the frames are done or a signal stops it; prints
/// the summary.
pub fn run(args: &RunArgs, default_run: bool) -> Result<(), Error> {
    let pace = parse_pace(&args.replay_speed)?;
    // Files written at the end are checked now: a long run must not end in a path error.
    for (path, ext) in [
        (&args.record_bvh, None),
        (&args.record_c3d, Some("c3d")),
        (&args.record_trc, None),
    ] {
        if let Some(path) = path {
            check_record_path(path, ext)?;
        }
    }
    let rig = args.rig.load()?.rig;
    let outputs = run_outputs(&rig, &args.output, default_run)?;
    let sources = open_sources(&rig, &args.motion)?;
    let mut options = rigtrack::pipeline::RunOptions::new(&rig);
    options.frames = args.frames;
    options.pace = pace;
    options.outputs = outputs;
    options.record_bvh = args.record_bvh.clone();
    options.record_c3d = args.record_c3d.clone();
    options.record_trc = args.record_trc.clone();
    options.prior = args.prior == "on";
    options.frame_log = args.frame_log.clone();
    options.background_dir = args.load_background.clone();
    options.status_line = std::io::stderr().is_terminal();
    stop_on_signals(&options.stop)?;
    eprintln!(
        "rig {}: {} cameras at {} fps; poses -> {}",
        rig.name,
        rig.cameras.len(),
        rig.max_fps(),
        rigtrack::output::describe_all(&options.outputs)
    );
    let summary = rigtrack::pipeline::run(&rig, sources, options)?;
    eprint!("{}", summary.to_text());
    if let Some(path) = &args.summary {
        std::fs::write(path, summary.to_json() + "\n").map_err(|e| Error::io(path, e))?;
        eprintln!("summary written to {}", path.display());
    }
    if let Some(path) = &args.record_bvh {
        eprintln!("tracked motion written to {}", path.display());
    }
    for path in [&args.record_c3d, &args.record_trc].into_iter().flatten() {
        eprintln!("joint centres and markers written to {}", path.display());
    }
    Ok(())
}

/// A file the run writes at the end: its directory must exist, and its name end in `.EXT` when
/// the format needs one.
fn check_record_path(path: &std::path::Path, ext: Option<&str>) -> Result<(), Error> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::Unsupported(format!(
            "{}: the directory {} does not exist; create it or record elsewhere",
            path.display(),
            dir.display()
        )));
    }
    if let Some(ext) = ext {
        let ok = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case(ext));
        if !ok {
            return Err(Error::Unsupported(format!(
                "{}: the file's name must end in .{ext}",
                path.display()
            )));
        }
    }
    Ok(())
}
