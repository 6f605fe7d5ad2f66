//! `rigtrack eval-suite`: `rigtrack eval` over clips × seeds × rigs, a summary table and CSV.

use super::common::{report, SubjectArgs};
use rigtrack::eval::suite::{run_suite, summary_table, SuiteClip, CSV_HEADER, DEFAULT_CLIPS};
use rigtrack::Error;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// `eval-suite`'s options.
#[derive(clap::Args)]
pub struct EvalSuiteArgs {
    /// Rig files (default: the embedded sim-4cam and sim-8cam).
    #[arg(long = "rig")]
    pub rigs: Vec<PathBuf>,
    /// Clips as NAME.bvh[xLOOPS][:FRAMES] in --clips-dir (default: walk.bvhx3 jog.bvhx2
    /// run.bvh cartwheel.bvh long_walk1.bvh:1200).
    #[arg(long = "clip")]
    pub clips: Vec<String>,
    /// Where the clips are (default: $RIGTRACK_MOTIONS, else ../shared/data/motions).
    #[arg(long)]
    pub clips_dir: Option<PathBuf>,
    /// Seeds, as FIRST-LAST or a comma-separated list.
    #[arg(long, default_value = "1-10")]
    pub seeds: String,
    /// Sensor noise, grey levels (default: each rig's `sim.noise_sigma`).
    #[arg(long)]
    pub noise: Option<f64>,
    /// The motion-database prior: on (default) or off.
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub prior: String,
    #[command(flatten)]
    pub subject: SubjectArgs,
    /// Also write one CSV row per run to FILE.
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

fn parse_seeds(text: &str) -> Result<Vec<u64>, Error> {
    let bad = || {
        Error::Unsupported(format!(
            "--seeds: expected FIRST-LAST (e.g. 1-10) or a list (e.g. 1,4,7), got {text:?}"
        ))
    };
    if let Some((a, b)) = text.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b || b - a > 1000 {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    text.split(',')
        .map(|s| s.trim().parse().map_err(|_| bad()))
        .collect()
}

/// Runs the suite, streaming progress to stderr, the table to stdout.
pub fn eval_suite(args: &EvalSuiteArgs) -> ExitCode {
    report(suite(args))
}

fn suite(args: &EvalSuiteArgs) -> Result<(), Error> {
    let seeds = parse_seeds(&args.seeds)?;
    let dir = args.clips_dir.clone().unwrap_or_else(|| {
        std::env::var_os("RIGTRACK_MOTIONS")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("../shared/data/motions"))
    });
    let specs: Vec<String> = if args.clips.is_empty() {
        DEFAULT_CLIPS.iter().map(|s| s.to_string()).collect()
    } else {
        args.clips.clone()
    };
    let clips = specs
        .iter()
        .map(|s| SuiteClip::parse(s, &dir).map_err(|m| Error::Unsupported(format!("--clip {m}"))))
        .collect::<Result<Vec<_>, _>>()?;
    for c in &clips {
        if !c.file.exists() {
            return Err(Error::Unsupported(format!(
                "{}: no such clip; --clips-dir (or RIGTRACK_MOTIONS) names the directory of the motion clips",
                c.file.display()
            )));
        }
    }
    let mut rigs = Vec::new();
    if args.rigs.is_empty() {
        rigs.push(rig_config::default_rig()?);
        rigs.push(rig_config::parse_rig(
            rig_config::SIM_8CAM_TOML,
            "<embedded sim-8cam.toml>",
            std::path::Path::new("."),
        )?);
    } else {
        for path in &args.rigs {
            rigs.push(rig_config::load_rig(path)?);
        }
    }
    for rig in &mut rigs {
        args.subject.apply(rig)?;
    }
    let base = rigtrack::eval::EvalOptions {
        noise: args.noise,
        prior: args.prior == "on",
        ..Default::default()
    };
    let mut csv = match &args.csv {
        Some(path) => {
            let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
            writeln!(f, "{CSV_HEADER}").map_err(|e| Error::io(path, e))?;
            Some((f, path.clone()))
        }
        None => None,
    };
    let total = rigs.len() * clips.len() * seeds.len();
    let mut n = 0;
    let mut write_error = None;
    let rows = run_suite(&rigs, &clips, &seeds, &base, |row| {
        n += 1;
        let m = &row.metrics;
        eprintln!(
            "[{n}/{total}] {} {} seed {}: pck50 {:.3}, MPJPE {:.1} mm, knee {:.2} deg, worst miss run {}, init {} sets",
            row.rig, row.clip, row.seed, m.pck50, m.mpjpe_mm, m.knee_mae_deg, m.worst_miss_run, m.init_sets
        );
        if let Some((f, path)) = csv.as_mut() {
            if let Err(e) = writeln!(f, "{}", row.csv()) {
                write_error.get_or_insert(Error::io(path.clone(), e));
            }
        }
    })?;
    if let Some(e) = write_error {
        return Err(e);
    }
    print!("{}", summary_table(&rows));
    if let Some((_, path)) = &csv {
        eprintln!("CSV written to {}", path.display());
    }
    Ok(())
}
