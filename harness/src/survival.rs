//! How much longer an episode is expected to go on: a Kaplan–Meier
//! estimate, for the progress meter's ETA ([`crate::progress`] fits it to
//! the shares of their time budgets, simulated time / timeout, that the
//! run's episodes drove).
//!
//! The episodes that have ended are not a fair sample of how long an
//! episode lasts: early in a run they are the ones that crashed early,
//! while those that will stand at their start until the timeout are still
//! running. Counting only ended episodes, a run of a driver that often
//! crashes early read an ETA half of what it took. Kaplan–Meier counts an
//! episode still under way as one that lasts *at least* as long as it has
//! so far (right-censored), which removes that bias.

/// The estimate: the chance `S(x)` that an episode outlasts `x`.
#[derive(Clone, Debug, PartialEq)]
pub struct Survival {
    /// `(x, S just after x)` at each `x` where some episode ended, in
    /// increasing `x`; `S` is 1 before the first.
    steps: Vec<(f64, f64)>,
}

impl Survival {
    /// The estimate from where episodes `ended` (before their timeouts)
    /// and where others were last seen still going (`lasted`: episodes
    /// under way, and those that ran to their timeouts).
    pub fn fit(ended: &[f64], lasted: &[f64]) -> Self {
        // (x, ended) sorted by x; at a tie an end comes first, so that an
        // episode seen going there still counts as at risk.
        let mut obs: Vec<(f64, bool)> = ended
            .iter()
            .map(|&x| (x.max(0.0), true))
            .chain(lasted.iter().map(|&x| (x.max(0.0), false)))
            .collect();
        obs.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
        let mut steps = Vec::new();
        let mut s = 1.0;
        let mut i = 0;
        while i < obs.len() {
            let x = obs[i].0;
            let at_risk = obs.len() - i;
            let mut ends = 0;
            while i < obs.len() && obs[i].0 == x {
                ends += usize::from(obs[i].1);
                i += 1;
            }
            if ends > 0 {
                s *= 1.0 - ends as f64 / at_risk as f64;
                steps.push((x, s));
            }
        }
        Self { steps }
    }

    /// `S(x)`: the estimated chance that an episode goes on past `x`.
    pub fn outlasts(&self, x: f64) -> f64 {
        self.steps
            .iter()
            .take_while(|(at, _)| *at <= x)
            .last()
            .map_or(1.0, |(_, s)| *s)
    }

    /// How much longer an episode that has reached `x` is expected to go
    /// on, if it stops at `end` at the latest: `∫ₓᵉⁿᵈ S / S(x)`. Where every
    /// episode seen ended before `x` (`S(x)` = 0), all of `end - x`.
    pub fn expected_rest(&self, x: f64, end: f64) -> f64 {
        if x >= end {
            return 0.0;
        }
        let here = self.outlasts(x);
        if here <= 0.0 {
            return end - x;
        }
        let mut area = 0.0;
        let (mut from, mut s) = (x, here);
        for &(at, after) in self.steps.iter().filter(|(at, _)| *at > x && *at < end) {
            area += s * (at - from);
            (from, s) = (at, after);
        }
        area += s * (end - from);
        area / here
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn with_nothing_seen_an_episode_drives_its_whole_budget() {
        let s = Survival::fit(&[], &[]);
        assert_eq!(s.outlasts(0.3), 1.0);
        assert!(close(s.expected_rest(0.0, 1.0), 1.0));
        assert!(close(s.expected_rest(0.25, 1.0), 0.75));
    }

    #[test]
    fn ended_episodes_alone_give_their_mean_share() {
        // Ends at 0.2 and 0.6, one timeout: mean share (0.2 + 0.6 + 1) / 3.
        let s = Survival::fit(&[0.2, 0.6], &[1.0]);
        assert!(close(s.expected_rest(0.0, 1.0), 1.8 / 3.0));
        assert!(close(s.outlasts(0.2), 2.0 / 3.0));
        assert!(close(s.outlasts(0.1), 1.0));
        // Past 0.6 only the timeout is left: it drives on to the end.
        assert!(close(s.expected_rest(0.7, 1.0), 0.3));
    }

    #[test]
    fn an_episode_under_way_counts_as_lasting_at_least_its_share() {
        // One ended at 0.2; one still driving at 0.6. Counting only the
        // ended one, every episode would last 0.2; with the censored one
        // half last to the end.
        let s = Survival::fit(&[0.2], &[0.6]);
        assert!(close(s.outlasts(0.5), 0.5));
        assert!(close(s.expected_rest(0.0, 1.0), 0.2 + 0.5 * 0.8));
        // The one under way is expected to drive on to its timeout.
        assert!(close(s.expected_rest(0.6, 1.0), 0.4));
    }

    #[test]
    fn a_tie_of_an_end_and_a_censored_share_keeps_the_censored_at_risk() {
        let s = Survival::fit(&[0.5], &[0.5]);
        assert!(close(s.outlasts(0.5), 0.5));
    }

    #[test]
    fn past_every_seen_end_the_rest_is_the_budget_left() {
        let s = Survival::fit(&[0.1, 0.1], &[]);
        assert_eq!(s.outlasts(0.5), 0.0);
        assert!(close(s.expected_rest(0.5, 1.0), 0.5));
    }

    #[test]
    fn the_rest_stops_at_the_end_given() {
        // Half end at 10 s, half go on: from 0, until 40 s, 10 + 0.5 × 30.
        let s = Survival::fit(&[10.0], &[50.0]);
        assert!(close(s.expected_rest(0.0, 40.0), 25.0));
        assert!(close(s.expected_rest(40.0, 40.0), 0.0));
    }
}
