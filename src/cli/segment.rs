//! `rigtrack segment`: every camera's masks as PNG, scored against ground truth.

use super::common::{open_sources, MotionArgs, RigArg};
use rigtrack::segment::run::{BackgroundFiles, MaskFiles, Refine};
use rigtrack::Error;
use std::path::PathBuf;

/// `segment`'s options.
#[derive(clap::Args)]
pub struct SegmentArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Output directory (DIR/CAMERA/SEQUENCE.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames to segment per camera after the background is learned.
    #[arg(long, default_value_t = 120)]
    pub frames: u64,
    /// Level-set refinement's shape prior: off, true (the true pose of a simulated
    /// source) or perturbed (the true pose moved 5 cm and turned 10 degrees).
    #[arg(long, default_value = "off", value_parser = ["off", "true", "perturbed"])]
    pub refine: String,
    /// Save each camera's learned background as DIR/CAMERA.rtbg.
    #[arg(long)]
    pub save_background: Option<PathBuf>,
    /// Load each camera's background from DIR/CAMERA.rtbg instead of learning it.
    #[arg(long)]
    pub load_background: Option<PathBuf>,
    /// Also write DIR/CAMERA/SEQUENCE-overlay.png: the frame with the mask on it (missed
    /// subject pixels red and false positives blue when the source has ground truth, the
    /// mask's outline green otherwise).
    #[arg(long)]
    pub overlay: bool,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Segments, writes the masks and prints the scores.
pub fn segment(args: &SegmentArgs) -> Result<(), Error> {
    let refine = match args.refine.as_str() {
        "true" => Refine::TruePose,
        "perturbed" => Refine::PerturbedPose {
            metres: 0.05,
            degrees: 10.0,
        },
        _ => Refine::Off,
    };
    let files = BackgroundFiles {
        load: args.load_background.as_deref(),
        save: args.save_background.as_deref(),
    };
    let masks = MaskFiles {
        dir: Some(&args.out),
        overlays: args.overlay,
    };
    let rig = args.rig.load()?.rig;
    let mut sources = open_sources(&rig, &args.motion)?;
    let results = rigtrack::segment::run::segment_rig(
        &rig,
        &mut sources,
        masks,
        args.frames,
        refine,
        &files,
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
    let what = if masks.overlays {
        "masks and overlays (SEQUENCE-overlay.png)"
    } else {
        "masks"
    };
    println!("{what} written under {}", args.out.display());
    Ok(())
}
