//! Matching the recent track against the database:
//! (s, j) = argmin Σ_{v=0}^{m−1} ‖Θ_{t−kv} − Θ̃^s_{j−kv}‖ over every clip, scale and frame, with
//! the compared frames k = [`MATCH_STRIDE`] apart (the seed's formula at k = 1) and weighted
//! joint values.
//! Exact bound-and-prune: the triangle inequality through a few pivot poses bounds every
//! candidate's cost from below, and only candidates whose bound can beat the best cost so far
//! are costed, starting from the previous match moved on a frame and from the candidate with
//! the lowest bound. It returns what the full scan returns (ties broken by copy, then frame, in
//! both).

use super::database::{distance, MotionDatabase, MATCH_STRIDE, PIVOTS};
use multiversion::multiversion;

/// A match: frame `frame` of copy `copy`, with its cost (radians, summed over m frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// The scaled copy.
    pub copy: usize,
    /// The frame the match ends at (aligned with the newest tracked frame).
    pub frame: usize,
    /// Σ_v ‖Θ_{t−v} − Θ̃_{frame−v}‖.
    pub cost: f32,
}

/// `history[v]` is Θ_{t−kv} as a feature vector (`dims` values each, v = 0 newest).
fn cost(db: &MotionDatabase, history: &[f32], copy: usize, frame: usize, bound: f32) -> f32 {
    let (d, m) = (db.dims, db.match_frames);
    let mut c = 0.0f32;
    for v in 0..m {
        c += distance(
            &history[v * d..(v + 1) * d],
            db.feature(copy, frame - v * MATCH_STRIDE),
        );
        if c > bound {
            return c;
        }
    }
    c
}

/// Whether (cost a, copy, frame) orders before b: lower cost, then lower copy, then frame.
fn better(a: &Match, b: &Match) -> bool {
    (a.cost, a.copy, a.frame) < (b.cost, b.copy, b.frame)
}

/// The full scan: every copy and every frame a match can end at (reference for tests and
/// benchmarks).
pub fn full_scan(db: &MotionDatabase, history: &[f32]) -> Option<Match> {
    let m = db.match_frames;
    if history.len() < m * db.dims {
        return None;
    }
    let mut best: Option<Match> = None;
    for (ci, copy) in db.copies.iter().enumerate() {
        for j in db.reach()..copy.len.saturating_sub(1) {
            let c = cost(db, history, ci, j, f32::INFINITY);
            let cand = Match {
                copy: ci,
                frame: j,
                cost: c,
            };
            if best.as_ref().is_none_or(|b| better(&cand, b)) {
                best = Some(cand);
            }
        }
    }
    best
}

/// Scratch space of the search, sized once for a database.
pub struct Searcher {
    /// Lower bound of every candidate's cost in quanta (see
    /// [`MotionDatabase::pivot_scale`]), by frame index over all copies; `i16::MAX` bars a
    /// frame no match can end at. (At most m · 254 otherwise; i16 because SSE2 has a signed
    /// 16-bit minimum and no unsigned one.)
    bounds: Vec<i16>,
    /// ‖Θ_{t−kv} − pivot_p‖ for the current query, quantised like the database's.
    query: Vec<u8>,
    costed: usize,
    truncated: bool,
    /// Every run of [`RUN`] candidates: (copy, first frame).
    runs: Vec<(u32, u32)>,
    /// The same runs as (first frame over all copies, frames).
    spans: Vec<(u32, u32)>,
    run_min: Vec<i16>,
    order: Vec<u32>,
    histogram: Vec<u32>,
}

/// Candidates per run of the ordered scan.
const RUN: usize = 32;
/// Bins of the counting sort over run bounds (the last one collects the barred runs).
const BINS: usize = 2048;

fn bin(bound: i16) -> usize {
    (bound.max(0) as usize).min(BINS - 1)
}

/// Asks the CPU to bring `values[from..to]` into its caches (a hint: no effect elsewhere).
fn prefetch(values: &[f32], from: usize, to: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let to = to.min(values.len());
        // One request per other 64-byte cache line (32 values): the hardware's own prefetcher
        // fills the lines between, and a request per line stalls on the CPU's miss buffers
        // (measured: the search took 0.46 ms with every line, 0.39 ms with every other, 0.56
        // ms with every fourth).
        for i in (from..to).step_by(32) {
            // SAFETY: SSE is part of the x86-64 baseline, so the instruction exists; a prefetch
            // reads nothing and writes nothing, and the address is inside `values`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(values[i..].as_ptr().cast()) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (values, from, to);
}

/// `out[k]` = the smallest of `bounds` over span k (first frame, frames).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn run_minima(bounds: &[i16], spans: &[(u32, u32)], out: &mut [i16]) {
    for (o, &(start, len)) in out.iter_mut().zip(spans) {
        let (start, len) = (start as usize, len as usize);
        let run = bounds.get(start..start + len).unwrap_or(&[]);
        *o = match <&[i16; RUN]>::try_from(run) {
            // A whole run: a fixed-size fold, which vectorises.
            Ok(run) => {
                let mut lanes = [i16::MAX; RUN / 2];
                for (i, lane) in lanes.iter_mut().enumerate() {
                    *lane = run[i].min(run[i + RUN / 2]);
                }
                lanes.iter().copied().fold(i16::MAX, i16::min)
            }
            Err(_) => run.iter().copied().fold(i16::MAX, i16::min),
        };
    }
}

