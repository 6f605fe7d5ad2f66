//! Parsing and validation: TOML text → [`Rig`], collecting every problem before giving up.

use crate::faults::{
    parse_corrupt_rule, parse_drop_rule, parse_late_rule, parse_stop_rule, CameraSelector, DropRule,
};
use crate::location::{line_column, Problem, RigError, SpanIndex};
use crate::raw::*;
use crate::schema::*;
use glam::DVec3;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use toml::de::DeTable;

/// Where in the source a problem should point.
enum Anchor {
    /// At the value of the path (or its nearest existing ancestor).
    Value,
    /// At the key of the path (unknown fields, whole tables).
    Key,
}

/// Problems found so far, by field path; located in the text at the end.
struct Findings<'a> {
    text: &'a str,
    index: SpanIndex,
    found: Vec<(String, String, Anchor)>,
}

impl<'a> Findings<'a> {
    fn value(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.found
            .push((path.into(), message.into(), Anchor::Value));
    }

    fn key(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.found.push((path.into(), message.into(), Anchor::Key));
    }

    fn is_empty(&self) -> bool {
        self.found.is_empty()
    }

    fn into_error(self, file: &str) -> RigError {
        let mut problems: Vec<Problem> = self
            .found
            .iter()
            .map(|(path, message, anchor)| {
                let span = match anchor {
                    Anchor::Value => self.index.value_span(path),
                    Anchor::Key => self.index.key_span(path),
                };
                let (line, column) =
                    span.map_or((1, 1), |s| line_column(self.text.as_bytes(), s.start));
                Problem {
                    line,
                    column,
                    path: if path.is_empty() {
                        "(file)".into()
                    } else {
                        path.clone()
                    },
                    message: message.clone(),
                }
            })
            .collect();
        problems.sort_by_key(|p| (p.line, p.column));
        RigError::Invalid {
            file: file.to_string(),
            problems,
        }
    }
}

/// Parses `text` and validates it completely.
pub(crate) fn parse_and_validate(text: &str, file: &str, base_dir: &Path) -> Result<Rig, RigError> {
    let doc = match DeTable::parse(text) {
        Ok(doc) => doc,
        Err(e) => return Err(crate::location::syntax_error(text, file, &e)),
    };
    let mut findings = Findings {
        text,
        index: SpanIndex::build(&doc),
        found: Vec::new(),
    };
    let mut unknown = Vec::new();
    let deserializer = toml::de::Deserializer::from(doc);
    let raw: Result<RawRig, _> =
        serde_ignored::deserialize(deserializer, |path| unknown.push(format_path(&path)));
    for path in unknown {
        findings.key(path, "unknown field (not part of the rig file format)");
    }
    let raw = match raw {
        Ok(raw) => raw,
        Err(e) => {
            let (path, message) = describe_de_error(&findings.index, &e);
            findings.value(path, message);
            return Err(findings.into_error(file));
        }
    };
    let rig = check(&raw, &mut findings, base_dir);
    if findings.is_empty() {
        Ok(rig)
    } else {
        Err(findings.into_error(file))
    }
}

/// Largest `segmentation.edge_threshold`: a 3×3 Sobel over three channels of 8 bits stays
/// below it.
const MAX_EDGE_THRESHOLD: f64 = 2000.0;

/// Largest `tracker.twist_min_views`.
const MAX_CAMERAS_CHECKED: i64 = 64;

/// Largest `tracker.edge_weight`.
const MAX_EDGE_WEIGHT: f64 = 10.0;

/// serde_ignored's path → `camera[2].intrinsics.fx`.
fn format_path(path: &serde_ignored::Path<'_>) -> String {
    use serde_ignored::Path as P;
    match path {
        P::Root => String::new(),
        P::Seq { parent, index } => format!("{}[{index}]", format_path(parent)),
        P::Map { parent, key } => {
            let p = format_path(parent);
            if p.is_empty() {
                key.clone()
            } else {
                format!("{p}.{key}")
            }
        }
        P::Some { parent } | P::NewtypeStruct { parent } | P::NewtypeVariant { parent } => {
            format_path(parent)
        }
    }
}

/// Names the field of a type or missing-field error from its span and message.
fn describe_de_error(index: &SpanIndex, e: &toml::de::Error) -> (String, String) {
    let message = e.message().trim().to_string();
    let at = e
        .span()
        .and_then(|s| index.path_at(&s).map(str::to_string))
        .unwrap_or_default();
    // "missing field `fx`": name the field itself, located at its table.
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next())
    {
        let path = if at.is_empty() {
            field.to_string()
        } else {
            format!("{at}.{field}")
        };
        return (path, "missing (this field is required)".to_string());
    }
    (at, message)
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `v` clamped to `lo ..= hi`, or `lo` when it is not finite: a value to carry on with once
/// its problem has been reported.
fn finite_clamped(v: f64, lo: f64, hi: f64) -> f64 {
    if v.is_finite() {
        v.clamp(lo, hi)
    } else {
        lo
    }
}

