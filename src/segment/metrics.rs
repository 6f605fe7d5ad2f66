//! Mask quality against ground truth: precision, recall, F1.

/// Pixel counts of a mask compared with the exact ground-truth mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MaskScore {
    /// Foreground in both.
    pub true_positives: u64,
    /// Foreground in the estimate only.
    pub false_positives: u64,
    /// Foreground in the ground truth only.
    pub false_negatives: u64,
}

impl MaskScore {
    /// Compares `estimate` with `truth` (non-zero = foreground).
    pub fn compare(estimate: &[u8], truth: &[u8]) -> Self {
        let mut s = MaskScore::default();
        for (&e, &t) in estimate.iter().zip(truth) {
            match (e != 0, t != 0) {
                (true, true) => s.true_positives += 1,
                (true, false) => s.false_positives += 1,
                (false, true) => s.false_negatives += 1,
                (false, false) => {}
            }
        }
        s
    }

    /// Adds another frame's counts.
    pub fn add(&mut self, other: &MaskScore) {
        self.true_positives += other.true_positives;
        self.false_positives += other.false_positives;
        self.false_negatives += other.false_negatives;
    }

    /// F1 = 2TP / (2TP + FP + FN); 1 when both masks are empty.
    pub fn f1(&self) -> f64 {
        let denom = 2 * self.true_positives + self.false_positives + self.false_negatives;
        if denom == 0 {
            1.0
        } else {
            2.0 * self.true_positives as f64 / denom as f64
        }
    }

    /// TP / (TP + FP).
    pub fn precision(&self) -> f64 {
        let d = self.true_positives + self.false_positives;
        if d == 0 {
            1.0
        } else {
            self.true_positives as f64 / d as f64
        }
    }

    /// TP / (TP + FN).
    pub fn recall(&self) -> f64 {
        let d = self.true_positives + self.false_negatives;
        if d == 0 {
            1.0
        } else {
            self.true_positives as f64 / d as f64
        }
    }
}
