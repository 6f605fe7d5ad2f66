//! `rigtrack eval-suite`: the evaluation over clips × seeds × rigs that anyone can rerun, one
//! row per run and a summary per rig and clip (the table `[robust]` is judged by).

use super::{eval_motion, eval_rig, run_eval, EvalMetrics, EvalOptions};
use crate::motion::select::{rig_motion, MotionChoice};
use crate::Error;
use rig_config::Rig;
use std::fmt::Write as _;
use std::path::PathBuf;

/// One clip of the suite.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteClip {
    /// Its name in the table.
    pub name: String,
    /// The BVH file.
    pub file: PathBuf,
    /// Played this many times in a row (a cycle looped as far as it stays in the volume).
    pub loops: usize,
    /// At most this many frame sets from the start (`None`: the whole clip).
    pub frames: Option<u64>,
}

impl SuiteClip {
    /// Parses `NAME.bvh[xLOOPS][:FRAMES]` relative to `dir`, e.g. `walk.bvhx3`,
    /// `long_walk1.bvh:1200`.
    pub fn parse(spec: &str, dir: &std::path::Path) -> Result<Self, String> {
        let (rest, frames) = match spec.rsplit_once(':') {
            Some((r, f)) => (
                r,
                Some(f.parse::<u64>().map_err(|_| {
                    format!("{spec:?}: the frame count after ':' must be a whole number")
                })?),
            ),
            None => (spec, None),
        };
        let (file, loops) = match rest.rsplit_once(".bvhx") {
            Some((f, n)) => (
                format!("{f}.bvh"),
                n.parse::<usize>()
                    .ok()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| format!("{spec:?}: the loop count after 'x' must be >= 1"))?,
            ),
            None => (rest.to_string(), 1),
        };
        if !file.ends_with(".bvh") {
            return Err(format!(
                "{spec:?}: expected NAME.bvh[xLOOPS][:FRAMES], e.g. walk.bvhx3 or long_walk1.bvh:1200"
            ));
        }
        let name = file.trim_end_matches(".bvh").to_string();
        Ok(SuiteClip {
            name,
            file: dir.join(&file),
            loops,
            frames,
        })
    }
}

/// The default clips: the shared clips, the short cycles looped as far as their path stays in
/// the default capture volume, long_walk1's first 1200 frame sets.
pub const DEFAULT_CLIPS: [&str; 5] = [
    "walk.bvhx3",
    "jog.bvhx2",
    "run.bvh",
    "cartwheel.bvh",
    "long_walk1.bvh:1200",
];

/// One run's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteRow {
    /// The rig's name.
    pub rig: String,
    /// The clip's name.
    pub clip: String,
    /// The simulation seed.
    pub seed: u64,
    /// The metrics.
    pub metrics: EvalMetrics,
}

/// The CSV header of [`SuiteRow::csv`].
pub const CSV_HEADER: &str = "rig,clip,seed,frames,pck50,worst_miss_run,init_sets,mpjpe_mm,knee_mae_deg,elbow_mae_deg,frames_lost,frames_degraded,track_ms_p50,track_ms_max,offset_x_mm,offset_y_mm,offset_z_mm,recovery_searches,recovery_adopted,twists_adopted";

impl SuiteRow {
    /// The row as CSV (columns of [`CSV_HEADER`]).
    pub fn csv(&self) -> String {
        let m = &self.metrics;
        format!(
            "{},{},{},{},{:.4},{},{},{:.2},{:.3},{:.3},{},{},{:.3},{:.3},{:.1},{:.1},{:.1},{},{},{}",
            self.rig,
            self.clip,
            self.seed,
            m.frames,
            m.pck50,
            m.worst_miss_run,
            m.init_sets,
            m.mpjpe_mm,
            m.knee_mae_deg,
            m.elbow_mae_deg,
            m.frames_lost,
            m.frames_degraded,
            m.track_ms_p50,
            m.track_ms_max,
            m.offset_mm[0],
            m.offset_mm[1],
            m.offset_mm[2],
            m.recovery_searches,
            m.recovery_adopted,
            m.twists_adopted
        )
    }
}

