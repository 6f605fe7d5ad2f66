//! `rigtrack eval`: the tracker on a simulated rig against its ground truth.

use super::common::{choose_motion, report, MotionArgs, RigArg, SubjectArgs};
use rigtrack::Error;
use std::path::PathBuf;
use std::process::ExitCode;

/// `eval`'s options.
#[derive(clap::Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Frame sets to evaluate (default: the whole motion), at the rig's camera rate.
    #[arg(long)]
    pub frames: Option<u64>,
    /// First frame set of the motion to evaluate, at the rig's camera rate.
    #[arg(long, default_value_t = 0)]
    pub start: u64,
    /// Sensor noise, grey levels (default: the rig's `sim.noise_sigma`).
    #[arg(long)]
    pub noise: Option<f64>,
    /// Shape difference of the rendered subject: segment lengths by +-FRAC and radii by
    /// +-3*FRAC (default: the rig's `sim` perturbations).
    #[arg(long)]
    pub perturb: Option<f64>,
    /// Frame drops, comma separated, frame sets counted from the first evaluated one:
    /// all:60-70, cam1:10-20, random:0.1.
    #[arg(long)]
    pub drop: Option<String>,
    /// Seed of the simulation (default: the rig's `sim.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print the metrics as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write metrics.json, frames.csv, knees.png and overlay images into DIR.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Refine each mask by the level set pulled towards the predicted pose.
    #[arg(long)]
    pub refine_masks: bool,
    /// Initialise in the frame set that needs it, as `run --replay-speed max` does (default:
    /// spread over several frame sets, a bounded share of the work each, as in real time).
    #[arg(long)]
    pub init_at_once: bool,
    /// Start the track from the true pose instead of initialising (a diagnostic): the error it
    /// settles at is the fit's own, the tracker's body shapes against the subject's.
    #[arg(long)]
    pub start_from_truth: bool,
    /// The motion-database prior: on (default) or off (constant-velocity prediction).
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub prior: String,
    /// The prior's database, comma separated BVH files (default: the rig's
    /// `prior.motions`); the built-in gait is always added. Must not hold the evaluated
    /// motion.
    #[arg(long, value_delimiter = ',')]
    pub prior_motions: Option<Vec<PathBuf>>,
    /// Give each frame set the rig's time budget (`tracker.budget_ms`) as `rigtrack run`
    /// does; the accuracy then depends on this machine's speed.
    #[arg(long)]
    pub budget: bool,
    #[command(flatten)]
    pub subject: SubjectArgs,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Parses the options (a bad `--drop` is a usage error, exit 2) and runs the evaluation.
pub fn eval(args: &EvalArgs) -> ExitCode {
    let drops = match args
        .drop
        .as_deref()
        .map(rig_config::faults::parse_drop_list)
    {
        Some(Err(e)) => {
            eprintln!("error: --drop: {e}");
            return ExitCode::from(2);
        }
        Some(Ok(d)) => d,
        None => Vec::new(),
    };
    let build = match args.subject.build() {
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
        Ok(b) => b,
    };
    let options = rigtrack::eval::EvalOptions {
        frames: args.frames,
        start: args.start,
        noise: args.noise,
        perturb: args.perturb,
        drops,
        seed: args.seed,
        report: args.report.clone(),
        refine_masks: args.refine_masks,
        init_at_once: args.init_at_once,
        start_from_truth: args.start_from_truth,
        progress: true,
        prior: args.prior == "on",
        prior_motions: args.prior_motions.clone(),
        motion_file: args.motion.motion.clone(),
        budget: args.budget,
        subject: args.subject.model(),
        build,
    };
    report(evaluate(args, &options))
}

fn evaluate(args: &EvalArgs, options: &rigtrack::eval::EvalOptions) -> Result<(), Error> {
    let rig = args.rig.load()?.rig;
    let motion = choose_motion(&rig, &args.motion)?;
    let rig = rigtrack::eval::eval_rig(&rig, options);
    let motion = rigtrack::eval::eval_motion(&rig, &motion, options)?;
    let run = rigtrack::eval::run_eval(&rig, &motion, options)?;
    let m = &run.metrics;
    if args.json {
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
        println!("{}", body_model_line(m));
    }
    if let Some(dir) = &options.report {
        eprintln!("report written to {}", dir.display());
    }
    Ok(())
}

/// The tracker's body dimensions at the end, against the rig file's (and the simulated
/// subject's where it has them), in one line.
fn body_model_line(m: &rigtrack::eval::EvalMetrics) -> String {
    let dims: Vec<String> = m
        .body_model
        .iter()
        .map(|d| {
            let truth = d.truth.map_or(String::new(), |t| format!(", true {t:.3}"));
            let pinned = if d.pinned { ", pinned" } else { "" };
            format!(
                "{} {:.3} m (rig {:.3}{truth}{pinned})",
                d.name, d.estimate, d.start
            )
        })
        .collect();
    format!("body model ({}): {}", m.calibration, dims.join("; "))
}