fn fmt3(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

fn check(raw: &RawRig, f: &mut Findings<'_>, base_dir: &Path) -> Rig {
    let volume = check_volume(&raw.volume, f);
    let cameras: Vec<Camera> = raw
        .camera
        .iter()
        .enumerate()
        .filter_map(|(i, c)| check_camera(i, c, f, base_dir))
        .collect();
    if raw.camera.len() < 2 {
        f.key(
            "camera",
            format!(
                "a rig needs at least two cameras (got {}); add [[camera]] tables",
                raw.camera.len()
            ),
        );
    }
    check_duplicates(raw, f);
    if let Some(volume) = volume {
        for (i, (raw_cam, cam)) in raw.camera.iter().zip(&cameras).enumerate() {
            if raw_cam.id == cam.id {
                check_sees_volume(i, cam, &volume, f);
            }
        }
    }
    let max_fps = raw
        .camera
        .iter()
        .map(|c| c.fps)
        .filter(|r| r.is_finite() && *r > 0.0)
        .fold(0.0, f64::max);
    let sync = check_sync(&raw.sync, raw.camera.len(), max_fps, f);
    let subject = check_subject(&raw.subject, f);
    let tracker = check_tracker(&raw.tracker, raw.camera.len(), max_fps, f);
    let prior = check_prior(&raw.prior, f, base_dir);
    let outputs = check_outputs(&raw.output, f, base_dir, max_fps);
    let ids: Vec<&str> = raw.camera.iter().map(|c| c.id.as_str()).collect();
    let sim = check_sim(&raw.sim, &ids, f);
    let segmentation = check_segmentation(&raw.segmentation, f);
    Rig {
        name: raw.rig.name.clone(),
        description: raw.rig.description.clone(),
        cameras,
        volume: volume.unwrap_or(Volume {
            min: DVec3::ZERO,
            max: DVec3::ONE,
        }),
        sync,
        subject,
        tracker,
        prior,
        outputs,
        sim,
        segmentation,
    }
}

fn check_sim_subject(s: &RawSimSubject, f: &mut Findings<'_>) -> SimSubject {
    let model = match s.model.as_str() {
        "mesh" => SubjectModel::Mesh,
        "primitives" => SubjectModel::Primitives,
        other => {
            f.value(
                "sim.subject.model",
                format!("expected \"mesh\" or \"primitives\" (got {other:?})"),
            );
            SubjectModel::Mesh
        }
    };
    let mut build = Vec::with_capacity(s.build.len());
    for (name, &weight) in &s.build {
        if !BUILD_TARGETS.contains(&name.as_str()) {
            f.key(
                format!("sim.subject.build.{name}"),
                format!(
                    "unknown build target {name:?}; the targets are: {}",
                    BUILD_TARGETS.join(", ")
                ),
            );
            continue;
        }
        if !(weight.is_finite() && (0.0..=1.0).contains(&weight)) {
            f.value(
                format!("sim.subject.build.{name}"),
                format!("must be a weight within 0 ... 1 (got {weight})"),
            );
            continue;
        }
        build.push((name.clone(), weight));
    }
    SimSubject { model, build }
}

fn check_segmentation(s: &RawSegmentation, f: &mut Findings<'_>) -> SegmentationSettings {
    let p = |field: &str| format!("segmentation.{field}");
    if !(1..=10_000).contains(&s.learn_frames) {
        f.value(
            p("learn_frames"),
            format!("must be within 1 ... 10000 frames (got {})", s.learn_frames),
        );
    }
    if !(s.threshold.is_finite() && s.threshold.abs() <= 100.0) {
        f.value(
            p("threshold"),
            format!("must be within -100 ... 100 (got {})", s.threshold),
        );
    }
    if !(s.shadow_min_ratio.is_finite() && (0.0..=1.0).contains(&s.shadow_min_ratio)) {
        f.value(
            p("shadow_min_ratio"),
            format!("must be within 0 ... 1 (got {})", s.shadow_min_ratio),
        );
    }
    if !(s.min_sigma.is_finite() && s.min_sigma > 0.0 && s.min_sigma <= 64.0) {
        f.value(
            p("min_sigma"),
            format!("must be > 0 and <= 64 grey levels (got {})", s.min_sigma),
        );
    }
    check_fraction(f, &p("update_rate"), s.update_rate, 1.0);
    if !(0..=1_000_000).contains(&s.min_blob_area) {
        f.value(
            p("min_blob_area"),
            format!(
                "must be within 0 ... 1000000 pixels (got {})",
                s.min_blob_area
            ),
        );
    }
    if !(0..=100).contains(&s.level_set_steps) {
        f.value(
            p("level_set_steps"),
            format!("must be within 0 ... 100 (got {})", s.level_set_steps),
        );
    }
    for (name, v) in [
        ("level_set_nu", s.level_set_nu),
        ("level_set_lambda", s.level_set_lambda),
    ] {
        if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
            f.value(p(name), format!("must be within 0 ... 100 (got {v})"));
        }
    }
    if !(s.edge_threshold.is_finite() && (0.0..=MAX_EDGE_THRESHOLD).contains(&s.edge_threshold)) {
        f.value(
            p("edge_threshold"),
            format!(
                "must be within 0 (no edges) ... {MAX_EDGE_THRESHOLD} (got {})",
                s.edge_threshold
            ),
        );
    }
    let mut chroma_range = |name: &str, [lo, hi]: [f64; 2]| {
        let level = |v: f64| v.is_finite() && (0.0..=255.0).contains(&v) && v.fract() == 0.0;
        if !(level(lo) && level(hi) && lo <= hi) {
            f.value(
                p(name),
                format!(
                    "must be [low, high], whole chroma levels within 0 ... 255, low <= high (got [{lo}, {hi}])"
                ),
            );
        }
        [lo, hi].map(|v| finite_clamped(v, 0.0, 255.0) as u8)
    };
    let skin_cb = chroma_range("skin_cb", s.skin_cb);
    let skin_cr = chroma_range("skin_cr", s.skin_cr);
    SegmentationSettings {
        skin: s.skin,
        skin_cb,
        skin_cr,
        edge_threshold: finite_clamped(s.edge_threshold, 0.0, MAX_EDGE_THRESHOLD),
        learn_frames: s.learn_frames.clamp(1, 10_000) as u32,
        threshold: s.threshold,
        shadow_min_ratio: s.shadow_min_ratio,
        min_sigma: s.min_sigma,
        update_rate: s.update_rate,
        min_blob_area: s.min_blob_area.clamp(0, 1_000_000) as u32,
        level_set_steps: s.level_set_steps.clamp(0, 100) as u32,
        level_set_nu: s.level_set_nu,
        level_set_lambda: s.level_set_lambda,
        level_set_half_resolution: s.level_set_half_resolution,
    }
}

