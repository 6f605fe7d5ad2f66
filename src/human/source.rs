//! The body as read, before it is built, scaled and rigged: [`HumanSource`], from the
//! MakeHuman files ([`super::makehuman`]) or from the compact asset in the repository
//! ([`HumanSource::from_asset`]), which holds exactly the same data.

use super::HumanError;

/// The tracker's joints, in the humanoid's order: the index a skinning weight names.
pub const TRACKER_JOINTS: [&str; 15] = [
    "root",
    "chest",
    "neck",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
];

/// A build target: displacements of some vertices, decimetres, added times a weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The target's name (its file name without `.target`).
    pub name: String,
    /// (vertex, displacement) pairs.
    pub deltas: Vec<(u32, [f32; 3])>,
}

/// The MakeHuman body: positions in MakeHuman's frame (decimetres, y up, facing +z, the
/// body's left at +x, A pose).
#[derive(Debug, Clone, PartialEq)]
pub struct HumanSource {
    /// Every vertex: the `body` group's first (`body_count` of them), then the vertices that
    /// define joint centres outside it.
    pub positions: Vec<[f32; 3]>,
    /// Vertices of the skin.
    pub body_count: usize,
    /// The skin's faces (a triangle repeats its last vertex).
    pub quads: Vec<[u32; 4]>,
    /// (tracker joint, the vertices whose mean is its centre), per [`super::makehuman::JOINT_BONES`].
    pub joints: Vec<(String, Vec<u32>)>,
    /// Per skin vertex, up to four (index into [`TRACKER_JOINTS`], weight), summing to one.
    pub skin: Vec<[(u8, f32); 4]>,
    /// The build targets.
    pub targets: Vec<Target>,
}

/// The compact asset's first bytes and format version.
const MAGIC: &[u8; 8] = b"RTHUMAN2";

/// Target displacements are stored as i16 multiples of this, decimetres (10 µm at
/// MakeHuman's scale; the largest displacement of the shipped targets is 1.9 dm).
const DELTA_STEP_DM: f32 = 1e-4;

/// The embedded subject: the MakeHuman body, written by `rigtrack make-human-asset`
/// (see `assets/README.md`), CC0.
pub const EMBEDDED_ASSET: &[u8] = include_bytes!("../../assets/makehuman-body.bin");

/// Little-endian reader over the asset's bytes.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], HumanError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| HumanError::Asset(format!("truncated at byte {}", self.at)))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, HumanError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f32(&mut self) -> Result<f32, HumanError> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn u8(&mut self) -> Result<u8, HumanError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, HumanError> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn i16(&mut self) -> Result<i16, HumanError> {
        Ok(self.u16()? as i16)
    }
    fn string(&mut self) -> Result<String, HumanError> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| HumanError::Asset("a name is not UTF-8".into()))
    }
    /// A count that cannot exceed what is left (each item at least `item_bytes` long).
    fn count(&mut self, item_bytes: usize) -> Result<usize, HumanError> {
        let n = self.u32()? as usize;
        if n.saturating_mul(item_bytes) > self.bytes.len() - self.at {
            return Err(HumanError::Asset(format!(
                "a count of {n} runs past the end"
            )));
        }
        Ok(n)
    }
}

impl HumanSource {
    /// The compact binary form (all little-endian): magic, then counts and arrays; vertex
    /// positions as f32 decimetres, face and target vertex indices as u16, weights as u8
    /// joint + u16 (of 65535), displacements as i16 steps of 10⁻⁴ dm. Fails if the body has
    /// more than 65 536 vertices or a displacement beyond ±3.2 dm.
    pub fn to_asset(&self) -> Result<Vec<u8>, HumanError> {
        if self.positions.len() > usize::from(u16::MAX) + 1 {
            return Err(HumanError::Asset(
                "too many vertices for the compact asset".into(),
            ));
        }
        let mut out = Vec::new();
        let u16 = |out: &mut Vec<u8>, v: u16| out.extend_from_slice(&v.to_le_bytes());
        let u32 = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
        let f32 = |out: &mut Vec<u8>, v: f32| out.extend_from_slice(&v.to_le_bytes());
        let string = |out: &mut Vec<u8>, s: &str| {
            out.extend_from_slice(&(s.len() as u32).to_le_bytes());
            out.extend_from_slice(s.as_bytes());
        };
        out.extend_from_slice(MAGIC);
        u32(&mut out, self.positions.len() as u32);
        u32(&mut out, self.body_count as u32);
        for p in &self.positions {
            p.iter().for_each(|&c| f32(&mut out, c));
        }
        u32(&mut out, self.quads.len() as u32);
        for q in &self.quads {
            q.iter().for_each(|&i| u16(&mut out, i as u16));
        }
        u32(&mut out, self.joints.len() as u32);
        for (name, vertices) in &self.joints {
            string(&mut out, name);
            u32(&mut out, vertices.len() as u32);
            vertices.iter().for_each(|&v| u32(&mut out, v));
        }
        for w in &self.skin {
            for &(j, x) in w {
                out.push(j);
                u16(&mut out, (x.clamp(0.0, 1.0) * 65535.0).round() as u16);
            }
        }
        u32(&mut out, self.targets.len() as u32);
        for t in &self.targets {
            string(&mut out, &t.name);
            u32(&mut out, t.deltas.len() as u32);
            for (v, d) in &t.deltas {
                u16(&mut out, *v as u16);
                for &c in d {
                    let q = (c / DELTA_STEP_DM).round();
                    if q.abs() > f32::from(i16::MAX) {
                        return Err(HumanError::Asset(format!(
                            "target {}: a displacement of {c} dm does not fit the asset",
                            t.name
                        )));
                    }
                    u16(&mut out, q as i16 as u16);
                }
            }
        }
        Ok(out)
    }