/// Runs every clip on every rig with every seed (`base` options otherwise), calling `done`
/// after each run.
pub fn run_suite(
    rigs: &[Rig],
    clips: &[SuiteClip],
    seeds: &[u64],
    base: &EvalOptions,
    mut done: impl FnMut(&SuiteRow),
) -> Result<Vec<SuiteRow>, Error> {
    let mut rows = Vec::with_capacity(rigs.len() * clips.len() * seeds.len());
    for rig in rigs {
        for clip in clips {
            let (motion, _) = rig_motion(
                rig,
                &MotionChoice {
                    file: Some(&clip.file),
                    loops: clip.loops,
                    keep_coordinates: false,
                    duration: 0.0,
                },
            )?;
            for &seed in seeds {
                let options = EvalOptions {
                    seed: Some(seed),
                    frames: clip.frames,
                    motion_file: Some(clip.file.clone()),
                    progress: false,
                    report: None,
                    ..base.clone()
                };
                let r = eval_rig(rig, &options);
                let m = eval_motion(&r, &motion, &options)?;
                let run = run_eval(&r, &m, &options)?;
                let row = SuiteRow {
                    rig: rig.name.clone(),
                    clip: clip.name.clone(),
                    seed,
                    metrics: run.metrics,
                };
                done(&row);
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

/// The median of the finite values of `v` (NaN when there are none: a run without a pose has
/// no MPJPE).
fn median(v: Vec<f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The summary table (markdown): per rig and clip over the seeds, the worst and median pck50,
/// the longest miss run, the slowest initialisation, median MPJPE and knee error, and the
/// longest frame set.
pub fn summary_table(rows: &[SuiteRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| rig | clip | runs | pck50 worst / median | worst_miss_run max | init_sets max | MPJPE mm median | knee deg median | lost | degraded | track_ms_max |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in rows {
        if !keys.contains(&(r.rig.as_str(), r.clip.as_str())) {
            keys.push((&r.rig, &r.clip));
        }
    }
    for (rig, clip) in keys {
        let rs: Vec<&EvalMetrics> = rows
            .iter()
            .filter(|r| r.rig == rig && r.clip == clip)
            .map(|r| &r.metrics)
            .collect();
        let worst_pck = rs.iter().map(|m| m.pck50).fold(f64::INFINITY, f64::min);
        let frames: u64 = rs.iter().map(|m| m.frames).sum();
        let _ = writeln!(
            out,
            "| {rig} | {clip} | {} | {:.3} / {:.3} | {} | {} | {:.1} | {:.2} | {} of {frames} | {} of {frames} | {:.1} |",
            rs.len(),
            worst_pck,
            median(rs.iter().map(|m| m.pck50).collect()),
            rs.iter().map(|m| m.worst_miss_run).max().unwrap_or(0),
            rs.iter().map(|m| m.init_sets).max().unwrap_or(0),
            median(rs.iter().map(|m| m.mpjpe_mm).collect()),
            median(rs.iter().map(|m| m.knee_mae_deg).collect()),
            rs.iter().map(|m| m.frames_lost).sum::<u64>(),
            rs.iter().map(|m| m.frames_degraded).sum::<u64>(),
            rs.iter().map(|m| m.track_ms_max).fold(0.0, f64::max),
        );
    }
    let all: Vec<&EvalMetrics> = rows.iter().map(|r| &r.metrics).collect();
    let _ = writeln!(
        out,
        "\nAll {} runs: median MPJPE {:.1} mm, median knee {:.2} deg, pck50 worst {:.3}.",
        all.len(),
        median(all.iter().map(|m| m.mpjpe_mm).collect()),
        median(all.iter().map(|m| m.knee_mae_deg).collect()),
        all.iter().map(|m| m.pck50).fold(f64::INFINITY, f64::min)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_csv_row_has_a_value_for_every_header_column() {
        let row = SuiteRow {
            rig: "sim-4cam".into(),
            clip: "walk".into(),
            seed: 3,
            metrics: crate::eval::summarise(&[], &[], 1.0),
        };
        let header: Vec<&str> = CSV_HEADER.split(',').collect();
        let line = row.csv();
        let values: Vec<&str> = line.split(',').collect();
        assert_eq!(values.len(), header.len(), "{line}");
        let column = |name: &str| values[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(column("seed"), "3");
        // No pose: no offset, written as NaN, not as 0.
        assert_eq!(column("offset_y_mm"), "NaN");
        assert_eq!(column("recovery_adopted"), "0");
    }

    #[test]
    fn clip_specs_name_loops_and_frames() {
        let d = Path::new("/m");
        let c = SuiteClip::parse("walk.bvhx3", d).unwrap();
        assert_eq!((c.name.as_str(), c.loops, c.frames), ("walk", 3, None));
        assert_eq!(c.file, Path::new("/m/walk.bvh"));
        let c = SuiteClip::parse("long_walk1.bvh:1200", d).unwrap();
        assert_eq!((c.loops, c.frames), (1, Some(1200)));
        let c = SuiteClip::parse("jog.bvhx2:90", d).unwrap();
        assert_eq!((c.loops, c.frames), (2, Some(90)));
        for bad in ["walk", "walk.bvhx0", "walk.bvh:many", "walk.bvhxq"] {
            assert!(SuiteClip::parse(bad, d).is_err(), "{bad}");
        }
    }
}
