//! Fault specifications for the simulated rig: which frames are dropped or corrupted, which
//! camera stops, written as short strings in the rig file (`[sim]`) or on the command line.
//!
//! - drop: `CAM:A-B` (frames A..=B of camera CAM), `all:A-B` (every camera), `random:P`
//!   (each frame of each camera with probability P, seeded);
//! - corrupt: `CAM:A-B:KIND` with KIND `garbage` (random bytes), `truncate` (a short buffer)
//!   or `error` (the buffer's error flag set);
//! - stop: `CAM:F` (camera CAM delivers nothing from frame F on);
//! - late: `CAM:A-B:MS` or `all:A-B:MS` (frames A..=B are handed over MS milliseconds after
//!   they were due, their timestamps unchanged: a driver or bus that holds frames back).
//!
//! Frame numbers count frame sets at the camera rate from 0.

/// Which cameras a rule applies to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CameraSelector {
    /// Every camera.
    All,
    /// The camera with this id.
    Id(String),
}

impl CameraSelector {
    /// True when the rule applies to the camera `id`.
    pub fn matches(&self, id: &str) -> bool {
        match self {
            CameraSelector::All => true,
            CameraSelector::Id(own) => own == id,
        }
    }
}

/// A rule that drops frames.
#[derive(Debug, Clone, PartialEq)]
pub enum DropRule {
    /// Frames `first..=last` of the selected cameras.
    Window {
        /// Which cameras.
        cameras: CameraSelector,
        /// First dropped frame.
        first: u64,
        /// Last dropped frame (inclusive).
        last: u64,
    },
    /// Each frame of each camera independently with this probability.
    Random {
        /// Probability in [0, 1].
        probability: f64,
    },
}

/// How a corrupted frame is damaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CorruptionKind {
    /// The payload is replaced by random bytes.
    Garbage,
    /// The buffer is delivered short (half its size).
    Truncate,
    /// The buffer's error flag is set (as V4L2's `V4L2_BUF_FLAG_ERROR`).
    ErrorFlag,
}

/// A rule that corrupts frames.
#[derive(Debug, Clone, PartialEq)]
pub struct CorruptRule {
    /// Which cameras.
    pub cameras: CameraSelector,
    /// First corrupted frame.
    pub first: u64,
    /// Last corrupted frame (inclusive).
    pub last: u64,
    /// The damage.
    pub kind: CorruptionKind,
}

/// A camera that stops delivering frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StopRule {
    /// Which camera.
    pub camera: String,
    /// First frame not delivered.
    pub from_frame: u64,
}

/// Frames handed over late: their timestamps are right, their arrival is not.
#[derive(Debug, Clone, PartialEq)]
pub struct LateRule {
    /// Which cameras.
    pub cameras: CameraSelector,
    /// First late frame.
    pub first: u64,
    /// Last late frame (inclusive).
    pub last: u64,
    /// How late, microseconds.
    pub delay_us: u64,
}

/// The longest delay a late rule may ask for, milliseconds.
pub const MAX_LATE_MS: u64 = 10_000;

fn parse_selector(s: &str) -> Result<CameraSelector, String> {
    match s {
        "" => Err("missing camera id".to_string()),
        "all" => Ok(CameraSelector::All),
        id => Ok(CameraSelector::Id(id.to_string())),
    }
}

fn parse_window(s: &str) -> Result<(u64, u64), String> {
    let (a, b) = s
        .split_once('-')
        .ok_or_else(|| format!("expected a frame window FIRST-LAST, got {s:?}"))?;
    let first: u64 = a
        .trim()
        .parse()
        .map_err(|_| format!("bad first frame {a:?}"))?;
    let last: u64 = b
        .trim()
        .parse()
        .map_err(|_| format!("bad last frame {b:?}"))?;
    if last < first {
        return Err(format!("window {first}-{last} ends before it starts"));
    }
    Ok((first, last))
}

/// Parses one drop rule (`cam2:50-80`, `all:100-110`, `random:0.05`).
pub fn parse_drop_rule(spec: &str) -> Result<DropRule, String> {
    let (head, rest) = spec.split_once(':').ok_or_else(|| {
        format!("drop rule {spec:?}: expected CAM:FIRST-LAST, all:FIRST-LAST or random:P")
    })?;
    if head == "random" {
        let p: f64 = rest
            .parse()
            .map_err(|_| format!("drop rule {spec:?}: bad probability {rest:?}"))?;
        if !(0.0..=1.0).contains(&p) {
            return Err(format!(
                "drop rule {spec:?}: probability must be within 0 ... 1"
            ));
        }
        return Ok(DropRule::Random { probability: p });
    }
    let cameras = parse_selector(head).map_err(|e| format!("drop rule {spec:?}: {e}"))?;
    let (first, last) = parse_window(rest).map_err(|e| format!("drop rule {spec:?}: {e}"))?;
    Ok(DropRule::Window {
        cameras,
        first,
        last,
    })
}

