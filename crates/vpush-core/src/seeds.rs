//! Seed ranges with checked arithmetic.
//!
//! A run over "N scenes from seed S" must not wrap past `u64::MAX` (in a release build `S + N` would wrap
//! silently and evaluate nothing), must not collect billions of seeds up front, and a shard `i/n` must be a
//! part of the range that the other shards do not overlap.

use crate::CoreError;

/// The seeds `start, start + 1, ..., start + count - 1`; built only when the last one fits in `u64`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedRange {
    start: u64,
    count: u64,
}

impl SeedRange {
    /// `count` seeds from `start`; an empty range or one that passes `u64::MAX` is an error.
    pub fn new(start: u64, count: u64) -> Result<Self, CoreError> {
        if count == 0 {
            return Err(CoreError::Seeds(
                "the number of seeds must be at least 1".into(),
            ));
        }
        start.checked_add(count - 1).ok_or_else(|| {
            CoreError::Seeds(format!(
                "{count} seeds from {start} pass the largest seed {}",
                u64::MAX
            ))
        })?;
        Ok(Self { start, count })
    }

    /// `count` seeds from `start`, and at most `max` of them (a budget: what one run can hold or finish).
    pub fn bounded(start: u64, count: u64, max: u64, what: &str) -> Result<Self, CoreError> {
        if count > max {
            return Err(CoreError::Seeds(format!(
                "{count} {what} is more than the {max} one run takes; split the work with shards or smaller runs"
            )));
        }
        Self::new(start, count)
    }

    /// The first seed.
    pub fn start(&self) -> u64 {
        self.start
    }

    /// The last seed (inclusive).
    pub fn last(&self) -> u64 {
        self.start + (self.count - 1)
    }

    /// How many seeds.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// `[first, last + 1)` when `last + 1` fits, as the dataset headers record it; `last` saturates otherwise.
    pub fn half_open(&self) -> [u64; 2] {
        [self.start, self.last().saturating_add(1)]
    }

    /// The seeds, lazily.
    pub fn iter(&self) -> impl Iterator<Item = u64> + Clone {
        let start = self.start;
        (0..self.count).map(move |i| start + i)
    }

    /// Shard `index` of `count` (`index < count`): the `index`-th of `count` contiguous, disjoint parts that
    /// together cover the range. A shard may be empty when there are more shards than seeds: `None` then.
    pub fn shard(&self, index: u64, count: u64) -> Result<Option<SeedRange>, CoreError> {
        if count == 0 || index >= count {
            return Err(CoreError::Seeds(format!(
                "shard {index}/{count}: need 0 <= i < n"
            )));
        }
        // In u128, so that count * index cannot overflow.
        let bound = |i: u64| (u128::from(self.count) * u128::from(i) / u128::from(count)) as u64;
        let (lo, hi) = (bound(index), bound(index + 1));
        if lo == hi {
            return Ok(None);
        }
        Ok(Some(Self {
            start: self.start + lo,
            count: hi - lo,
        }))
    }

    /// Seeds as a vector, for runs whose every seed's result is kept anyway (bounded by [`Self::bounded`]).
    pub fn to_vec(&self) -> Vec<u64> {
        self.iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_that_pass_u64_max_are_refused() {
        assert!(SeedRange::new(u64::MAX, 1).is_ok());
        assert!(SeedRange::new(u64::MAX, 2).is_err());
        assert!(SeedRange::new(5, 0).is_err());
        assert_eq!(
            SeedRange::new(u64::MAX, 1).map(|r| r.last()).ok(),
            Some(u64::MAX)
        );
    }

    #[test]
    fn shards_cover_the_range_once_even_at_the_top_of_u64() {
        let range = SeedRange::new(u64::MAX - 9, 10).expect("fits");
        let mut seen = Vec::new();
        for i in 0..3 {
            if let Some(shard) = range.shard(i, 3).expect("valid shard") {
                seen.extend(shard.iter());
            }
        }
        assert_eq!(seen, range.to_vec());
        assert!(range.shard(3, 3).is_err());
        assert_eq!(
            SeedRange::new(0, 2).expect("ok").shard(0, 5).expect("ok"),
            None
        );
    }

    #[test]
    fn bounded_ranges_refuse_counts_beyond_the_budget() {
        let message = SeedRange::bounded(0, 10_000_000_000, 1_000_000, "scenes")
            .expect_err("too many")
            .to_string();
        assert!(message.contains("10000000000 scenes"), "{message}");
    }
}
