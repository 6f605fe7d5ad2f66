//! The commands of the `rigtrack` binary, one module each. `main.rs` only parses and
//! dispatches; options several commands share are one `clap::Args` struct each, in
//! [`common`].

pub mod capture_check;
pub mod check_rig;
pub mod common;
pub mod describe;
pub mod eval;
pub mod eval_suite;
pub mod import_calibration;
pub mod make_human_asset;
pub mod preview;
pub mod project;
pub mod record;
pub mod run;
pub mod segment;
pub mod stream;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// rigtrack: real-time markerless motion capture for lab camera rigs.
#[derive(Parser)]
#[command(version, about)]
pub struct Cli {
    /// The command; none runs the embedded default.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Every command.
#[derive(Subcommand)]
pub enum Command {
    /// Run the tracker in real time: capture (or simulate, or replay) every camera, track each
    /// frame set, and stream the poses. With no command at all, runs this on the embedded
    /// default rig (four simulated cameras and a walking subject).
    Run(run::RunArgs),
    /// Capture from every camera through the synchronizer without tracking, and report drops
    /// (sequence gaps), whether sequence numbers rise and timestamps are monotonic, how far
    /// apart the frames of a set were taken, and each camera's delivery delay.
    CaptureCheck(capture_check::CaptureCheckArgs),
    /// List the machine's V4L2 devices with their formats, frame sizes and rates (what a rig
    /// file's cameras can ask for).
    Devices,
    /// Validate rig files: prints `ok: FILE (N cameras)` or every problem with file:line:column.
    /// Exit status 0 when all are valid, 1 when any is not.
    CheckRig(check_rig::CheckRigArgs),
    /// Summarise a rig: cameras, coverage of the capture volume, the body model.
    Describe(common::RigArg),
    /// Write a rig file from calibration files a lab already has (anipose, FreeMoCap,
    /// Pose2Sim, OpenCV FileStorage, EasyMocap, Qualisys, COLMAP), printing each camera's
    /// centre and image size.
    ImportCalibration(import_calibration::ImportCalibrationArgs),
    /// Print, per camera, the pixel each world point (metres) projects to, or that it is
    /// behind the camera or outside the image: the check a lab does with a known point.
    Project(project::ProjectArgs),
    /// Record a simulated rig: every camera's frames as PNG with an index of sequence numbers
    /// and timestamps, the ground truth (poses, exact masks), and DIR/rig.toml to replay it.
    Record(record::RecordArgs),
    /// Stream a motion's poses over an output at the camera rate, flagged PREDICTED (they are
    /// not measurements): for bringing up a downstream controller before the tracker runs.
    Stream(stream::StreamArgs),
    /// Segment every camera: learn the background from the first frames, write each view's
    /// mask as PNG, and print the F1 per camera when the source has ground truth.
    Segment(segment::SegmentArgs),
    /// Evaluate the tracker: run the simulated rig on a motion, track it from the first frame
    /// set with automatic initialisation, and compare with the ground truth.
    Eval(eval::EvalArgs),
    /// Evaluate over clips x seeds x rigs (default: the shared clips, seeds 1-10, sim-4cam and
    /// sim-8cam): one line per run on stderr, a summary table on stdout, CSV with --csv.
    EvalSuite(eval_suite::EvalSuiteArgs),
    /// Write one frame of every simulated camera as a PNG, to see what the tracker sees.
    Preview(preview::PreviewArgs),
    /// Write the compact body asset embedded in the binary (assets/makehuman-body.bin) from
    /// the MakeHuman files (../shared/data/human): for maintainers.
    MakeHumanAsset(make_human_asset::MakeHumanAssetArgs),
}

/// Runs the command line's command.
pub fn dispatch(cli: Cli) -> ExitCode {
    match cli.command {
        Some(Command::Run(args)) => common::report(run::run(&args, false)),
        Some(Command::CaptureCheck(args)) => common::report(capture_check::capture_check(&args)),
        Some(Command::Devices) => {
            print!(
                "{}",
                rigtrack::capture::v4l2::devices_text(&rigtrack::capture::v4l2::list_devices())
            );
            ExitCode::SUCCESS
        }
        Some(Command::CheckRig(args)) => check_rig::check_rigs(&args),
        Some(Command::Describe(args)) => describe::describe(&args),
        Some(Command::Project(args)) => project::project(&args),
        Some(Command::ImportCalibration(args)) => import_calibration::import_calibration(&args),
        Some(Command::Record(args)) => common::report(record::record(&args)),
        Some(Command::Preview(args)) => common::report(preview::preview(&args)),
        Some(Command::Segment(args)) => common::report(segment::segment(&args)),
        Some(Command::Stream(args)) => common::report(stream::stream(&args)),
        Some(Command::Eval(args)) => eval::eval(&args),
        Some(Command::EvalSuite(args)) => eval_suite::eval_suite(&args),
        Some(Command::MakeHumanAsset(args)) => {
            common::report(make_human_asset::make_human_asset(&args))
        }
        None => {
            eprintln!(
                "rigtrack {}: no command given, so running the embedded default: four simulated cameras (sim-4cam) watching a generated walking subject, tracked in real time. Ctrl-C stops; `rigtrack --help` lists the commands.",
                env!("CARGO_PKG_VERSION")
            );
            common::report(run::run(&run::RunArgs::default_run(), true))
        }
    }
}