fn check_fraction(f: &mut Findings<'_>, path: &str, value: f64, max: f64) {
    if !(value.is_finite() && (0.0..=max).contains(&value)) {
        f.value(path, format!("must be within 0 ... {max} (got {value})"));
    }
}

/// Parses the fault rules `specs` (the rig file's list `key`), reporting each one that does not
/// parse or names an unknown camera (`cameras`: the cameras a rule selects, `None` for all).
fn rule_list<T>(
    f: &mut Findings<'_>,
    ids: &[&str],
    key: &str,
    specs: &[String],
    parse: fn(&str) -> Result<T, String>,
    cameras: impl Fn(&T) -> Option<CameraSelector>,
) -> Vec<T> {
    let mut rules = Vec::with_capacity(specs.len());
    for (i, spec) in specs.iter().enumerate() {
        let path = format!("{key}[{i}]");
        match parse(spec) {
            Ok(rule) => {
                if let Some(selector) = cameras(&rule) {
                    check_camera_named(f, &path, ids, &selector);
                }
                rules.push(rule);
            }
            Err(e) => f.value(path, e),
        }
    }
    rules
}

fn check_camera_named(f: &mut Findings<'_>, path: &str, ids: &[&str], selector: &CameraSelector) {
    if let CameraSelector::Id(id) = selector {
        if !ids.contains(&id.as_str()) {
            f.value(
                path,
                format!("no camera has id {id:?} (cameras: {})", ids.join(", ")),
            );
        }
    }
}