/// How many runs ahead of the one being costed the features are prefetched.
const PREFETCH_AHEAD: usize = 2;

/// Frames per chunk of the bound pass.
const BOUND_CHUNK: usize = 2048;

/// `bounds[f]` = Σ_v (max_p |q_vp − D_p(f − kv)| − 1), saturating at 0 per term, for every
/// frame f from `query` (m × [`PIVOTS`] quantised distances of the compared tracked frames) and
/// `pivot_bytes` ([`PIVOTS`] rows of `frames` quantised distances). Frames before the first
/// match can end at (f < (m − 1)·k) get 0: the caller bars them. One pass per compared frame
/// reads the four pivot rows side by side (a database with fewer pivots has none of this
/// bound: every frame gets 0).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn bound_pass(query: &[u8], pivot_bytes: &[u8], frames: usize, bounds: &mut [i16]) {
    let m = query.len() / PIVOTS;
    let reach = m.saturating_sub(1) * MATCH_STRIDE;
    let bounds = &mut bounds[..frames];
    bounds.fill(0);
    if pivot_bytes.len() != PIVOTS * frames || frames <= reach {
        return;
    }
    let row = |p: usize| &pivot_bytes[p * frames..(p + 1) * frames];
    let absdiff = |q: u8, d: u8| q.saturating_sub(d) | d.saturating_sub(q);
    // Chunks whose bounds and pivot rows stay in the L1 cache across the compared frames: the
    // pass is otherwise memory-bound (the rows are 1.2 MB for the benchmark's database).
    for start in (reach..frames).step_by(BOUND_CHUNK) {
        let n = BOUND_CHUNK.min(frames - start);
        let out = &mut bounds[start..start + n];
        for v in 0..m {
            let shift = v * MATCH_STRIDE;
            let q = &query[v * PIVOTS..(v + 1) * PIVOTS];
            let (q0, q1, q2, q3) = (q[0], q[1], q[2], q[3]);
            // Frame f compares with frame f − shift. Equal lengths, so the indexing below
            // needs no bounds checks and vectorises.
            let at = start - shift;
            let (a, b, c, d) = (
                &row(0)[at..at + n],
                &row(1)[at..at + n],
                &row(2)[at..at + n],
                &row(3)[at..at + n],
            );
            for i in 0..n {
                let mx = absdiff(q0, a[i])
                    .max(absdiff(q1, b[i]))
                    .max(absdiff(q2, c[i]))
                    .max(absdiff(q3, d[i]));
                out[i] += i16::from(mx.saturating_sub(1));
            }
        }
    }
}

/// Most candidates costed exactly per search: the work stays bounded when the bound prunes
/// poorly, which happens when every match is poor (a motion unlike any in the database).
pub const MAX_COSTED: usize = 6144;

impl Searcher {
    /// Scratch for `db`.
    pub fn new(db: &MotionDatabase) -> Self {
        let frames = db.features.len() / db.dims.max(1);
        Searcher {
            bounds: vec![0; frames],
            query: vec![0; db.match_frames * PIVOTS],
            costed: 0,
            truncated: false,
            runs: db
                .copies
                .iter()
                .enumerate()
                .flat_map(|(c, copy)| {
                    (0..copy.len)
                        .step_by(RUN)
                        .map(move |f| (c as u32, f as u32))
                })
                .collect(),
            spans: db
                .copies
                .iter()
                .flat_map(|copy| {
                    (0..copy.len)
                        .step_by(RUN)
                        .map(move |f| ((copy.start + f) as u32, RUN.min(copy.len - f) as u32))
                })
                .collect(),
            run_min: Vec::new(),
            order: Vec::new(),
            histogram: vec![0; BINS],
        }
        .sized()
    }

