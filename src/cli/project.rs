//! `rigtrack project`: where world points land in each camera, the check a lab makes with a
//! known point (a marker on the floor, a tripod's tip) after importing a calibration.

use super::common::RigArg;
use rigtrack::geometry::PinholeCamera;
use std::process::ExitCode;

/// `project`'s options.
#[derive(clap::Args)]
pub struct ProjectArgs {
    /// The rig.
    #[command(flatten)]
    pub rig: RigArg,
    /// One JSON object on stdout: camera id → a list with `[u, v]` (pixels) or `null` per point.
    #[arg(long)]
    pub json: bool,
    /// World points, metres, three numbers each: X Y Z [X Y Z ...].
    #[arg(required = true, num_args = 3.., allow_negative_numbers = true, value_name = "COORDINATE")]
    pub coordinates: Vec<f64>,
}

/// Where one point lands in one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Landing {
    /// In the image, at this pixel (x, y from the top-left corner).
    Pixel(f64, f64),
    /// Behind the camera (or on its centre plane).
    Behind,
    /// In front of the camera but outside its image, at this pixel.
    Outside(f64, f64),
}

/// Where `point` lands in `camera`.
pub fn landing(camera: &PinholeCamera, point: glam::DVec3) -> Landing {
    match camera.project(point) {
        None => Landing::Behind,
        Some(p) if camera.contains_pixel(p) => Landing::Pixel(p.x, p.y),
        Some(p) => Landing::Outside(p.x, p.y),
    }
}

/// Prints, per camera, where each point lands; exit 1 for an invalid rig or a coordinate count
/// that is not a multiple of three, 0 otherwise.
pub fn project(args: &ProjectArgs) -> ExitCode {
    if !args.coordinates.len().is_multiple_of(3) || args.coordinates.iter().any(|c| !c.is_finite())
    {
        eprintln!(
            "error: give world points as three finite numbers each (X Y Z, metres); got {} numbers",
            args.coordinates.len()
        );
        return ExitCode::from(1);
    }
    let loaded = match args.rig.load() {
        Ok(l) => l,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(1);
        }
    };
    let points: Vec<glam::DVec3> = args
        .coordinates
        .chunks_exact(3)
        .map(|c| glam::DVec3::new(c[0], c[1], c[2]))
        .collect();
    let mut json = serde_json::Map::new();
    for cam in &loaded.rig.cameras {
        let camera = PinholeCamera::from_rig(cam);
        let landings: Vec<Landing> = points.iter().map(|&p| landing(&camera, p)).collect();
        if args.json {
            let list = landings
                .iter()
                .map(|l| match *l {
                    Landing::Pixel(u, v) => serde_json::json!([u, v]),
                    Landing::Behind | Landing::Outside(..) => serde_json::Value::Null,
                })
                .collect();
            json.insert(cam.id.clone(), serde_json::Value::Array(list));
            continue;
        }
        println!("{}:", cam.id);
        for (p, l) in points.iter().zip(&landings) {
            let at = format!("  ({:.3}, {:.3}, {:.3}) m:", p.x, p.y, p.z);
            match *l {
                Landing::Pixel(u, v) => println!("{at} pixel ({u:.2}, {v:.2})"),
                Landing::Behind => println!("{at} behind the camera"),
                Landing::Outside(u, v) => {
                    println!("{at} outside the image (it would be at ({u:.1}, {v:.1}))")
                }
            }
        }
    }
    if args.json {
        println!("{}", serde_json::Value::Object(json));
    }
    ExitCode::SUCCESS
}
