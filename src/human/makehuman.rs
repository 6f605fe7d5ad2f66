//! Reading the MakeHuman files (`base.obj`, `default.mhskel`, `default_weights.mhw`,
//! `targets/*.target`, all CC0) into a [`HumanSource`]: the `body` group's vertices and quads,
//! the joint positions the simulator needs (as vertex lists, so that build targets move them),
//! skinning weights collapsed onto the tracker's 15 joints, and the build targets.

use super::source::{HumanSource, Target, TRACKER_JOINTS};
use super::HumanError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Environment variable that overrides where the MakeHuman files are read from.
pub const HUMAN_DIR_ENV: &str = "RIGTRACK_HUMAN";

/// The MakeHuman directory: `$RIGTRACK_HUMAN`, else `../shared/data/human` beside the
/// crate's checkout (where tests and the asset generator find it).
pub fn default_dir() -> PathBuf {
    std::env::var_os(HUMAN_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/human"))
}

/// The MakeHuman joints the simulated subject is built on: (tracker joint, MakeHuman bone
/// whose head is its centre). The root is the midpoint of the hips.
pub const JOINT_BONES: [(&str, &str); 14] = [
    ("chest", "spine02"),
    ("neck", "neck01"),
    ("right_shoulder", "upperarm01.R"),
    ("right_elbow", "lowerarm01.R"),
    ("right_wrist", "wrist.R"),
    ("left_shoulder", "upperarm01.L"),
    ("left_elbow", "lowerarm01.L"),
    ("left_wrist", "wrist.L"),
    ("right_hip", "upperleg01.R"),
    ("right_knee", "lowerleg01.R"),
    ("right_ankle", "foot.R"),
    ("left_hip", "upperleg01.L"),
    ("left_knee", "lowerleg01.L"),
    ("left_ankle", "foot.L"),
];

/// Which tracker joints a MakeHuman bone's skin follows, with shares: spine and neck bones
/// next to a tracker joint are split between the joints on either side, so a bend of the
/// chest or neck is shared along the chain instead of creasing at one bone. `None`: follow
/// the bone's parent (fingers, toes, face).
fn bone_joints(bone: &str) -> Option<&'static [(&'static str, f32)]> {
    let side = |l: &'static [(&'static str, f32)], r: &'static [(&'static str, f32)]| {
        if bone.ends_with(".L") {
            Some(l)
        } else {
            Some(r)
        }
    };
    let stem = bone.trim_end_matches(".L").trim_end_matches(".R");
    match stem {
        "root" | "pelvis" | "spine05" | "spine04" => Some(&[("root", 1.0)]),
        "spine03" => Some(&[("root", 0.5), ("chest", 0.5)]),
        "spine02" | "spine01" | "clavicle" | "breast" => Some(&[("chest", 1.0)]),
        "neck01" => Some(&[("chest", 0.5), ("neck", 0.5)]),
        "neck02" | "neck03" | "head" => Some(&[("neck", 1.0)]),
        "shoulder01" => side(
            &[("chest", 0.5), ("left_shoulder", 0.5)],
            &[("chest", 0.5), ("right_shoulder", 0.5)],
        ),
        "upperarm01" | "upperarm02" => side(&[("left_shoulder", 1.0)], &[("right_shoulder", 1.0)]),
        "lowerarm01" | "lowerarm02" => side(&[("left_elbow", 1.0)], &[("right_elbow", 1.0)]),
        "wrist" => side(&[("left_wrist", 1.0)], &[("right_wrist", 1.0)]),
        "upperleg01" | "upperleg02" => side(&[("left_hip", 1.0)], &[("right_hip", 1.0)]),
        "lowerleg01" | "lowerleg02" => side(&[("left_knee", 1.0)], &[("right_knee", 1.0)]),
        "foot" => side(&[("left_ankle", 1.0)], &[("right_ankle", 1.0)]),
        _ => None,
    }
}