fn check_sim(s: &RawSim, ids: &[&str], f: &mut Findings<'_>) -> SimSettings {
    if s.seed < 0 {
        f.value("sim.seed", format!("must be >= 0 (got {})", s.seed));
    }
    if !(s.noise_sigma.is_finite() && (0.0..=50.0).contains(&s.noise_sigma)) {
        f.value(
            "sim.noise_sigma",
            format!(
                "must be within 0 ... 50 grey levels (got {})",
                s.noise_sigma
            ),
        );
    }
    check_fraction(f, "sim.illumination_drift", s.illumination_drift, 0.5);
    if !(s.illumination_period_s.is_finite() && s.illumination_period_s > 0.0) {
        f.value(
            "sim.illumination_period_s",
            format!("must be > 0 seconds (got {})", s.illumination_period_s),
        );
    }
    if !(0..=100_000).contains(&s.jitter_us) {
        f.value(
            "sim.jitter_us",
            format!(
                "must be within 0 ... 100000 microseconds (got {})",
                s.jitter_us
            ),
        );
    }
    check_fraction(f, "sim.length_perturbation", s.length_perturbation, 0.5);
    check_fraction(f, "sim.radius_perturbation", s.radius_perturbation, 0.5);
    let drops = rule_list(f, ids, "sim.drop", &s.drop, parse_drop_rule, |r| match r {
        DropRule::Window { cameras, .. } => Some(cameras.clone()),
        DropRule::Random { .. } => None,
    });
    let corruptions = rule_list(f, ids, "sim.corrupt", &s.corrupt, parse_corrupt_rule, |r| {
        Some(r.cameras.clone())
    });
    let stops = rule_list(f, ids, "sim.stop", &s.stop, parse_stop_rule, |r| {
        Some(CameraSelector::Id(r.camera.clone()))
    });
    let late = rule_list(f, ids, "sim.late", &s.late, parse_late_rule, |r| {
        Some(r.cameras.clone())
    });
    for (id, skew) in &s.skew_us {
        let path = format!("sim.skew_us.{id}");
        check_camera_named(f, &path, ids, &CameraSelector::Id(id.clone()));
        if skew.abs() > 1_000_000 {
            f.value(
                path,
                format!("must be within -1000000 ... 1000000 microseconds (got {skew})"),
            );
        }
    }
    if !(0..=100_000).contains(&s.empty_frames) {
        f.value(
            "sim.empty_frames",
            format!(
                "must be within 0 ... 100000 frames (got {})",
                s.empty_frames
            ),
        );
    }
    let mut colour = |name: &str, v: [f64; 3]| {
        if !v.iter().all(|c| c.is_finite() && (0.0..=255.0).contains(c)) {
            f.value(
                format!("sim.clothing.{name}"),
                format!(
                    "must be an RGB colour, each within 0 ... 255 (got {})",
                    fmt3(v)
                ),
            );
        }
        v.map(|c| finite_clamped(c, 0.0, 255.0))
    };
    let c = &s.clothing;
    let clothing = SimClothing {
        shirt: colour("shirt", c.shirt),
        trousers: colour("trousers", c.trousers),
        skin: colour("skin", c.skin),
        shoes: colour("shoes", c.shoes),
        hair: colour("hair", c.hair),
    };
    let subject = check_sim_subject(&s.subject, f);
    SimSettings {
        subject,
        clothing,
        empty_frames: s.empty_frames.clamp(0, 100_000) as u64,
        seed: s.seed.max(0) as u64,
        noise_sigma: s.noise_sigma,
        illumination_drift: s.illumination_drift,
        illumination_period_s: s.illumination_period_s,
        shadows: s.shadows,
        jitter_us: s.jitter_us.clamp(0, 100_000) as u32,
        length_perturbation: s.length_perturbation,
        radius_perturbation: s.radius_perturbation,
        drops,
        corruptions,
        stops,
        late,
        skew_us: s.skew_us.clone(),
    }
}

fn check_volume(v: &RawVolume, f: &mut Findings<'_>) -> Option<Volume> {
    let mut ok = true;
    for (name, value) in [("min", v.min), ("max", v.max)] {
        if !finite3(value) {
            f.value(
                format!("volume.{name}"),
                format!("must be finite (got {})", fmt3(value)),
            );
            ok = false;
        }
    }
    if ok {
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            if v.max[axis] <= v.min[axis] {
                f.value(
                    "volume.max",
                    format!(
                        "must exceed volume.min on every axis ({name}: max {} <= min {})",
                        v.max[axis], v.min[axis]
                    ),
                );
                ok = false;
            }
        }
    }
    ok.then(|| Volume {
        min: DVec3::from_array(v.min),
        max: DVec3::from_array(v.max),
    })
}

fn parse_source(s: &str, base_dir: &Path) -> Option<CameraSource> {
    if s == "sim" {
        return Some(CameraSource::Sim);
    }
    if let Some(dev) = s.strip_prefix("v4l2:") {
        return (!dev.is_empty()).then(|| CameraSource::V4l2(PathBuf::from(dev)));
    }
    if let Some(dir) = s.strip_prefix("replay:") {
        return (!dir.is_empty()).then(|| CameraSource::Replay(base_dir.join(dir)));
    }
    None
}

