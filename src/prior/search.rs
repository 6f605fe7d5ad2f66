//! Matching the recent track against the database:
//! (s, j) = argmin Σ_{v=0}^{m−1} ‖Θ_{t−kv} − Θ̃^s_{j−kv}‖ over every clip, scale and frame, with
//! the compared frames k = [`MATCH_STRIDE`] apart (the seed's formula at k = 1) and weighted
//! joint values.
//! Exact branch and bound: each block's sphere bounds every frame its matches compare with, so
//! Σ_v max(0, ‖Θ_{t−v} − centre‖ − radius) bounds their cost from below, and only blocks whose
//! bound beats the best cost so far are searched, starting from the block with the lowest bound
//! and from the previous match moved on a frame. It returns what the full scan returns (ties
//! broken by copy, then frame, in both).

use super::database::{distance, MotionDatabase, MATCH_STRIDE};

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
    bounds: Vec<f32>,
}

impl Searcher {
    /// Scratch for `db`.
    pub fn new(db: &MotionDatabase) -> Self {
        Searcher {
            bounds: vec![0.0; db.blocks.len()],
        }
    }

    /// The best match for `history` (m feature vectors, newest first); `hint` is a frame
    /// likely to be good (the last match moved on), tried first to tighten the bound.
    pub fn best(
        &mut self,
        db: &MotionDatabase,
        history: &[f32],
        hint: Option<(usize, usize)>,
    ) -> Option<Match> {
        let (d, m) = (db.dims, db.match_frames);
        if history.len() < m * d || db.blocks.is_empty() || self.bounds.len() != db.blocks.len() {
            return None;
        }
        for (b, block) in self.bounds.iter_mut().zip(&db.blocks) {
            let centre = &db.centres[block.centre..block.centre + d];
            let mut lb = 0.0f32;
            for v in 0..m {
                lb += (distance(&history[v * d..(v + 1) * d], centre) - block.radius).max(0.0);
            }
            *b = lb;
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
            if copy < db.copies.len() && frame + 1 < db.copies[copy].len && frame >= db.reach() {
                consider(&mut best, copy, frame);
            }
        }
        // The most promising block first, then every block whose bound can still win.
        if let Some((k, _)) = self
            .bounds
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.partial_cmp(b.1).unwrap_or(std::cmp::Ordering::Equal))
        {
            let block = db.blocks[k];
            for j in block.first..block.end {
                consider(&mut best, block.copy, j);
            }
        }
        for (k, block) in db.blocks.iter().enumerate() {
            // `<=` keeps ties: an equal-cost frame earlier in scan order must still win.
            if best.is_some_and(|b| self.bounds[k] > b.cost) {
                continue;
            }
            for j in block.first..block.end {
                consider(&mut best, block.copy, j);
            }
        }
        best
    }
}
