//! Control-step wall times, kept for their median and 99th percentile in bounded memory:
//! every time up to [`KEPT_STEP_TIMES`], then a uniform sample of that many (reservoir
//! sampling), so a flight's memory does not grow with its length.

/// The value at quantile `q` ∈ [0, 1] of `values` (sorted in place; nearest rank).
pub fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let idx = ((values.len() as f64 * q).ceil() as usize).clamp(1, values.len()) - 1;
    values[idx]
}

/// The most step times kept: every one of a flight up to this long (55 min at 0.05 s),
/// a uniform sample of the steps past it.
pub const KEPT_STEP_TIMES: usize = 1 << 16;

/// The step times seen so far; see the module docs.
#[derive(Clone, Debug, Default)]
pub struct StepTimes {
    kept: Vec<f64>,
    seen: u64,
    /// splitmix64 state for the reservoir's choices (fixed seed: reports stay repeatable
    /// for the same times).
    rng: u64,
}

impl StepTimes {
    /// No times yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one step's wall time (ms).
    pub fn push(&mut self, ms: f64) {
        self.seen += 1;
        if self.kept.len() < KEPT_STEP_TIMES {
            self.kept.push(ms);
            return;
        }
        // Algorithm R: the n-th time replaces a kept one with probability KEPT / n.
        let j = self.next_random() % self.seen;
        if let Some(slot) = self.kept.get_mut(j as usize) {
            *slot = ms;
        }
    }

    /// Times pushed so far.
    pub fn count(&self) -> u64 {
        self.seen
    }

    /// The time at quantile `q` ∈ [0, 1] (nearest rank) of those kept: exact up to
    /// [`KEPT_STEP_TIMES`] steps, estimated past it; NaN when there are none.
    pub fn quantile(&mut self, q: f64) -> f64 {
        quantile(&mut self.kept, q)
    }

    fn next_random(&mut self) -> u64 {
        self.rng = self.rng.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_runs_are_exact_and_long_ones_stay_bounded_and_close() {
        let mut t = StepTimes::new();
        for i in 1..=100 {
            t.push(f64::from(i));
        }
        assert_eq!((t.quantile(0.5), t.quantile(0.99)), (50.0, 99.0));
        // Four times the kept count of a uniform ramp 0..1: the sample's quantiles stay
        // within a percent of the ramp's.
        let mut long = StepTimes::new();
        let n = 4 * KEPT_STEP_TIMES;
        for i in 0..n {
            long.push(i as f64 / n as f64);
        }
        assert_eq!(long.kept.len(), KEPT_STEP_TIMES);
        assert_eq!(long.count(), n as u64);
        let (median, p99) = (long.quantile(0.5), long.quantile(0.99));
        assert!((median - 0.5).abs() < 0.01, "median {median}");
        assert!((p99 - 0.99).abs() < 0.01, "p99 {p99}");
    }
}