/// Checks one camera; returns it when every field is usable.
fn check_camera(i: usize, c: &RawCamera, f: &mut Findings<'_>, base_dir: &Path) -> Option<Camera> {
    let p = |field: &str| format!("camera[{i}].{field}");
    let before = f.found.len();
    if c.id.trim().is_empty() {
        f.value(p("id"), "must not be empty");
    }
    let source = parse_source(&c.source, base_dir);
    if source.is_none() {
        f.value(
            p("source"),
            format!(
                "unknown source {:?}: expected \"v4l2:/dev/videoN\", \"sim\" or \"replay:DIR\"",
                c.source
            ),
        );
    }
    for (name, value) in [("width", c.width), ("height", c.height)] {
        if value <= 0 || value > 16384 {
            f.value(
                p(name),
                format!("must be > 0 and <= 16384 pixels (got {value})"),
            );
        }
    }
    if !(c.fps.is_finite() && c.fps > 0.0 && c.fps <= 1000.0) {
        f.value(
            p("fps"),
            format!("must be > 0 and <= 1000 frames per second (got {})", c.fps),
        );
    }
    let pixel_format = match c.pixel_format.as_str() {
        "YUYV" => Some(PixelFormat::Yuyv),
        "GREY" => Some(PixelFormat::Grey),
        other => {
            f.value(
                p("pixel_format"),
                format!("unsupported pixel format {other:?}: supported are \"YUYV\" and \"GREY\""),
            );
            None
        }
    };
    if pixel_format == Some(PixelFormat::Yuyv) && c.width > 0 && c.width % 2 != 0 {
        f.value(
            p("width"),
            format!(
                "YUYV pairs pixels, so the width must be even (got {})",
                c.width
            ),
        );
    }
    let k = &c.intrinsics;
    for (name, value) in [("fx", k.fx), ("fy", k.fy)] {
        if !(value.is_finite() && value > 0.0) {
            f.value(
                p(&format!("intrinsics.{name}")),
                format!("must be > 0 (got {value})"),
            );
        }
    }
    for (name, value, limit) in [("cx", k.cx, c.width), ("cy", k.cy, c.height)] {
        if !value.is_finite() {
            f.value(
                p(&format!("intrinsics.{name}")),
                format!("must be finite (got {value})"),
            );
        } else if limit > 0 && !(0.0..=limit as f64).contains(&value) {
            f.value(
                p(&format!("intrinsics.{name}")),
                format!(
                    "principal point outside the image: must be within 0 ... {limit} (got {value})"
                ),
            );
        }
    }
    let coefficients = [
        ("k1", k.k1),
        ("k2", k.k2),
        ("p1", k.p1),
        ("p2", k.p2),
        ("k3", k.k3),
        ("k4", k.k4),
        ("k5", k.k5),
        ("k6", k.k6),
    ];
    let model = match k.model.as_deref().unwrap_or("pinhole") {
        "pinhole" => Some(LensModel::Pinhole),
        "rational" => Some(LensModel::Rational),
        "fisheye" => Some(LensModel::Fisheye),
        other => {
            f.value(
                p("intrinsics.model"),
                format!("unknown lens model {other:?}: expected \"pinhole\" (Brown-Conrady k1 k2 p1 p2 k3), \"rational\" (k1 ... k6, p1 p2) or \"fisheye\" (Kannala-Brandt k1 ... k4)"),
            );
            None
        }
    };
    if let Some(model) = model {
        let unused: &[&str] = match model {
            LensModel::Pinhole => &["k4", "k5", "k6"],
            LensModel::Rational => &[],
            LensModel::Fisheye => &["p1", "p2", "k5", "k6"],
        };
        for (name, value) in coefficients {
            if unused.contains(&name) && value != 0.0 {
                f.value(
                    p(&format!("intrinsics.{name}")),
                    format!(
                        "the {} model has no {name} (got {value}): set intrinsics.model to the model your calibration used",
                        model.name()
                    ),
                );
            }
        }
    }
    for (name, value) in coefficients {
        if !value.is_finite() {
            f.value(
                p(&format!("intrinsics.{name}")),
                format!("must be finite (got {value})"),
            );
        }
    }
    let e = &c.extrinsics;
    if !finite3(e.rotation) {
        f.value(
            p("extrinsics.rotation"),
            format!(
                "invalid rotation: components must be finite (got {})",
                fmt3(e.rotation)
            ),
        );
    } else {
        let angle = DVec3::from_array(e.rotation).length();
        if angle > PI + 1e-6 {
            f.value(
                p("extrinsics.rotation"),
                format!(
                    "invalid rotation: an axis-angle vector's length is its angle in radians and must be <= pi (got {angle:.4}; degrees instead of radians?)"
                ),
            );
        }
    }
    if !finite3(e.translation) {
        f.value(
            p("extrinsics.translation"),
            format!("must be finite metres (got {})", fmt3(e.translation)),
        );
    }
    if f.found.len() > before {
        return None;
    }
    let camera = Camera {
        id: c.id.clone(),
        source: source?,
        width: c.width as u32,
        height: c.height as u32,
        fps: c.fps,
        pixel_format: pixel_format?,
        intrinsics: Intrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            distortion: Distortion {
                model: model?,
                k1: k.k1,
                k2: k.k2,
                p1: k.p1,
                p2: k.p2,
                k3: k.k3,
                k4: k.k4,
                k5: k.k5,
                k6: k.k6,
            },
        },
        extrinsics: Extrinsics {
            rotation_vector: DVec3::from_array(e.rotation),
            translation: DVec3::from_array(e.translation),
        },
    };
    check_no_fold(&camera, &p("intrinsics"), f);
    (f.found.len() == before).then_some(camera)
}