    /// Reads the compact form [`to_asset`](Self::to_asset) writes.
    pub fn from_asset(bytes: &[u8]) -> Result<Self, HumanError> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(MAGIC.len())? != MAGIC {
            return Err(HumanError::Asset(
                "not a rigtrack human asset (bad magic)".into(),
            ));
        }
        let n = r.count(12)?;
        let body_count = r.u32()? as usize;
        if body_count > n {
            return Err(HumanError::Asset("more skin vertices than vertices".into()));
        }
        let mut positions = Vec::with_capacity(n);
        for _ in 0..n {
            positions.push([r.f32()?, r.f32()?, r.f32()?]);
        }
        let nq = r.count(8)?;
        let mut quads = Vec::with_capacity(nq);
        for _ in 0..nq {
            let mut q = [0u32; 4];
            for i in &mut q {
                *i = u32::from(r.u16()?);
            }
            if q.iter().any(|&i| i as usize >= body_count) {
                return Err(HumanError::Asset(
                    "a face names a vertex outside the skin".into(),
                ));
            }
            quads.push(q);
        }
        let nj = r.count(8)?;
        let mut joints = Vec::with_capacity(nj);
        for _ in 0..nj {
            let name = r.string()?;
            let k = r.count(4)?;
            let mut vs = Vec::with_capacity(k);
            for _ in 0..k {
                let v = r.u32()?;
                if v as usize >= n {
                    return Err(HumanError::Asset(format!("joint {name} names vertex {v}")));
                }
                vs.push(v);
            }
            joints.push((name, vs));
        }
        let mut skin = Vec::with_capacity(body_count);
        for _ in 0..body_count {
            let mut w = [(0u8, 0f32); 4];
            for x in &mut w {
                *x = (r.u8()?, f32::from(r.u16()?) / 65535.0);
                if x.0 as usize >= TRACKER_JOINTS.len() {
                    return Err(HumanError::Asset("a weight names no tracker joint".into()));
                }
            }
            let sum: f32 = w.iter().map(|x| x.1).sum();
            if sum > 0.0 {
                w.iter_mut().for_each(|x| x.1 /= sum);
            } else {
                w[0] = (0, 1.0);
            }
            skin.push(w);
        }
        let nt = r.count(8)?;
        let mut targets = Vec::with_capacity(nt);
        for _ in 0..nt {
            let name = r.string()?;
            let k = r.count(8)?;
            let mut deltas = Vec::with_capacity(k);
            for _ in 0..k {
                let v = u32::from(r.u16()?);
                if v as usize >= n {
                    return Err(HumanError::Asset(format!("target {name} moves vertex {v}")));
                }
                let mut d = [0f32; 3];
                for c in &mut d {
                    *c = f32::from(r.i16()?) * DELTA_STEP_DM;
                }
                deltas.push((v, d));
            }
            targets.push(Target { name, deltas });
        }
        Ok(HumanSource {
            positions,
            body_count,
            quads,
            joints,
            skin,
            targets,
        })
    }

    /// The embedded body (no file is read).
    pub fn embedded() -> Result<Self, HumanError> {
        Self::from_asset(EMBEDDED_ASSET)
    }

    /// Names of the build targets.
    pub fn target_names(&self) -> Vec<&str> {
        self.targets.iter().map(|t| t.name.as_str()).collect()
    }
}
