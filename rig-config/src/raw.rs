//! The rig file exactly as written: serde structures with loose types (signed integers,
//! strings) so that validation, not the parser, can say what is wrong with a value.

use serde::Deserialize;
use std::collections::BTreeMap;

/// Top level of a rig file.
#[derive(Debug, Deserialize)]
pub(crate) struct RawRig {
    pub rig: RawRigInfo,
    pub volume: RawVolume,
    pub sync: RawSync,
    pub subject: RawSubject,
    #[serde(default)]
    pub tracker: RawTracker,
    #[serde(default)]
    pub prior: RawPrior,
    #[serde(default)]
    pub output: RawOutputs,
    #[serde(default)]
    pub sim: RawSim,
    #[serde(default)]
    pub segmentation: RawSegmentation,
    #[serde(default)]
    pub camera: Vec<RawCamera>,
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawBvh {
    pub unit_scale: f64,
    pub joints: BTreeMap<String, String>,
    pub ignore: Vec<String>,
}

impl Default for RawBvh {
    fn default() -> Self {
        RawBvh {
            unit_scale: 0.01,
            joints: BTreeMap::new(),
            ignore: Vec::new(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawSim {
    pub seed: i64,
    pub noise_sigma: f64,
    pub illumination_drift: f64,
    pub illumination_period_s: f64,
    pub shadows: bool,
    pub jitter_us: i64,
    pub length_perturbation: f64,
    pub radius_perturbation: f64,
    pub drop: Vec<String>,
    pub corrupt: Vec<String>,
    pub stop: Vec<String>,
    pub late: Vec<String>,
    pub skew_us: BTreeMap<String, i64>,
    pub empty_frames: i64,
    pub clothing: RawClothing,
    pub subject: RawSimSubject,
}

/// The simulated subject's body.
#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawSimSubject {
    pub model: String,
    pub build: BTreeMap<String, f64>,
}

impl Default for RawSimSubject {
    fn default() -> Self {
        RawSimSubject {
            model: "mesh".into(),
            build: BTreeMap::new(),
        }
    }
}

/// Clothing colours of the simulated subject, RGB 0–255.
#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawClothing {
    pub shirt: [f64; 3],
    pub trousers: [f64; 3],
    pub skin: [f64; 3],
    pub shoes: [f64; 3],
    pub hair: [f64; 3],
}

impl Default for RawClothing {
    fn default() -> Self {
        // Close to the room's colours on purpose: shirt near the wall paint (150, 150, 145),
        // trousers near the floor tiles.
        RawClothing {
            shirt: [150.0, 152.0, 140.0],
            trousers: [92.0, 90.0, 98.0],
            skin: [196.0, 156.0, 128.0],
            shoes: [52.0, 48.0, 46.0],
            hair: [58.0, 44.0, 34.0],
        }
    }
}

impl Default for RawSim {
    fn default() -> Self {
        RawSim {
            seed: 1,
            noise_sigma: 4.0,
            illumination_drift: 0.04,
            illumination_period_s: 20.0,
            shadows: true,
            jitter_us: 200,
            length_perturbation: 0.05,
            radius_perturbation: 0.15,
            drop: Vec::new(),
            corrupt: Vec::new(),
            stop: Vec::new(),
            late: Vec::new(),
            skew_us: BTreeMap::new(),
            empty_frames: 0,
            clothing: RawClothing::default(),
            subject: RawSimSubject::default(),
        }
    }
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawRigInfo {
    pub name: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawVolume {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawSync {
    pub tolerance_us: i64,
    pub max_missing: i64,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawSubject {
    pub height: f64,
    #[serde(default = "default_true")]
    pub calibrate: bool,
    #[serde(default = "default_template")]
    pub template: String,
    #[serde(default)]
    pub segment: BTreeMap<String, RawSegment>,
    #[serde(default)]
    pub bvh: RawBvh,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawSegment {
    pub length: Option<f64>,
    pub radius: Option<f64>,
    #[serde(default)]
    pub pin: bool,
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawTracker {
    pub max_iterations: i64,
    pub min_views: i64,
    pub budget_ms: Option<f64>,
    pub realtime_priority: i64,
    pub suspect_residual_px: f64,
    pub edge_weight: f64,
    pub twist_min_views: i64,
}

impl Default for RawTracker {
    fn default() -> Self {
        RawTracker {
            max_iterations: 8,
            min_views: 2,
            budget_ms: None,
            realtime_priority: 20,
            suspect_residual_px: 0.0,
            edge_weight: 1.0,
            twist_min_views: 6,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawPrior {
    pub motions: Vec<String>,
    pub weight: f64,
    pub scale_step: f64,
    pub match_frames: i64,
}

impl Default for RawPrior {
    fn default() -> Self {
        RawPrior {
            motions: Vec::new(),
            weight: 0.1,
            scale_step: 0.1,
            match_frames: 5,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawOutput {
    pub sink: String,
}

/// The rig's outputs: one `[output]` table or several `[[output]]` entries.
#[derive(Debug)]
pub(crate) struct RawOutputs {
    pub entries: Vec<RawOutput>,
    /// True when written as `[[output]]` (problems are then located as `output[N].sink`).
    pub listed: bool,
}

impl Default for RawOutputs {
    fn default() -> Self {
        RawOutputs {
            entries: vec![RawOutput::default()],
            listed: false,
        }
    }
}

impl<'de> Deserialize<'de> for RawOutputs {
    // A visitor rather than an untagged enum, so that serde_ignored still sees the keys inside
    // (an untagged enum buffers the content and would hide unknown keys).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = RawOutputs;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an [output] table or [[output]] entries")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<RawOutputs, A::Error> {
                let one =
                    RawOutput::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(RawOutputs {
                    entries: vec![one],
                    listed: false,
                })
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<RawOutputs, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = seq.next_element::<RawOutput>()? {
                    entries.push(entry);
                }
                Ok(RawOutputs {
                    entries,
                    listed: true,
                })
            }
        }
        d.deserialize_any(Visit)
    }
}

impl Default for RawOutput {
    fn default() -> Self {
        RawOutput {
            sink: "stdout".to_string(),
        }
    }
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawCamera {
    pub id: String,
    pub source: String,
    pub width: i64,
    pub height: i64,
    pub fps: f64,
    pub pixel_format: String,
    pub intrinsics: RawIntrinsics,
    pub extrinsics: RawExtrinsics,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawIntrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    #[serde(default)]
    pub k1: f64,
    #[serde(default)]
    pub k2: f64,
    #[serde(default)]
    pub p1: f64,
    #[serde(default)]
    pub p2: f64,
    #[serde(default)]
    pub k3: f64,
    #[serde(default)]
    pub k4: f64,
    #[serde(default)]
    pub k5: f64,
    #[serde(default)]
    pub k6: f64,
    #[serde(default)]
    pub model: Option<String>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct RawExtrinsics {
    pub rotation: [f64; 3],
    pub translation: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(default)]
pub(crate) struct RawSegmentation {
    pub learn_frames: i64,
    pub threshold: f64,
    pub shadow_min_ratio: f64,
    pub min_sigma: f64,
    pub update_rate: f64,
    pub min_blob_area: i64,
    pub level_set_steps: i64,
    pub level_set_nu: f64,
    pub level_set_lambda: f64,
    pub level_set_half_resolution: bool,
    pub edge_threshold: f64,
    pub skin: bool,
    pub skin_cb: [f64; 2],
    pub skin_cr: [f64; 2],
}

impl Default for RawSegmentation {
    fn default() -> Self {
        RawSegmentation {
            learn_frames: 30,
            threshold: 0.0,
            shadow_min_ratio: 0.45,
            min_sigma: 2.5,
            update_rate: 0.01,
            min_blob_area: 150,
            level_set_steps: 10,
            level_set_nu: 2.0,
            level_set_lambda: 0.05,
            level_set_half_resolution: false,
            edge_threshold: 100.0,
            skin: true,
            skin_cb: crate::schema::DEFAULT_SKIN_CB.map(f64::from),
            skin_cr: crate::schema::DEFAULT_SKIN_CR.map(f64::from),
        }
    }
}

fn default_true() -> bool {
    true
}

fn default_template() -> String {
    "makehuman".to_string()
}