/// Refuses distortion coefficients that fold the image over: the lens's radial mapping must
/// grow from the principal point out to the farthest image corner, or some pixels would have
/// two rays (or none) and undistortion could not be trusted. Tangential terms are left out of
/// the test. A fisheye lens must reach the corners within 90° of its axis (rigtrack's
/// cameras see only what is in front of them).
fn check_no_fold(cam: &Camera, path: &str, f: &mut Findings<'_>) {
    let k = &cam.intrinsics;
    let d = &k.distortion;
    if d.is_zero() {
        return;
    }
    let (w, h) = (f64::from(cam.width), f64::from(cam.height));
    let corner = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .iter()
        .map(|&(u, v)| ((u - k.cx) / k.fx).hypot((v - k.cy) / k.fy))
        .fold(0.0, f64::max);
    let focal = k.fx.max(k.fy);
    // 20 000 steps: of 0.0025 in radius (a pixel at f = 400), or of 0.0045° for a fisheye.
    let (limit, steps) = match d.model {
        LensModel::Fisheye => (std::f64::consts::FRAC_PI_2, 20_000),
        LensModel::Pinhole | LensModel::Rational => (50.0, 20_000),
    };
    let mut last = 0.0;
    for step in 1..=steps {
        let t = limit * f64::from(step) / f64::from(steps);
        // For a fisheye lens the parameter is the angle from the axis; otherwise the radius.
        let r = if d.model == LensModel::Fisheye {
            t.tan()
        } else {
            t
        };
        let rho = d.radial_image_radius(r);
        if !rho.is_finite() || rho <= last {
            f.value(
                path.to_string(),
                format!(
                    "the {} distortion folds the image over: the image radius stops growing {:.0} px from the principal point, before the farthest image corner ({:.0} px); check the coefficients and intrinsics.model",
                    d.model.name(),
                    last * focal,
                    corner * focal
                ),
            );
            return;
        }
        if rho >= corner {
            return;
        }
        last = rho;
    }
    f.value(
        path.to_string(),
        format!(
            "the {} distortion never reaches the farthest image corner ({:.0} px from the principal point){}; check the coefficients and intrinsics.model",
            d.model.name(),
            corner * focal,
            if d.model == LensModel::Fisheye { " within 90 degrees of the axis" } else { "" }
        ),
    );
}

fn check_duplicates(raw: &RawRig, f: &mut Findings<'_>) {
    let mut ids: BTreeMap<&str, usize> = BTreeMap::new();
    let mut devices: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, c) in raw.camera.iter().enumerate() {
        if let Some(first) = ids.insert(c.id.as_str(), i) {
            ids.insert(c.id.as_str(), first);
            f.value(
                format!("camera[{i}].id"),
                format!(
                    "duplicate camera id {:?} (also used by camera[{first}])",
                    c.id
                ),
            );
        }
        if let Some(dev) = c.source.strip_prefix("v4l2:") {
            if let Some(first) = devices.insert(dev, i) {
                devices.insert(dev, first);
                f.value(
                    format!("camera[{i}].source"),
                    format!("duplicate device {dev} (also used by camera[{first}])"),
                );
            }
        }
    }
}

fn check_sees_volume(i: usize, cam: &Camera, volume: &Volume, f: &mut Findings<'_>) {
    let centre = volume.centre();
    let in_cam = cam.extrinsics.world_to_camera(centre);
    let where_ = format!("({:.2}, {:.2}, {:.2})", centre.x, centre.y, centre.z);
    let path = format!("camera[{i}].extrinsics");
    match cam.intrinsics.project_camera_point(in_cam) {
        None => f.key(
            path,
            format!(
                "the camera does not see the capture volume centre {where_}: it is behind the camera (z = {:.2} m in camera coordinates)",
                in_cam.z
            ),
        ),
        Some((u, v)) => {
            if !(0.0..cam.width as f64).contains(&u) || !(0.0..cam.height as f64).contains(&v) {
                f.key(
                    path,
                    format!(
                        "the camera does not see the capture volume centre {where_}: it projects to pixel ({u:.1}, {v:.1}), outside the {}x{} image",
                        cam.width, cam.height
                    ),
                );
            }
        }
    }
}

fn check_sync(s: &RawSync, n_cameras: usize, max_fps: f64, f: &mut Findings<'_>) -> SyncSettings {
    if s.tolerance_us <= 0 {
        f.value(
            "sync.tolerance_us",
            format!("must be > 0 microseconds (got {})", s.tolerance_us),
        );
    } else if max_fps > 0.0 {
        let half_period_us = 0.5e6 / max_fps;
        if s.tolerance_us as f64 >= half_period_us {
            f.value(
                "sync.tolerance_us",
                format!(
                    "must be below half the frame period of the fastest camera ({max_fps} fps: {:.0} us) (got {})",
                    half_period_us, s.tolerance_us
                ),
            );
        }
    }
    // With fewer than two cameras the camera-count error says it all; don't cascade.
    if s.max_missing < 0 || (n_cameras >= 2 && s.max_missing as usize >= n_cameras) {
        f.value(
            "sync.max_missing",
            format!(
                "must be >= 0 and below the number of cameras ({n_cameras}) (got {})",
                s.max_missing
            ),
        );
    }
    SyncSettings {
        tolerance_us: s.tolerance_us.clamp(0, u32::MAX as i64) as u32,
        max_missing: s.max_missing.max(0) as usize,
    }
}

