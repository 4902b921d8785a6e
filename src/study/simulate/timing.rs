//! What the host measured in a study: engine step times in fixed histograms (quantiles without
//! keeping the samples) and the steps over budget. These depend on the host like `elapsed_s`;
//! they merge across shards by adding counts, so a merged study's quantiles are those of all
//! its steps.

use serde::{Deserialize, Serialize};

/// Width of a step-time histogram bin, milliseconds (quantiles are reported to this).
const HISTOGRAM_BIN_MS: f64 = 0.01;
/// Step times above this fall into the histogram's last bin, milliseconds.
const HISTOGRAM_TOP_MS: f64 = 1000.0;
const HISTOGRAM_BINS: usize = (HISTOGRAM_TOP_MS / HISTOGRAM_BIN_MS) as usize + 1;

/// Step times in fixed bins: quantiles to [`HISTOGRAM_BIN_MS`] without keeping the samples.
/// Serialised sparsely, as `[bin, count]` pairs of the bins that are not empty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "Vec<(usize, u64)>", try_from = "Vec<(usize, u64)>")]
pub struct Histogram {
    counts: Vec<u64>,
    total: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: vec![0; HISTOGRAM_BINS],
            total: 0,
        }
    }
}

impl Histogram {
    pub fn add(&mut self, ms: f64) {
        let bin = (ms.max(0.0) / HISTOGRAM_BIN_MS).floor() as usize;
        self.counts[bin.min(HISTOGRAM_BINS - 1)] += 1;
        self.total += 1;
    }

    /// Adds another histogram's counts.
    pub fn merge(&mut self, other: &Self) {
        for (mine, theirs) in self.counts.iter_mut().zip(&other.counts) {
            *mine += theirs;
        }
        self.total += other.total;
    }

    /// The `q` quantile (nearest rank, the bin's centre); `None` when empty.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        let last_rank = self.total.checked_sub(1)?;
        let rank = (last_rank as f64 * q).round() as u64;
        let mut seen = 0;
        let bin = self.counts.iter().position(|&count| {
            seen += count;
            seen > rank
        })?;
        Some((bin as f64 + 0.5) * HISTOGRAM_BIN_MS)
    }
}

impl From<Histogram> for Vec<(usize, u64)> {
    fn from(histogram: Histogram) -> Self {
        let bins = histogram.counts.into_iter().enumerate();
        bins.filter(|&(_, count)| count > 0).collect()
    }
}

impl TryFrom<Vec<(usize, u64)>> for Histogram {
    type Error = String;

    fn try_from(pairs: Vec<(usize, u64)>) -> Result<Self, Self::Error> {
        let mut histogram = Self::default();
        for (bin, count) in pairs {
            let slot = histogram.counts.get_mut(bin).ok_or_else(|| {
                format!(
                    "histogram bin {bin} is past the last, {}",
                    HISTOGRAM_BINS - 1
                )
            })?;
            *slot += count;
            histogram.total += count;
        }
        Ok(histogram)
    }
}

/// The host's measurements over a study's dockings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepTimes {
    /// Vision + control time of every tracked step, milliseconds.
    pub track_ms: Histogram,
    /// Vision + control time of every localising step, milliseconds.
    pub locate_ms: Histogram,
    /// Steps over the engine's budget.
    pub overruns: u64,
    /// The slowest step of any docking, milliseconds.
    pub worst_step_ms: f64,
}

impl StepTimes {
    /// Adds another part of the study's measurements (a shard's).
    pub fn merge(&mut self, other: &Self) {
        self.track_ms.merge(&other.track_ms);
        self.locate_ms.merge(&other.locate_ms);
        self.overruns += other.overruns;
        self.worst_step_ms = self.worst_step_ms.max(other.worst_step_ms);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_nothing_are_absent_not_nan() {
        let mut histogram = Histogram::default();
        assert_eq!(histogram.quantile(0.5), None);
        for ms in [1.0, 2.0, 3.0] {
            histogram.add(ms);
        }
        let near = |value: Option<f64>, expected: f64| {
            value.is_some_and(|v| (v - expected).abs() <= HISTOGRAM_BIN_MS)
        };
        assert!(near(histogram.quantile(0.5), 2.0));
        assert!(near(histogram.quantile(0.99), 3.0));
    }

    #[test]
    fn a_histogram_survives_its_sparse_json_and_merges_by_adding_counts() {
        let mut a = Histogram::default();
        let mut b = Histogram::default();
        [1.0, 1.0, 5.0].iter().for_each(|&ms| a.add(ms));
        [2.0, 2000.0].iter().for_each(|&ms| b.add(ms));
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(json, "[[100,2],[500,1]]");
        let mut back: Histogram = serde_json::from_str(&json).unwrap();
        assert_eq!(back, a);
        back.merge(&b);
        assert_eq!(back.total, 5);
        assert!(serde_json::from_str::<Histogram>("[[100001,1]]").is_err());
    }
}
