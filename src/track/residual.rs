//! Whether a track still fits its images: the ICP residual (RMS point-to-line distance, pixels)
//! averaged over the last frame sets. A track that has gone wrong (a limb in the wrong place,
//! the body facing backwards) keeps fitting, frame set after frame set, with a residual well
//! above a right one's. One bad frame set (motion blur, a shadow) must not flag the pose, so the
//! average is exponential over about [`RESIDUAL_WINDOW`] frame sets.

/// Frame sets the residual is averaged over (the weight of a new one is 1 / this).
pub const RESIDUAL_WINDOW: f64 = 15.0;

/// The running residual of one track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualWatch {
    /// Above this average the track is suspect, pixels; 0 or less: never.
    limit_px: f64,
    /// The average so far; `None` until the first fit after a (re)start.
    average_px: Option<f64>,
}

impl ResidualWatch {
    /// A watch that calls a track suspect while its average residual is above `limit_px`
    /// (pixels; 0: never).
    pub fn new(limit_px: f64) -> Self {
        ResidualWatch {
            limit_px,
            average_px: None,
        }
    }

    /// Forgets the track (a new one starts: an initialisation, or after losing it).
    pub fn restart(&mut self) {
        self.average_px = None;
    }

    /// Adds one fit's residual (pixels; a non-finite or negative one is ignored) and says
    /// whether the track is now suspect.
    pub fn observe(&mut self, rms_px: f64) -> bool {
        if rms_px.is_finite() && rms_px >= 0.0 {
            self.average_px = Some(match self.average_px {
                Some(a) => a + (rms_px - a) / RESIDUAL_WINDOW,
                None => rms_px,
            });
        }
        self.is_suspect()
    }

    /// True while the average residual is above the limit.
    pub fn is_suspect(&self) -> bool {
        self.limit_px > 0.0 && self.average_px.is_some_and(|a| a > self.limit_px)
    }

    /// The average residual so far, pixels.
    pub fn average_px(&self) -> Option<f64> {
        self.average_px
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bad_fit_is_not_a_bad_track_but_a_run_of_them_is() {
        let mut w = ResidualWatch::new(2.2);
        for _ in 0..30 {
            assert!(!w.observe(1.8));
        }
        assert!(!w.observe(6.0), "one spike: {:?}", w.average_px());
        // A track gone wrong: flagged within a few frame sets, then for as long as it lasts.
        let flagged_after = (1..=30).find(|_| w.observe(2.8)).unwrap();
        assert!(flagged_after <= 15, "flagged after {flagged_after}");
        assert!((0..50).all(|_| w.observe(2.8)));
        // Fitting well again clears it.
        assert!((0..30).any(|_| !w.observe(1.8)));
        assert!(!w.is_suspect());
    }

    #[test]
    fn a_restart_forgets_and_zero_never_flags() {
        let mut w = ResidualWatch::new(2.2);
        assert!(w.observe(5.0));
        w.restart();
        assert_eq!(w.average_px(), None);
        assert!(!w.observe(1.5));
        assert!(!w.observe(f64::NAN) && w.average_px() == Some(1.5));
        let mut never = ResidualWatch::new(0.0);
        assert!(!never.observe(50.0));
    }
}