fn check_subject(s: &RawSubject, f: &mut Findings<'_>) -> Subject {
    let template = match s.template.as_str() {
        "makehuman" => BodyTemplate::MakeHuman,
        "deepmimic" => BodyTemplate::DeepMimic,
        other => {
            f.value(
                "subject.template",
                format!("expected \"makehuman\" or \"deepmimic\" (got {other:?})"),
            );
            BodyTemplate::MakeHuman
        }
    };
    if !(s.height.is_finite() && (0.5..=2.5).contains(&s.height)) {
        f.value(
            "subject.height",
            format!(
                "must be a standing height in metres within 0.5 ... 2.5 (got {})",
                s.height
            ),
        );
    }
    let mut segments = BTreeMap::new();
    for (name, seg) in &s.segment {
        let path = format!("subject.segment.{name}");
        if !SEGMENT_NAMES.contains(&name.as_str()) {
            f.key(
                path,
                format!(
                    "unknown body segment {name:?}: expected one of {}",
                    SEGMENT_NAMES.join(", ")
                ),
            );
            continue;
        }
        for (field, value) in [("length", seg.length), ("radius", seg.radius)] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0 && v < 1.5) {
                    f.value(
                        format!("{path}.{field}"),
                        format!("must be > 0 and < 1.5 metres (got {v})"),
                    );
                }
            }
        }
        segments.insert(
            name.clone(),
            SegmentOverride {
                length: seg.length,
                radius: seg.radius,
                pin: seg.pin,
            },
        );
    }
    if !(s.bvh.unit_scale.is_finite() && s.bvh.unit_scale > 0.0) {
        f.value(
            "subject.bvh.unit_scale",
            format!(
                "must be > 0 (metres per BVH unit; 0.01 for centimetres) (got {})",
                s.bvh.unit_scale
            ),
        );
    }
    for (joint, bvh_name) in &s.bvh.joints {
        if bvh_name.trim().is_empty() {
            f.value(
                format!("subject.bvh.joints.{joint}"),
                "must name a BVH joint",
            );
        }
    }
    Subject {
        height: s.height,
        segments,
        template,
        calibrate: s.calibrate,
        bvh: BvhMapping {
            unit_scale: s.bvh.unit_scale,
            joints: s.bvh.joints.clone(),
            ignore: s.bvh.ignore.clone(),
        },
    }
}

/// Longest per-frame-set budget a rig file may give, milliseconds.
const MAX_BUDGET_MS: f64 = 10_000.0;

fn check_tracker(
    t: &RawTracker,
    n_cameras: usize,
    fastest_fps: f64,
    f: &mut Findings<'_>,
) -> TrackerSettings {
    if !(1..=100).contains(&t.max_iterations) {
        f.value(
            "tracker.max_iterations",
            format!("must be within 1 ... 100 (got {})", t.max_iterations),
        );
    }
    if t.min_views < 1 || (n_cameras >= 2 && t.min_views as usize > n_cameras) {
        f.value(
            "tracker.min_views",
            format!(
                "must be within 1 ... the number of cameras ({n_cameras}) (got {})",
                t.min_views
            ),
        );
    }
    let budget_ms = match t.budget_ms {
        Some(v) if !(v.is_finite() && (0.0..=MAX_BUDGET_MS).contains(&v)) => {
            f.value(
                "tracker.budget_ms",
                format!("must be within 0 (no limit) ... {MAX_BUDGET_MS} milliseconds (got {v})"),
            );
            0.0
        }
        Some(v) => v,
        // Half a frame period: the other half is left for capture, hand-over and output.
        None if fastest_fps > 0.0 => 500.0 / fastest_fps,
        None => 0.0,
    };
    if !(0..=99).contains(&t.realtime_priority) {
        f.value(
            "tracker.realtime_priority",
            format!(
                "must be within 0 (normal scheduling) ... 99 (got {})",
                t.realtime_priority
            ),
        );
    }
    let suspect_residual_px = t.suspect_residual_px;
    if !(suspect_residual_px.is_finite() && (0.0..=100.0).contains(&suspect_residual_px)) {
        f.value(
            "tracker.suspect_residual_px",
            format!("must be within 0 (never) ... 100 pixels (got {suspect_residual_px})"),
        );
    }
    if !(t.edge_weight.is_finite() && (0.0..=MAX_EDGE_WEIGHT).contains(&t.edge_weight)) {
        f.value(
            "tracker.edge_weight",
            format!(
                "must be within 0 (interior unused) ... {MAX_EDGE_WEIGHT} (got {})",
                t.edge_weight
            ),
        );
    }
    if !(0..=MAX_CAMERAS_CHECKED).contains(&t.twist_min_views) {
        f.value(
            "tracker.twist_min_views",
            format!(
                "must be within 0 (no twist check) ... {MAX_CAMERAS_CHECKED} views (got {})",
                t.twist_min_views
            ),
        );
    }
    TrackerSettings {
        twist_min_views: t.twist_min_views.clamp(0, MAX_CAMERAS_CHECKED) as usize,
        edge_weight: finite_clamped(t.edge_weight, 0.0, MAX_EDGE_WEIGHT),
        suspect_residual_px: finite_clamped(suspect_residual_px, 0.0, 100.0),
        realtime_priority: t.realtime_priority.clamp(0, 99) as u8,
        max_iterations: t.max_iterations.clamp(1, 100) as u32,
        min_views: t.min_views.max(1) as usize,
        budget_us: (budget_ms * 1000.0).round() as u32,
    }
}