/// Parses a comma-separated list of drop rules (the command line's `--drop`).
pub fn parse_drop_list(list: &str) -> Result<Vec<DropRule>, String> {
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(parse_drop_rule)
        .collect()
}

/// Parses one corruption rule (`cam1:40-45:garbage`).
pub fn parse_corrupt_rule(spec: &str) -> Result<CorruptRule, String> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [cam, window, kind] = parts[..] else {
        return Err(format!(
            "corrupt rule {spec:?}: expected CAM:FIRST-LAST:KIND"
        ));
    };
    let cameras = parse_selector(cam).map_err(|e| format!("corrupt rule {spec:?}: {e}"))?;
    let (first, last) = parse_window(window).map_err(|e| format!("corrupt rule {spec:?}: {e}"))?;
    let kind = match kind {
        "garbage" => CorruptionKind::Garbage,
        "truncate" => CorruptionKind::Truncate,
        "error" => CorruptionKind::ErrorFlag,
        other => {
            return Err(format!(
            "corrupt rule {spec:?}: unknown kind {other:?} (expected garbage, truncate or error)"
        ))
        }
    };
    Ok(CorruptRule {
        cameras,
        first,
        last,
        kind,
    })
}

/// Parses one stop rule (`cam3:200`).
pub fn parse_stop_rule(spec: &str) -> Result<StopRule, String> {
    let (cam, frame) = spec
        .split_once(':')
        .ok_or_else(|| format!("stop rule {spec:?}: expected CAM:FRAME"))?;
    if cam.is_empty() || cam == "all" {
        return Err(format!("stop rule {spec:?}: name one camera"));
    }
    let from_frame = frame
        .parse()
        .map_err(|_| format!("stop rule {spec:?}: bad frame {frame:?}"))?;
    Ok(StopRule {
        camera: cam.to_string(),
        from_frame,
    })
}

/// Parses one late rule (`all:150-150:40`: frame 150 of every camera 40 ms late).
pub fn parse_late_rule(spec: &str) -> Result<LateRule, String> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [cam, window, ms] = parts[..] else {
        return Err(format!(
            "late rule {spec:?}: expected CAM:FIRST-LAST:MILLISECONDS"
        ));
    };
    let cameras = parse_selector(cam).map_err(|e| format!("late rule {spec:?}: {e}"))?;
    let (first, last) = parse_window(window).map_err(|e| format!("late rule {spec:?}: {e}"))?;
    let delay_ms: u64 = ms
        .trim()
        .parse()
        .map_err(|_| format!("late rule {spec:?}: bad delay {ms:?} (whole milliseconds)"))?;
    if delay_ms > MAX_LATE_MS {
        return Err(format!(
            "late rule {spec:?}: at most {MAX_LATE_MS} ms (a longer silence is a stop)"
        ));
    }
    Ok(LateRule {
        cameras,
        first,
        last,
        delay_us: delay_ms * 1000,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_forms() {
        assert_eq!(
            parse_drop_rule("cam2:50-80").unwrap(),
            DropRule::Window {
                cameras: CameraSelector::Id("cam2".into()),
                first: 50,
                last: 80
            }
        );
        assert_eq!(
            parse_drop_rule("all:100-110").unwrap(),
            DropRule::Window {
                cameras: CameraSelector::All,
                first: 100,
                last: 110
            }
        );
        assert_eq!(
            parse_drop_rule("random:0.05").unwrap(),
            DropRule::Random { probability: 0.05 }
        );
        assert_eq!(parse_drop_list("all:60-70, cam1:5-6").unwrap().len(), 2);
        assert!(parse_drop_rule("cam2:80-50").is_err());
        assert!(parse_drop_rule("random:1.5").is_err());
        assert_eq!(
            parse_corrupt_rule("cam1:40-45:truncate").unwrap().kind,
            CorruptionKind::Truncate
        );
        assert!(parse_corrupt_rule("cam1:40-45:melted").is_err());
        assert_eq!(parse_stop_rule("cam3:200").unwrap().from_frame, 200);
        let late = parse_late_rule("all:150-152:40").unwrap();
        assert_eq!((late.first, late.last, late.delay_us), (150, 152, 40_000));
        assert!(parse_late_rule("all:150-152").is_err());
        assert!(parse_late_rule("all:150-152:forty").is_err());
        assert!(parse_late_rule("all:150-152:60000").is_err());
    }
}
