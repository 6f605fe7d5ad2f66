//! OpenCV FileStorage files, one per camera, as `cv::FileStorage` writes them in YAML
//! (`%YAML:1.0` header, `!!opencv-matrix` maps of `rows`, `cols`, `dt`, `data`), XML
//! (`<opencv_storage>` with `<camera_matrix type_id="opencv-matrix">` elements) or JSON
//! (`{"type_id": "opencv-matrix", ...}`): `camera_matrix` (3 × 3), `distortion_coefficients`
//! (4, 5 or 8; with `fisheye: 1` or a key `fisheye` true, 4 fisheye ones), `rvec` and `tvec`
//! or `R` (3 × 3) and `T`, `image_width` and `image_height`. The camera is named after the
//! file (its name without the extension).

use super::{distortion_from, read, rotation_from_rows, CalibError, ImportedCamera};
use crate::geometry::rotation::rotvec_to_mat3;
use glam::DVec3;
use serde_json::Value;
use std::path::Path;

/// The camera of one FileStorage file.
pub fn read_file(path: &Path) -> Result<ImportedCamera, CalibError> {
    let text = read(path)?;
    let start = text.trim_start();
    let doc = if start.starts_with('<') {
        xml_to_json(path, &text)?
    } else if start.starts_with('{') {
        serde_json::from_str::<Value>(&text).map_err(|e| {
            CalibError::format(
                path,
                format!("line {}", e.line()),
                format!("not valid JSON: {e}"),
            )
        })?
    } else {
        yaml_to_json(path, &text)?
    };
    let matrix = |key: &str, rows: usize, cols: usize| matrix(&doc, path, key, rows, cols);
    let k = matrix("camera_matrix", 3, 3)?.ok_or_else(|| {
        CalibError::format(
            path,
            "camera_matrix",
            "missing (the 3 × 3 intrinsic matrix)",
        )
    })?;
    let dist = matrix("distortion_coefficients", 0, 0)?.unwrap_or_default();
    let fisheye = doc
        .get("fisheye")
        .is_some_and(|f| f.as_bool().unwrap_or(false) || f.as_i64().is_some_and(|i| i != 0));
    let rotation = if let Some(r) = matrix("R", 3, 3)? {
        rotation_from_rows(
            [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            path,
            "R",
        )?
    } else if let Some(r) = matrix("rvec", 3, 1)? {
        let r = DVec3::new(r[0], r[1], r[2]);
        if r.length() > std::f64::consts::PI + 1e-6 {
            return Err(CalibError::format(
                path,
                "rvec",
                "a Rodrigues vector's length is its angle and must be ≤ π",
            ));
        }
        rotvec_to_mat3(r)
    } else {
        return Err(CalibError::format(
            path,
            "rvec",
            "missing: give rvec and tvec, or R and T",
        ));
    };
    let t = matrix("tvec", 3, 1)?
        .or(matrix("T", 3, 1)?)
        .ok_or_else(|| {
            CalibError::format(path, "tvec", "missing: give rvec and tvec, or R and T")
        })?;
    let size = |key: &str| {
        doc.get(key)
            .and_then(Value::as_u64)
            .ok_or_else(|| CalibError::format(path, key, "missing (a whole number of pixels)"))
    };
    Ok(ImportedCamera {
        name: path
            .file_stem()
            .map_or_else(|| "camera".into(), |s| s.to_string_lossy().into_owned()),
        size: (size("image_width")? as u32, size("image_height")? as u32),
        focal: [k[0], k[4], k[2], k[5]],
        distortion: distortion_from(&dist, fisheye, path, "distortion_coefficients")?,
        rotation,
        translation: DVec3::new(t[0], t[1], t[2]),
    })
}

/// The numbers of the opencv-matrix `key` of `doc` (or a plain list), checked against its
/// declared `rows` × `cols` and against `rows` × `cols` when those are not 0; `None` when
/// absent.
pub(crate) fn matrix(
    doc: &Value,
    path: &Path,
    key: &str,
    rows: usize,
    cols: usize,
) -> Result<Option<Vec<f64>>, CalibError> {
    let Some(v) = doc.get(key) else {
        return Ok(None);
    };
    let data = v.get("data").unwrap_or(v);
    let list: Vec<f64> = data
        .as_array()
        .ok_or_else(|| {
            CalibError::format(path, key, "expected an opencv-matrix (rows, cols, data)")
        })?
        .iter()
        .map(|x| {
            x.as_f64().ok_or_else(|| {
                CalibError::format(
                    path,
                    key,
                    "matrix data must be finite numbers (got text, NaN or an infinity)",
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let declared = (
        v.get("rows").and_then(Value::as_u64),
        v.get("cols").and_then(Value::as_u64),
    );
    if let (Some(r), Some(c)) = declared {
        if (r * c) as usize != list.len() {
            return Err(CalibError::format(
                path,
                key,
                format!("rows × cols = {r} × {c} but {} numbers in data", list.len()),
            ));
        }
    }
    if rows * cols > 0 && list.len() != rows * cols {
        return Err(CalibError::format(
            path,
            key,
            format!(
                "expected {rows} × {cols} = {} numbers (got {})",
                rows * cols,
                list.len()
            ),
        ));
    }
    if list.iter().any(|x| !x.is_finite()) {
        return Err(CalibError::format(
            path,
            key,
            "matrix data must be finite numbers",
        ));
    }
    Ok(Some(list))
}

/// A FileStorage YAML document as JSON values: the `%YAML:1.0` directive (which YAML 1.2
/// parsers refuse) and the `!!opencv-matrix` tags are dropped first.
pub(crate) fn yaml_to_json(path: &Path, text: &str) -> Result<Value, CalibError> {
    let cleaned: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("%YAML"))
        .map(|l| {
            l.replace("!!opencv-matrix", "")
                .replace("!!opencv-nd-matrix", "")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let docs = yaml_rust2::YamlLoader::load_from_str(&cleaned).map_err(|e| {
        CalibError::format(
            path,
            format!(
                "line {}",
                e.marker().line() + usize::from(text.starts_with("%YAML"))
            ),
            format!("not valid YAML: {}", e.info()),
        )
    })?;
    let doc = docs
        .into_iter()
        .next()
        .ok_or_else(|| CalibError::format(path, "(file)", "empty document"))?;
    Ok(to_json(doc))
}

/// A FileStorage XML document as JSON values: each child of `<opencv_storage>` a number, a
/// string, or (with children: `rows`, `cols`, `dt`, `data`) an object whose `data` is the
/// whitespace-separated numbers.
fn xml_to_json(path: &Path, text: &str) -> Result<Value, CalibError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut root = serde_json::Map::new();
    // The open elements below <opencv_storage>: (name, its text, its child values).
    let mut stack: Vec<(String, String, serde_json::Map<String, Value>)> = Vec::new();
    let mut inside = false;
    let line = |pos: u64| {
        text[..(pos as usize).min(text.len())]
            .lines()
            .count()
            .max(1)
    };
    loop {
        let event = reader.read_event().map_err(|e| {
            CalibError::format(
                path,
                format!("line {}", line(reader.buffer_position())),
                format!("not valid XML: {e}"),
            )
        })?;
        match event {
            Event::Start(e) => {
                let name = e.name().as_ref().to_string();
                if !inside {
                    inside = name == "opencv_storage";
                    continue;
                }
                stack.push((name, String::new(), serde_json::Map::new()));
            }
            Event::Text(t) => {
                if let Some(top) = stack.last_mut() {
                    top.1 += t.as_ref();
                }
            }
            Event::End(_) => {
                let Some((name, body, children)) = stack.pop() else {
                    inside = false;
                    continue;
                };
                let value = if children.is_empty() {
                    leaf(&name, &body)
                } else {
                    Value::Object(children)
                };
                match stack.last_mut() {
                    Some(parent) => {
                        parent.2.insert(name, value);
                    }
                    None => {
                        root.insert(name, value);
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if root.is_empty() {
        return Err(CalibError::format(
            path,
            "opencv_storage",
            "no <opencv_storage> document with values",
        ));
    }
    Ok(Value::Object(root))
}

/// An XML leaf's value: `data` as its list of numbers, a single number, or the text.
fn leaf(name: &str, body: &str) -> Value {
    let number = |w: &str| {
        w.parse::<f64>()
            .ok()
            .and_then(serde_json::Number::from_f64)
            .map_or(Value::Null, Value::Number)
    };
    let words: Vec<&str> = body.split_whitespace().collect();
    if name == "data" {
        return Value::Array(words.iter().map(|w| number(w)).collect());
    }
    match words[..] {
        [w] if w.parse::<i64>().is_ok() => Value::from(w.parse::<i64>().unwrap_or(0)),
        [w] if w.parse::<f64>().is_ok() => number(w),
        _ => Value::String(body.trim().to_string()),
    }
}

fn to_json(y: yaml_rust2::Yaml) -> Value {
    use yaml_rust2::Yaml;
    match y {
        Yaml::Real(s) => s.parse::<f64>().map_or(Value::Null, |v| {
            serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
        }),
        Yaml::Integer(i) => Value::from(i),
        Yaml::String(s) => Value::String(s),
        Yaml::Boolean(b) => Value::Bool(b),
        Yaml::Array(a) => Value::Array(a.into_iter().map(to_json).collect()),
        Yaml::Hash(h) => Value::Object(
            h.into_iter()
                .filter_map(|(k, v)| {
                    let key = match k {
                        Yaml::String(s) => s,
                        Yaml::Integer(i) => i.to_string(),
                        _ => return None,
                    };
                    Some((key, to_json(v)))
                })
                .collect(),
        ),
        _ => Value::Null,
    }
}
