//! `rigtrack make-human-asset`: writes the compact body asset that is embedded in the binary
//! (`assets/makehuman-body.bin`) from the MakeHuman files.

use rigtrack::human::makehuman;
use rigtrack::Error;
use std::path::PathBuf;

/// `make-human-asset`'s options.
#[derive(clap::Args)]
pub struct MakeHumanAssetArgs {
    /// The MakeHuman directory (base.obj, default.mhskel, default_weights.mhw, targets/);
    /// default `$RIGTRACK_HUMAN` or ../shared/data/human.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Where to write the asset.
    #[arg(long, default_value = "assets/makehuman-body.bin")]
    pub out: PathBuf,
}

/// Reads the MakeHuman files and writes the asset.
pub fn make_human_asset(args: &MakeHumanAssetArgs) -> Result<(), Error> {
    let dir = args.from.clone().unwrap_or_else(makehuman::default_dir);
    let source = makehuman::load(&dir)?;
    let bytes = source.to_asset()?;
    std::fs::write(&args.out, &bytes).map_err(|e| Error::io(&args.out, e))?;
    println!(
        "wrote {} ({} bytes): {} skin vertices, {} faces, {} joints, {} build targets ({})",
        args.out.display(),
        bytes.len(),
        source.body_count,
        source.quads.len(),
        source.joints.len(),
        source.targets.len(),
        source.target_names().join(", ")
    );
    Ok(())
}
