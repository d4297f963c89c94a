//! The step records a flight's figures are drawn from, in bounded memory: every step of a
//! flight up to [`MAX_FIGURE_RECORDS`] steps long, every k-th step of a longer one (k
//! fixed up front from the flight's length), so a long flight's pictures cost no more
//! memory than a 1000 s one's.

use crate::harness::sim::StepRecord;

/// The most records kept for figures: every step of a 1000 s flight at 0.05 s.
pub const MAX_FIGURE_RECORDS: usize = 20_000;

/// The records kept so far; see the module docs.
#[derive(Clone, Debug)]
pub struct FigureRecords {
    stride: usize,
    records: Vec<StepRecord>,
}

impl FigureRecords {
    /// Room for a flight of `steps` plant steps: every `stride()`-th step is kept.
    pub fn for_steps(steps: usize) -> Self {
        let stride = steps.div_ceil(MAX_FIGURE_RECORDS).max(1);
        Self {
            stride,
            records: Vec::with_capacity(steps.div_ceil(stride)),
        }
    }

    /// Every how many steps a record is kept (1 for flights up to
    /// [`MAX_FIGURE_RECORDS`] steps).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// True when step `step`'s record is kept.
    pub fn keeps(&self, step: usize) -> bool {
        step.is_multiple_of(self.stride)
    }

    /// Keeps `r` when its step is one of those kept.
    pub fn observe(&mut self, r: &StepRecord) {
        if self.keeps(r.step) && self.records.len() < MAX_FIGURE_RECORDS {
            self.records.push(*r);
        }
    }

    /// The records kept, in step order.
    pub fn records(&self) -> &[StepRecord] {
        &self.records
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_flights_keep_every_step_and_long_ones_a_bounded_stride() {
        assert_eq!(FigureRecords::for_steps(8000).stride(), 1);
        assert_eq!(FigureRecords::for_steps(MAX_FIGURE_RECORDS).stride(), 1);
        assert_eq!(FigureRecords::for_steps(MAX_FIGURE_RECORDS + 1).stride(), 2);
        let long = FigureRecords::for_steps(1_000_000);
        assert_eq!(long.stride(), 50);
        assert!(long.keeps(0) && long.keeps(50) && !long.keeps(49));
        // Steps 0, 50, …, 999,950: exactly the bound.
        assert_eq!(
            (0..1_000_000).filter(|&i| long.keeps(i)).count(),
            MAX_FIGURE_RECORDS
        );
    }
}
