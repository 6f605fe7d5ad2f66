//! `rigtrack import-calibration`: a rig file from the calibration files a lab already has.

use rigtrack::calib::{self, Format, RigTemplate, Unit};
use std::path::PathBuf;
use std::process::ExitCode;

/// The world's up axis in the source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Up {
    /// y up, as rigtrack's world: kept.
    Y,
    /// z up (Qualisys, Vicon): turned −90° about x into y up.
    Z,
}

/// `import-calibration`'s options.
#[derive(clap::Args)]
pub struct ImportCalibrationArgs {
    /// The calibration file(s): one anipose or Pose2Sim TOML, one OpenCV FileStorage file per
    /// camera, EasyMocap's intri.yml and extri.yml, a Qualisys .qca.txt, or COLMAP's cameras.txt
    /// and images.txt.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The files' format (auto: recognised from them).
    #[arg(long, value_enum, default_value = "auto")]
    pub format: Format,
    /// Where to write the rig file (default: stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A rig file whose settings (volume, subject, tracker, ...) the new rig keeps; its cameras
    /// are replaced.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// The unit of the files' translations (anipose's is the calibration board's, often mm).
    #[arg(long, value_enum, default_value = "m")]
    pub unit: Unit,
    /// The source world's up axis.
    #[arg(long, value_enum, default_value = "y")]
    pub up: Up,
}

/// Imports, prints each camera's centre and image size on stderr, writes the rig and checks
/// it; exit 1 when the files cannot be read or the rig written does not pass `check-rig`.
pub fn import_calibration(args: &ImportCalibrationArgs) -> ExitCode {
    match run(args) {
        Ok(valid) => {
            if valid {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(args: &ImportCalibrationArgs) -> Result<bool, String> {
    let mut cameras =
        calib::import(&args.files, args.format, args.unit).map_err(|e| e.to_string())?;
    if args.up == Up::Z {
        calib::write::turn_world(&mut cameras, calib::write::z_up_to_y_up());
    }
    let template_text = match &args.rig {
        Some(path) => {
            Some(std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?)
        }
        None => None,
    };
    let template = match &template_text {
        Some(t) => RigTemplate::File(t),
        None => RigTemplate::Defaults,
    };
    let source = args
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let unit = match args.unit {
        Unit::M => "m",
        Unit::Mm => "mm",
    };
    eprintln!(
        "{} cameras, translations read in {unit} (--unit chooses):",
        cameras.len()
    );
    for c in &cameras {
        let p = c.centre();
        eprintln!(
            "  {}: centre ({:.3}, {:.3}, {:.3}) m, {}x{} px, {} lens",
            c.name,
            p.x,
            p.y,
            p.z,
            c.size.0,
            c.size.1,
            c.distortion.model.name()
        );
    }
    let text = calib::rig_text(&cameras, &template, &source);
    let name = args
        .out
        .as_ref()
        .map_or_else(|| "<stdout>".to_string(), |p| p.display().to_string());
    match &args.out {
        Some(path) => {
            std::fs::write(path, &text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => print!("{text}"),
    }
    let base = args
        .out
        .as_ref()
        .and_then(|p| p.parent())
        .map_or_else(|| PathBuf::from("."), PathBuf::from);
    match rig_config::parse_rig(&text, &name, &base) {
        Ok(_) => {
            eprintln!("ok: {name} passes check-rig");
            Ok(true)
        }
        Err(e) => {
            eprintln!("the rig written does not pass check-rig; fix these by hand:\n{e}");
            Ok(false)
        }
    }
}