fn check_prior(p: &RawPrior, f: &mut Findings<'_>, base_dir: &Path) -> PriorSettings {
    if !(p.weight.is_finite() && p.weight >= 0.0) {
        f.value("prior.weight", format!("must be >= 0 (got {})", p.weight));
    }
    for (i, m) in p.motions.iter().enumerate() {
        if m.trim().is_empty() {
            f.value(
                format!("prior.motions[{i}]"),
                "must be a BVH file path, not empty",
            );
        }
    }
    if !(p.scale_step.is_finite() && (0.01..=1.5).contains(&p.scale_step)) {
        f.value(
            "prior.scale_step",
            format!(
                "must be within 0.01 ... 1.5 (the scales run from 0.5 to 2; got {})",
                p.scale_step
            ),
        );
    }
    if !(1..=60).contains(&p.match_frames) {
        f.value(
            "prior.match_frames",
            format!("must be 1 ... 60 frames (got {})", p.match_frames),
        );
    }
    PriorSettings {
        motions: p.motions.iter().map(|m| base_dir.join(m)).collect(),
        weight: p.weight,
        scale_step: p.scale_step.clamp(0.01, 1.5),
        match_frames: p.match_frames.clamp(1, 60) as usize,
    }
}

/// Every output entry's sink, in the file's order (an empty `[[output]]` list: no output).
fn check_outputs(
    o: &RawOutputs,
    f: &mut Findings<'_>,
    base_dir: &Path,
    pose_rate: f64,
) -> Vec<OutputSink> {
    o.entries
        .iter()
        .enumerate()
        .map(|(i, entry)| {
            let path = if o.listed {
                format!("output[{i}].sink")
            } else {
                "output.sink".to_string()
            };
            check_output(entry, &path, f, base_dir, pose_rate)
        })
        .collect()
}

fn check_output(
    o: &RawOutput,
    path: &str,
    f: &mut Findings<'_>,
    base_dir: &Path,
    pose_rate: f64,
) -> OutputSink {
    match parse_output_sink(&o.sink, base_dir) {
        Ok(sink) => {
            if let OutputSink::Serial { baud, .. } = &sink {
                if let Err(message) = check_link_budget(*baud, pose_rate) {
                    f.value(path, message);
                }
            }
            sink
        }
        Err(message) => {
            f.value(path, message);
            OutputSink::None
        }
    }
}

/// Parses an output sink: `stdout`, `none`, `jsonl:PATH` (relative to `base_dir`) or
/// `serial:PATH@BAUD`.
pub fn parse_output_sink(sink: &str, base_dir: &Path) -> Result<OutputSink, String> {
    let parsed = match sink {
        "stdout" => Some(OutputSink::Stdout),
        "none" => Some(OutputSink::None),
        _ => {
            if let Some(path) = sink.strip_prefix("jsonl:").filter(|p| !p.is_empty()) {
                Some(OutputSink::JsonLines(base_dir.join(path)))
            } else if let Some(rest) = sink.strip_prefix("serial:") {
                rest.rsplit_once('@').and_then(|(path, baud)| {
                    let baud: u32 = baud.parse().ok().filter(|b| *b > 0)?;
                    (!path.is_empty()).then(|| OutputSink::Serial {
                        path: PathBuf::from(path),
                        baud,
                    })
                })
            } else if let Some(prefix) = sink.strip_prefix("ros2:") {
                let ok = !prefix.is_empty()
                    && prefix
                        .trim_start_matches('/')
                        .chars()
                        .next()
                        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                    && prefix
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
                ok.then(|| OutputSink::Ros2 {
                    prefix: prefix.to_string(),
                })
            } else if let Some(rest) = sink.strip_prefix("vmc:") {
                rest.rsplit_once(':').and_then(|(host, port)| {
                    let port: u16 = port.parse().ok().filter(|p| *p > 0)?;
                    (!host.is_empty()).then(|| OutputSink::Vmc {
                        host: host.to_string(),
                        port,
                    })
                })
            } else {
                None
            }
        }
    };
    parsed.ok_or_else(|| format!("unknown sink {sink:?}: expected \"stdout\", \"none\", \"jsonl:PATH\", \"serial:PATH@BAUD\", \"vmc:HOST:PORT\" (VMC receivers listen on port 39539) or \"ros2:NAMESPACE\" (letters, digits, _ and /, for example ros2:/rigtrack)"))
}

/// Checks that a serial link at `baud` carries Pose frames of the default humanoid at
/// `pose_rate` per second: frame bytes × rate × 10 bits (8N1) within 80 % of the baud.
pub fn check_link_budget(baud: u32, pose_rate: f64) -> Result<(), String> {
    let frame = firmware_host::max_frame_len(firmware_host::HUMANOID_DOF_COUNT) as f64;
    let needed = frame * pose_rate * 10.0;
    let usable = 0.8 * baud as f64;
    if needed <= usable {
        return Ok(());
    }
    let max_rate = usable / (frame * 10.0);
    let min_baud = (needed / 0.8).ceil();
    Err(format!(
        "{baud} baud cannot carry {pose_rate} poses/s: {frame:.0}-byte frames x {pose_rate}/s x 10 bits = {needed:.0} bit/s, more than 80% of the baud ({usable:.0}); at {baud} baud the pose rate must be <= {max_rate:.1}/s, or use a baud of at least {min_baud:.0} (921600 is common)"
    ))
}
