//! What a policy may do to an observation before its network reads it: subtract a mean,
//! divide by a standard deviation and clip, component by component, in f32 (OpenAI ES's
//! observation normalisation). The numbers are fixed for a policy; where they come from (the
//! running statistics of an evolution's observations) is `eval`'s business.
//!
//! Pure: no I/O. Not here: the statistics (see `eval::ObservationStats`).

/// `z[i] = clamp((x[i] - mean[i]) / std[i], -clip, clip)`, each operation one f32 rounding,
/// in that order: the form ONNX's `Sub`, `Div` and `Clip` compute, so an exported model gives
/// the same inputs to its network.
#[derive(Debug, Clone, PartialEq)]
pub struct InputNormaliser {
    pub mean: Vec<f32>,
    /// Positive and finite in every component.
    pub std: Vec<f32>,
    /// Positive and finite.
    pub clip: f32,
}

impl InputNormaliser {
    /// The normalised `obs` into `out` (cleared first).
    pub fn apply_into(&self, obs: &[f32], out: &mut Vec<f32>) {
        debug_assert_eq!(obs.len(), self.mean.len());
        out.clear();
        out.extend(
            obs.iter()
                .zip(&self.mean)
                .zip(&self.std)
                .map(|((&x, &m), &s)| ((x - m) / s).clamp(-self.clip, self.clip)),
        );
    }

    /// Why these numbers cannot normalise observations of `width` components, if they cannot.
    pub fn fault(&self, width: usize) -> Option<String> {
        if self.mean.len() != width || self.std.len() != width {
            return Some(format!(
                "{} means and {} standard deviations for {width} observation components",
                self.mean.len(),
                self.std.len()
            ));
        }
        if let Some(m) = self.mean.iter().find(|m| !m.is_finite()) {
            return Some(format!("mean {m} is not finite"));
        }
        if let Some(s) = self.std.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Some(format!("standard deviation {s} is not positive and finite"));
        }
        if !(self.clip.is_finite() && self.clip > 0.0) {
            return Some(format!("clip {} is not positive and finite", self.clip));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalising_subtracts_divides_then_clips_each_component() {
        let n = InputNormaliser { mean: vec![1.0, -2.0, 0.0], std: vec![2.0, 0.5, 0.1], clip: 5.0 };
        let mut out = Vec::new();
        n.apply_into(&[3.0, -2.5, 1.0], &mut out);
        assert_eq!(out, vec![1.0, -1.0, 5.0]);
        assert_eq!(n.fault(3), None);
        assert!(n.fault(2).unwrap().contains("for 2 observation components"));
        let zero = InputNormaliser { std: vec![1.0, 0.0, 1.0], ..n };
        assert!(zero.fault(3).unwrap().contains("standard deviation 0"));
    }
}