/// Reads the MakeHuman files in `dir`.
pub fn load(dir: &Path) -> Result<HumanSource, HumanError> {
    let obj_path = dir.join("base.obj");
    let obj = std::fs::read_to_string(&obj_path).map_err(|e| HumanError::io(&obj_path, e))?;
    let (positions, body_quads) = parse_obj(&obj, &obj_path)?;
    let body_count = body_quads
        .iter()
        .flatten()
        .map(|&i| i as usize + 1)
        .max()
        .unwrap_or(0);
    let skel_path = dir.join("default.mhskel");
    let skel = read_json(&skel_path)?;
    let weights_path = dir.join("default_weights.mhw");
    let weights = read_json(&weights_path)?;

    // Joint centres: the mean of each joint's vertices. Vertices beyond the body (the joint
    // cubes) are appended to the source's vertex list so that targets move them too.
    let mut extra: Vec<u32> = Vec::new();
    let mut remap = |v: u32| -> u32 {
        if (v as usize) < body_count {
            v
        } else {
            let k = extra.iter().position(|&e| e == v).unwrap_or_else(|| {
                extra.push(v);
                extra.len() - 1
            });
            (body_count + k) as u32
        }
    };
    let mut joints = Vec::with_capacity(JOINT_BONES.len());
    for (joint, bone) in JOINT_BONES {
        let head = skel["bones"][bone]["head"]
            .as_str()
            .ok_or_else(|| HumanError::format(&skel_path, format!("bones.{bone}.head: missing")))?;
        let list = skel["joints"][head]
            .as_array()
            .ok_or_else(|| HumanError::format(&skel_path, format!("joints.{head}: missing")))?;
        let mut vertices = Vec::with_capacity(list.len());
        for v in list {
            let v = v
                .as_u64()
                .filter(|&v| (v as usize) < positions.len())
                .ok_or_else(|| {
                    HumanError::format(&skel_path, format!("joints.{head}: {v} is no vertex"))
                })?;
            vertices.push(remap(v as u32));
        }
        if vertices.is_empty() {
            return Err(HumanError::format(
                &skel_path,
                format!("joints.{head}: no vertices"),
            ));
        }
        joints.push((joint.to_string(), vertices));
    }
    let mut all_positions: Vec<[f32; 3]> = positions[..body_count].to_vec();
    all_positions.extend(extra.iter().map(|&v| positions[v as usize]));

    let skin = collapse_weights(&skel, &weights, &weights_path, body_count)?;

    let mut targets = Vec::new();
    let targets_dir = dir.join("targets");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&targets_dir)
        .map_err(|e| HumanError::io(&targets_dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "target"))
        .collect();
    names.sort();
    for path in names {
        let text = std::fs::read_to_string(&path).map_err(|e| HumanError::io(&path, e))?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut deltas = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let bad =
                || HumanError::format(&path, format!("line {}: expected INDEX DX DY DZ", n + 1));
            let mut it = line.split_whitespace();
            let index: usize = it.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let mut d = [0f32; 3];
            for c in &mut d {
                *c = it.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            }
            if index < body_count {
                deltas.push((index as u32, d));
            } else if let Some(k) = extra.iter().position(|&e| e as usize == index) {
                deltas.push(((body_count + k) as u32, d));
            }
        }
        targets.push(Target { name, deltas });
    }
    Ok(HumanSource {
        positions: all_positions,
        body_count,
        quads: body_quads,
        joints,
        skin,
        targets,
    })
}

