//! Running statistics of the observations a task's policies saw, from which observation
//! normalisation takes its mean and standard deviation.
//!
//! The sums are f64 and every addition happens in a fixed order (an episode's observations in
//! step order, then episodes in unit order, units in candidate order, generations in turn), so
//! the statistics, and the normaliser they give, are the same bits on any thread or worker
//! count.
//!
//! Pure: no I/O. Not here: applying a normaliser (see `policy::InputNormaliser`).

use crate::policy::InputNormaliser;

/// The smallest variance a normaliser divides by (OpenAI ES's floor): a component that barely
/// varies is not blown up.
pub const VARIANCE_FLOOR: f64 = 1e-2;

/// Count, sums and sums of squares of observations, per component.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationStats {
    pub count: u64,
    pub sum: Vec<f64>,
    pub sum_squares: Vec<f64>,
}

impl ObservationStats {
    /// No observations yet, of `width` components.
    pub fn new(width: usize) -> Self {
        Self { count: 0, sum: vec![0.0; width], sum_squares: vec![0.0; width] }
    }

    pub fn width(&self) -> usize {
        self.sum.len()
    }

    pub fn add(&mut self, obs: &[f32]) {
        debug_assert_eq!(obs.len(), self.width());
        self.count += 1;
        for ((s, q), &x) in self.sum.iter_mut().zip(&mut self.sum_squares).zip(obs) {
            let x = f64::from(x);
            *s += x;
            *q += x * x;
        }
    }

    /// Adds `other`'s observations to these.
    pub fn merge(&mut self, other: &ObservationStats) {
        self.count += other.count;
        for (s, o) in self.sum.iter_mut().zip(&other.sum) {
            *s += o;
        }
        for (q, o) in self.sum_squares.iter_mut().zip(&other.sum_squares) {
            *q += o;
        }
    }

    /// Mean `sum / count` and standard deviation `sqrt(max(sum_squares / count - mean²,
    /// VARIANCE_FLOOR))` per component, computed in f64 and rounded to f32; `None` before any
    /// observation.
    pub fn mean_std(&self) -> Option<(Vec<f32>, Vec<f32>)> {
        if self.count == 0 {
            return None;
        }
        let n = self.count as f64;
        Some(
            self.sum
                .iter()
                .zip(&self.sum_squares)
                .map(|(&s, &q)| {
                    let mean = s / n;
                    let variance = (q / n - mean * mean).max(VARIANCE_FLOOR);
                    (mean as f32, variance.sqrt() as f32)
                })
                .unzip(),
        )
    }

    /// The normaliser these observations give ([`ObservationStats::mean_std`], clipped to
    /// `±clip`); `None` before any observation (policies then read raw observations).
    pub fn normaliser(&self, clip: f32) -> Option<InputNormaliser> {
        self.mean_std().map(|(mean, std)| InputNormaliser { mean, std, clip })
    }

    /// Why these cannot be a task's statistics of `width` components, if they cannot.
    pub fn fault(&self, width: usize) -> Option<String> {
        if self.sum.len() != width || self.sum_squares.len() != width {
            return Some(format!(
                "{} sums and {} sums of squares for {width} observation components",
                self.sum.len(),
                self.sum_squares.len()
            ));
        }
        let finite = self.sum.iter().chain(&self.sum_squares).all(|v| v.is_finite());
        let squares_fit = self.sum_squares.iter().all(|&q| q >= 0.0);
        if !finite
            || !squares_fit
            || (self.count == 0 && self.sum.iter().chain(&self.sum_squares).any(|&v| v != 0.0))
        {
            return Some(
                "sums that no observations give (not finite, negative squares, or none counted)".into(),
            );
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_give_the_mean_and_floored_standard_deviation() {
        let mut stats = ObservationStats::new(2);
        assert_eq!(stats.normaliser(5.0), None);
        for obs in [[1.0, 7.0], [3.0, 7.0]] {
            stats.add(&obs);
        }
        let n = stats.normaliser(5.0).unwrap();
        assert_eq!(n.mean, vec![2.0, 7.0]);
        // Variance 1 in the first component; none in the second, floored to 1e-2.
        assert_eq!(n.std, vec![1.0, 0.1]);
        assert_eq!(n.clip, 5.0);
    }

    #[test]
    fn merging_adds_counts_and_sums() {
        let (mut a, mut b, mut both) =
            (ObservationStats::new(1), ObservationStats::new(1), ObservationStats::new(1));
        a.add(&[1.0]);
        b.add(&[2.0]);
        b.add(&[4.0]);
        for x in [1.0, 2.0, 4.0] {
            both.add(&[x]);
        }
        a.merge(&b);
        assert_eq!(a, both);
        assert_eq!(a.fault(1), None);
        assert!(a.fault(2).is_some());
    }
}
