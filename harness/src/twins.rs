//! How much of its budget an episode is expected to drive, read from the
//! same episode in the run's other repetitions: for the progress meter
//! ([`crate::progress`]).
//!
//! The meter's Kaplan–Meier estimate pools every episode, and the queue
//! starts the longest routes first, so the episodes not yet started are
//! unlike those seen: the shorter routes drive a larger share of their
//! budgets (a crash cuts a long route short more often; a short route is
//! more of junctions and starts), and the estimate of what was left came
//! out about a sixth short. Another repetition of the same route, weather
//! and traffic (only the traffic seed differs) is far better evidence: a
//! driver that stands at a start stands there in every repetition, and
//! one that reaches a goal takes about as long. Where the results file
//! holds the earlier repetitions (`--first-rep`, or a resumed run), the
//! twins' shares stand in for the pooled one.

use std::collections::BTreeMap;

use crate::record::EpisodeKey;

/// The shares of their budgets (simulated time / timeout, at most 1) that
/// finished episodes drove, by route, weather and traffic.
#[derive(Clone, Debug, Default)]
pub struct Twins {
    shares: BTreeMap<EpisodeKey, Vec<f64>>,
}

impl Twins {
    /// `key`'s episode, finished, drove `share` of its budget.
    pub fn observe(&mut self, key: &EpisodeKey, share: f64) {
        (self.shares.entry(Self::route(key)).or_default()).push(share.clamp(0.0, 1.0));
    }

    /// The share of its budget `key`'s episode is expected to drive on
    /// from `x`: the mean over its twins that drove past `x` of how much
    /// further they went. `None` where no twin drove past `x` (none
    /// known, or all ended before: this one is not like them).
    pub fn rest(&self, key: &EpisodeKey, x: f64) -> Option<f64> {
        let (n, sum) = (self.shares.get(&Self::route(key))?.iter())
            .filter(|&&s| s > x)
            .fold((0usize, 0.0), |(n, sum), &s| (n + 1, sum + (s - x)));
        (n > 0).then(|| sum / n as f64)
    }

    /// What the twins of `key` share: everything but the repetition.
    fn route(key: &EpisodeKey) -> EpisodeKey {
        EpisodeKey {
            rep: 0,
            ..key.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(pose: usize, rep: u32) -> EpisodeKey {
        EpisodeKey {
            condition: "Training".into(),
            task: "Empty".into(),
            weather: 1,
            pose,
            rep,
        }
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn an_episode_drives_what_its_twins_in_other_repetitions_drove() {
        let mut t = Twins::default();
        t.observe(&key(3, 0), 0.2);
        t.observe(&key(3, 1), 1.0);
        t.observe(&key(4, 0), 0.5);
        assert!(close(t.rest(&key(3, 2), 0.0), 0.6));
        assert!(close(t.rest(&key(4, 2), 0.0), 0.5));
        // Another route has no twin.
        assert_eq!(t.rest(&key(5, 2), 0.0), None);
    }

    #[test]
    fn under_way_only_the_twins_that_drove_further_count() {
        let mut t = Twins::default();
        t.observe(&key(3, 0), 0.2);
        t.observe(&key(3, 1), 1.0);
        // Past 0.3 the twin that crashed at 0.2 says nothing.
        assert!(close(t.rest(&key(3, 2), 0.3), 0.7));
        t.observe(&key(3, 1), 1.7);
        assert!(close(t.rest(&key(3, 2), 0.3), 0.7), "shares cap at 1");
        assert_eq!(t.rest(&key(3, 2), 1.0), None);
    }
}