fn read_json(path: &Path) -> Result<serde_json::Value, HumanError> {
    let text = std::fs::read_to_string(path).map_err(|e| HumanError::io(path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| HumanError::format(path, format!("line {}: not JSON: {e}", e.line())))
}

/// All vertex positions and the `body` group's quads (0-based).
type Obj = (Vec<[f32; 3]>, Vec<[u32; 4]>);

fn parse_obj(text: &str, path: &Path) -> Result<Obj, HumanError> {
    let mut positions = Vec::new();
    let mut quads = Vec::new();
    let mut in_body = false;
    for (n, line) in text.lines().enumerate() {
        let bad = |what: &str| HumanError::format(path, format!("line {}: {what}", n + 1));
        if let Some(rest) = line.strip_prefix("v ") {
            let mut p = [0f32; 3];
            let mut it = rest.split_whitespace();
            for c in &mut p {
                *c = it
                    .next()
                    .and_then(|t| t.parse().ok())
                    .ok_or_else(|| bad("expected v X Y Z"))?;
            }
            positions.push(p);
        } else if let Some(rest) = line.strip_prefix("g ") {
            in_body = rest.trim() == "body";
        } else if let (true, Some(rest)) = (in_body, line.strip_prefix("f ")) {
            let idx: Vec<u32> = rest
                .split_whitespace()
                .map(|t| t.split('/').next().and_then(|i| i.parse::<u32>().ok()))
                .collect::<Option<_>>()
                .ok_or_else(|| bad("expected f V/VT ..."))?;
            match *idx.as_slice() {
                [a, b, c, d] if a > 0 && b > 0 && c > 0 && d > 0 => {
                    quads.push([a - 1, b - 1, c - 1, d - 1])
                }
                [a, b, c] if a > 0 && b > 0 && c > 0 => quads.push([a - 1, b - 1, c - 1, c - 1]),
                _ => return Err(bad("a body face must have 3 or 4 vertices, 1-based")),
            }
        }
    }
    if quads.is_empty() {
        return Err(HumanError::format(
            path,
            "no faces in a `g body` group".into(),
        ));
    }
    if quads
        .iter()
        .flatten()
        .any(|&i| i as usize >= positions.len())
    {
        return Err(HumanError::format(
            path,
            "a body face names a vertex that does not exist".into(),
        ));
    }
    Ok((positions, quads))
}

/// Per body vertex, its weights over the tracker's joints (up to four, summing to one).
fn collapse_weights(
    skel: &serde_json::Value,
    weights: &serde_json::Value,
    path: &Path,
    body_count: usize,
) -> Result<Vec<[(u8, f32); 4]>, HumanError> {
    let joint_index: HashMap<&str, u8> = TRACKER_JOINTS
        .iter()
        .enumerate()
        .map(|(i, &n)| (n, i as u8))
        .collect();
    let bones = skel["bones"].as_object();
    // A bone without a mapping follows its nearest mapped ancestor.
    let shares_of = |bone: &str| -> &'static [(&'static str, f32)] {
        let mut b = bone.to_string();
        for _ in 0..64 {
            if let Some(s) = bone_joints(&b) {
                return s;
            }
            match bones
                .and_then(|m| m.get(&b))
                .and_then(|v| v["parent"].as_str())
            {
                Some(p) => b = p.to_string(),
                None => break,
            }
        }
        &[("root", 1.0)]
    };
    let mut acc = vec![[0f32; TRACKER_JOINTS.len()]; body_count];
    let table = weights["weights"]
        .as_object()
        .ok_or_else(|| HumanError::format(path, "no `weights` object".into()))?;
    for (bone, list) in table {
        let shares = shares_of(bone);
        for entry in list.as_array().into_iter().flatten() {
            let (Some(v), Some(w)) = (entry[0].as_u64(), entry[1].as_f64()) else {
                return Err(HumanError::format(
                    path,
                    format!("weights.{bone}: expected [vertex, weight]"),
                ));
            };
            let Some(row) = acc.get_mut(v as usize) else {
                continue;
            };
            for &(joint, share) in shares {
                if let Some(&j) = joint_index.get(joint) {
                    row[j as usize] += w as f32 * share;
                }
            }
        }
    }
    Ok(acc.iter().map(|row| top_four(row)).collect())
}

/// The four largest weights of `row`, renormalised (all to the root if `row` is empty).
fn top_four(row: &[f32]) -> [(u8, f32); 4] {
    let mut order: Vec<usize> = (0..row.len()).collect();
    order.sort_by(|&a, &b| row[b].total_cmp(&row[a]));
    let mut out = [(0u8, 0f32); 4];
    let mut sum = 0.0;
    for (k, &j) in order.iter().take(4).enumerate() {
        out[k] = (j as u8, row[j].max(0.0));
        sum += out[k].1;
    }
    if sum <= 0.0 {
        return [(0, 1.0), (0, 0.0), (0, 0.0), (0, 0.0)];
    }
    for o in &mut out {
        o.1 /= sum;
    }
    out
}
