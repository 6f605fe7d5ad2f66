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
    let rig = args.rig.load()?.rig;
    let outputs = run_outputs(&rig, &args.output, default_run)?;
    let sources = open_sources(&rig, &args.motion)?;
    let mut options = rigtrack::pipeline::RunOptions::new(&rig);
    options.frames = args.frames;
    options.pace = pace;
    options.outputs = outputs;
    options.record_bvh = args.record_bvh.clone();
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
    Ok(())
}
