//! The original's plateau rules, after dlib's `count_steps_without_decrease`
//! (and its `_robust` variant), which `sam-driving` uses both to cut the
//! learning rate and to stop training early.

/// How many of the most recent values show no confident decrease.
///
/// Walking back from the newest value, a least-squares line is fitted to
/// the last j values; whenever the probability that the series was falling
/// over them is below `p_decrease`, j becomes the count. So the answer is
/// the longest recent stretch over which the values did not clearly fall.
pub fn steps_without_decrease(values: &[f32], p_decrease: f64) -> usize {
    count(values.iter().rev().map(|&v| v as f64), p_decrease)
}

/// The same after ignoring the largest 10 % of values (spikes), as dlib's
/// robust variant does.
pub fn steps_without_decrease_robust(values: &[f32], p_decrease: f64) -> usize {
    if values.is_empty() {
        return 0;
    }
    let mut sorted: Vec<f32> = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    let cut = sorted[((sorted.len() as f64 * 0.9) as usize).min(sorted.len() - 1)];
    count(
        values
            .iter()
            .rev()
            .filter(|&&v| v <= cut)
            .map(|&v| v as f64),
        p_decrease,
    )
}

fn count(newest_first: impl Iterator<Item = f64>, p_decrease: f64) -> usize {
    // x counts backwards in time, so a rising fit over x is a series that
    // fell over time.
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut result = 0;
    for (j, y) in newest_first.enumerate() {
        let x = j as f64;
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        if n > 2.0 {
            let vxx = sxx - sx * sx / n;
            let vxy = sxy - sx * sy / n;
            let vyy = syy - sy * sy / n;
            let slope = vxy / vxx;
            let resid = ((vyy - slope * vxy) / (n - 2.0)).max(0.0);
            let se = (resid / vxx).sqrt();
            let p_fell = if se > 0.0 {
                1.0 - normal_cdf(-slope / se)
            } else if slope > 0.0 {
                1.0
            } else {
                0.0
            };
            if p_fell < p_decrease {
                result = j + 1;
            }
        }
    }
    result
}

/// Standard normal CDF (Abramowitz–Stegun 7.1.26 erf, error < 1.5e-7).
fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let erf = 1.0 - poly * (-x * x).exp();
    if z >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

/// True when both counts exceed `threshold`: the original's test for a
/// plateau (learning rate) and for the end of training (validation).
pub fn plateau(values: &[f32], threshold: usize) -> bool {
    steps_without_decrease(values, 0.51) > threshold
        && steps_without_decrease_robust(values, 0.51) > threshold
}

/// The original's checkpoint choice on a validation history `(step,
/// score)`: the first round after which the scores had not clearly fallen
/// for more than `rounds` rounds, i.e. where early stopping fires (the
/// "stale" point). `None` while it has not fired.
pub fn stale_point(history: &[(u64, f64)], rounds: usize) -> Option<u64> {
    let scores: Vec<f32> = history.iter().map(|v| v.1 as f32).collect();
    (1..=scores.len())
        .find(|&n| plateau(&scores[..n], rounds))
        .map(|n| history[n - 1].0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_point_of_a_scripted_validation_history() {
        // Falls for 6 rounds (best at step 6000), then wobbles above it:
        // early stopping fires a few rounds later, not at the best round.
        let scores = [
            0.30, 0.20, 0.14, 0.11, 0.09, 0.08, 0.085, 0.083, 0.09, 0.088, 0.087, 0.092,
        ];
        let h: Vec<(u64, f64)> = scores
            .iter()
            .enumerate()
            .map(|(k, &v)| (1000 * (k as u64 + 1), v))
            .collect();
        let stale = stale_point(&h, 3).expect("fires");
        assert!(stale > 6000, "after the best round: {stale}");
        // It fires exactly where the prefix first shows a plateau, and a
        // still-falling history never fires.
        let n = h.iter().position(|v| v.0 == stale).unwrap() + 1;
        let f: Vec<f32> = scores.iter().map(|&v| v as f32).collect();
        assert!(plateau(&f[..n], 3) && !plateau(&f[..n - 1], 3));
        assert_eq!(stale_point(&h[..6], 3), None);
    }

    #[test]
    fn falling_series_has_no_plateau() {
        let v: Vec<f32> = (0..2000).map(|i| 10.0 - i as f32 * 0.004).collect();
        assert!(steps_without_decrease(&v, 0.51) < 10);
        assert!(!plateau(&v, 100));
    }

    #[test]
    fn flat_tail_is_counted() {
        // Falls for 1000 steps, then flat for 1000 (with a little wobble).
        let mut v: Vec<f32> = (0..1000).map(|i| 10.0 - i as f32 * 0.005).collect();
        v.extend((0..1000).map(|i| 5.0 + 0.01 * ((i * 7919) % 13) as f32));
        let n = steps_without_decrease(&v, 0.51);
        assert!((800..=1100).contains(&n), "{n}");
        assert!(plateau(&v, 500));
        assert!(!plateau(&v, 1500));
    }

    #[test]
    fn cdf_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.96) - 0.975).abs() < 1e-4);
        assert!((normal_cdf(-1.0) - 0.158_655).abs() < 1e-5);
    }
}