    /// The best match for `history` (m feature vectors, newest first); `hint` is a frame
    /// likely to be good (the last match moved on), tried first to tighten the bound.
    ///
    /// Exact unless [`MAX_COSTED`] candidates survive the bound (see
    /// [`truncated`](Self::truncated)): every candidate's cost is bounded below by the triangle inequality through the
    /// pivots, Σ_v max_p |‖Θ_{t−kv} − p‖ − ‖Θ̃_{j−kv} − p‖|, computed on byte-quantised
    /// distances for all frames at once (one quantum is taken off each term for the rounding
    /// of both sides, so the bound stays below the true cost), and only candidates whose bound
    /// does not exceed the best cost found are costed.
    pub fn best(
        &mut self,
        db: &MotionDatabase,
        history: &[f32],
        hint: Option<(usize, usize)>,
    ) -> Option<Match> {
        let (d, m) = (db.dims, db.match_frames);
        let frames = db.features.len() / d.max(1);
        let pivots = db.pivots.len() / d.max(1);
        if history.len() < m * d
            || frames == 0
            || self.bounds.len() != frames
            || db.pivot_bytes.len() != pivots * frames
        {
            return None;
        }
        let scale = db.pivot_scale;
        for v in 0..m {
            for p in 0..pivots {
                let q = distance(&history[v * d..(v + 1) * d], &db.pivots[p * d..(p + 1) * d]);
                // Beyond the largest database distance, clamping only lowers the bound.
                self.query[v * PIVOTS + p] = (q * scale).round().clamp(0.0, 255.0) as u8;
            }
        }
        // bounds[f] = Σ_v (max_p |q_vp − D_p(f − kv)| − 1) for a match ending at frame f.
        let reach = db.reach();
        bound_pass(
            &self.query[..m * PIVOTS],
            &db.pivot_bytes,
            frames,
            &mut self.bounds,
        );
        // Frames no match can end at (too near a copy's start, or its last frame) are barred.
        for copy in &db.copies {
            let b = &mut self.bounds[copy.start..copy.start + copy.len];
            let cut = reach.min(b.len());
            b[..cut].fill(i16::MAX);
            if let Some(last) = b.last_mut() {
                *last = i16::MAX;
            }
        }
        let mut best: Option<Match> = None;
        let consider = |best: &mut Option<Match>, copy: usize, frame: usize| {
            let bound = best.map_or(f32::INFINITY, |b| b.cost);
            let c = cost(db, history, copy, frame, bound);
            let cand = Match {
                copy,
                frame,
                cost: c,
            };
            if best.as_ref().is_none_or(|b| better(&cand, b)) {
                *best = Some(cand);
            }
        };
        if let Some((copy, frame)) = hint {
            if copy < db.copies.len() && frame + 1 < db.copies[copy].len && frame >= reach {
                consider(&mut best, copy, frame);
            }
        }
        // The cost limit in quanta, rounded down: a bound at or below it may still win (ties
        // included: an equal-cost frame earlier in scan order must still win).
        let quanta = |best: &Option<Match>| {
            best.map_or(i16::MAX - 1, |b| {
                // A hair of slack against rounding in the product: it only costs more frames.
                (b.cost * scale * (1.0 + 1e-5) + 1e-3)
                    .floor()
                    .clamp(0.0, f32::from(i16::MAX - 1)) as i16
            })
        };
        let mut costed = 0usize;
        self.truncated = false;
        // Runs of RUN candidates, most promising (smallest bound) first, by a counting sort on
        // their smallest bound (a vectorised minimum each); a run whose smallest bound exceeds
        // the best cost so far ends the search, since every later one does too.
        self.histogram.fill(0);
        run_minima(&self.bounds, &self.spans, &mut self.run_min);
        for &lo in &self.run_min {
            self.histogram[bin(lo)] += 1;
        }
        let mut total = 0u32;
        for h in self.histogram.iter_mut() {
            let c = *h;
            *h = total;
            total += c;
        }
        for (k, &lo) in self.run_min.iter().enumerate() {
            let slot = &mut self.histogram[bin(lo)];
            self.order[*slot as usize] = k as u32;
            *slot += 1;
        }
        let mut limit = quanta(&best);
        'runs: for (at, &k) in self.order.iter().enumerate() {
            let k = k as usize;
            if self.run_min[k] > limit {
                break;
            }
            // The next run's features are fetched while this one is costed: the runs lie
            // scattered over the whole database, and each would otherwise wait on memory.
            if let Some(&next) = self.order.get(at + PREFETCH_AHEAD) {
                if self.run_min[next as usize] <= limit {
                    let (start, len) = self.spans[next as usize];
                    let (start, len) = (start as usize, len as usize);
                    prefetch(
                        &db.features,
                        start.saturating_sub(reach) * d,
                        (start + len) * d,
                    );
                }
            }
            let (copy, first) = self.runs[k];
            let (copy, first) = (copy as usize, first as usize);
            let (start, len) = self.spans[k];
            let (start, len) = (start as usize, len as usize);
            for j in 0..len {
                if self.bounds[start + j] <= limit {
                    if costed >= MAX_COSTED {
                        self.truncated = true;
                        break 'runs;
                    }
                    consider(&mut best, copy, first + j);
                    costed += 1;
                    limit = quanta(&best);
                }
            }
        }
        self.costed = costed;
        best
    }

    fn sized(mut self) -> Self {
        self.run_min = vec![i16::MAX; self.runs.len()];
        self.order = vec![0; self.runs.len()];
        self
    }

    /// Candidates whose exact cost the last search computed (the rest were pruned).
    pub fn costed(&self) -> usize {
        self.costed
    }

    /// True when the last search stopped at [`MAX_COSTED`] candidates: its answer is the best
    /// of those, not necessarily the full scan's.
    pub fn truncated(&self) -> bool {
        self.truncated
    }
}
