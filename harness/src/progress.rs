//! A run's progress, counted in simulated seconds driven, out of the
//! seconds its episodes are expected to drive.
//!
//! Counting finished episodes alone, a learned driver's run said nothing
//! useful for its first hour: its episodes start longest first, 32 at a
//! time, and most run to their timeouts of several simulated minutes, so
//! the log read "0.0 episodes/s" with ETAs of 15–56 hours for a run of
//! about 3.5. Counting the time budget (the sum of the timeouts), with an
//! episode that ends early crediting what it left undriven at once, the
//! ETA of a driver that often crashes early read half of what the run
//! took: the early ends made the rate look high, and what was left were
//! the episodes that run to their timeouts.
//!
//! So the meter counts only what is driven, which wall time follows, and
//! its length is what the run is expected to drive in all: what it has
//! driven, plus, for each episode under way and each not started, the
//! share of its budget it is expected to drive from where it stands: how
//! much further its twins went, the same episode in the repetitions its
//! results file held before the run, where one got that far
//! ([`crate::twins`]); otherwise what episodes drive from there
//! ([`crate::survival`], Kaplan–Meier over the shares driven so far). The
//! length shrinks as episodes end early; once every episode has ended it
//! is what was driven.
//!
//! Twins are read only from before the run: within a run the twins that
//! finish first are the ones that ended early, the bias the pooled
//! estimate's censoring exists to avoid (replayed as one `--reps 3` run,
//! they made the estimate no better and in places a few points worse).

use std::collections::BTreeMap;
use std::sync::Mutex;

use meter::Meter;

use crate::episode::RunError;
use crate::judge::End;
use crate::record::{EpisodeKey, EpisodeRecord};
use crate::runner::{Run, Underway};
use crate::survival::Survival;
use crate::twins::Twins;

/// The meter and tallies of one run; feed it through
/// [`Progress::underway`] (`Run::on_underway`) and [`Progress::done`]
/// (`Run::on_done`).
pub struct Progress {
    meter: Meter,
    /// Episodes to run.
    todo: usize,
    state: Mutex<Counted>,
}

/// What has been counted so far, as a snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Simulated seconds driven.
    pub driven_s: f64,
    /// Simulated seconds the run is expected to drive in all (the meter's
    /// length).
    pub expected_s: f64,
    /// Episodes finished.
    pub episodes: usize,
    /// Of them, successes.
    pub successes: usize,
}

/// The counts behind a [`State`].
#[derive(Default)]
struct Counted {
    state: State,
    /// Episodes not started yet, with their budgets.
    unstarted: BTreeMap<EpisodeKey, f64>,
    /// Episodes under way: (simulated time, timeout) of each.
    under_way: BTreeMap<EpisodeKey, (f64, f64)>,
    /// The share of its budget each episode that ended before its
    /// timeout drove …
    ended: Vec<f64>,
    /// … and how many ran to their timeouts (a share of 1 each).
    timeouts: usize,
    /// The shares of the episodes recorded before the run, by route,
    /// weather and traffic.
    twins: Twins,
}

impl Counted {
    /// A finished episode's share of its budget, as evidence; returns it.
    fn observe(&mut self, rec: &EpisodeRecord) -> f64 {
        if rec.end == End::Timeout {
            self.timeouts += 1;
            1.0
        } else {
            let x = share(rec.time_s, rec.timeout_s).min(1.0);
            self.ended.push(x);
            x
        }
    }
}

impl Progress {
    /// A meter on stderr (a bar on a terminal, lines in a log) labelled
    /// `label` over the episodes of `run` not yet recorded.
    pub fn new(label: &str, run: &Run) -> Result<Self, RunError> {
        // `with_meter` gives the meter its length (the budgets' sum).
        let meter = Meter::new(label, 0, "sim-s");
        Ok(Self::with_meter(meter, run.budgets()?).knowing(&run.results.records))
    }

    /// The same, with the episodes `earlier` runs recorded as evidence of
    /// how much of their budgets episodes drive: a resumed run's ETA is
    /// then good from its first line (they count neither as driven nor as
    /// episodes of this run).
    pub fn knowing(self, earlier: &[EpisodeRecord]) -> Self {
        let mut c = self.lock();
        for rec in earlier {
            let x = c.observe(rec);
            c.twins.observe(&rec.spec.key, x);
        }
        self.show(&mut c);
        drop(c);
        self
    }

    /// The same over `meter`, for the episodes `budgets` names, each with
    /// its timeout ([`Run::budgets`]).
    pub fn with_meter(meter: Meter, budgets: Vec<(EpisodeKey, f64)>) -> Self {
        let todo = budgets.len();
        let mut counted = Counted::default();
        counted.state.expected_s = budgets.iter().map(|(_, b)| b).sum();
        counted.unstarted = budgets.into_iter().collect();
        meter.set_length(Self::length(counted.state.expected_s));
        Self {
            meter,
            todo,
            state: Mutex::new(counted),
        }
    }

    /// A meter's length (or position) for `s` simulated seconds: rounded,
    /// so that the last line reads the whole of what was driven.
    pub fn length(s: f64) -> u64 {
        s.max(0.0).round() as u64
    }

    /// The episodes under way after a round, each with how far it has
    /// driven.
    pub fn underway(&self, episodes: &[Underway<'_>]) {
        let mut c = self.lock();
        for e in episodes {
            let was = match c.under_way.get_mut(e.key) {
                Some(v) => std::mem::replace(v, (e.time_s, e.timeout_s)).0,
                None => {
                    c.unstarted.remove(e.key);
                    c.under_way.insert(e.key.clone(), (e.time_s, e.timeout_s));
                    0.0
                }
            };
            c.state.driven_s += e.time_s - was;
        }
        self.show(&mut c);
    }

    /// An episode finished: the tallies, and what it drove since it was
    /// last seen under way.
    pub fn done(&self, rec: &EpisodeRecord) {
        let mut c = self.lock();
        let was = c.under_way.remove(&rec.spec.key).map_or(0.0, |(t, _)| t);
        c.unstarted.remove(&rec.spec.key);
        c.state.driven_s += rec.time_s - was;
        c.observe(rec);
        c.state.episodes += 1;
        c.state.successes += usize::from(rec.success);
        self.meter.set_message(format!(
            "{}/{} episodes, success {}/{}",
            c.state.episodes, self.todo, c.state.successes, c.state.episodes
        ));
        self.show(&mut c);
    }

    /// What has been counted so far.
    pub fn state(&self) -> State {
        self.lock().state
    }

    /// Ends the meter (a log gets its last line).
    pub fn finish(&self) {
        self.meter.finish();
    }

    /// Re-estimates the total and moves the meter.
    fn show(&self, c: &mut Counted) {
        c.state.expected_s = self.expected_s(c);
        self.meter.set_position_of(
            Self::length(c.state.driven_s),
            Self::length(c.state.expected_s),
        );
    }

    /// What has been driven, plus what the episodes under way and those
    /// not started are expected to drive: as their twins drove where one
    /// got that far, as all episodes do otherwise.
    fn expected_s(&self, c: &Counted) -> f64 {
        let shares: Vec<f64> = c.under_way.values().map(|&(t, b)| share(t, b)).collect();
        let lasted: Vec<f64> = (shares.iter().copied())
            .chain(std::iter::repeat_n(1.0, c.timeouts))
            .collect();
        let survival = Survival::fit(&c.ended, &lasted);
        let under_way: f64 = (c.under_way.iter().zip(&shares))
            .map(|((key, &(_, b)), &x)| {
                b * (c.twins.rest(key, x)).unwrap_or_else(|| survival.expected_rest(x, 1.0))
            })
            .sum();
        let fresh = survival.expected_rest(0.0, 1.0);
        let unstarted: f64 = (c.unstarted.iter())
            .map(|(key, &b)| b * c.twins.rest(key, 0.0).unwrap_or(fresh))
            .sum();
        c.state.driven_s + under_way + unstarted
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Counted> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The share of its budget `timeout_s` that `time_s` is (a budget of
/// nothing is used up).
fn share(time_s: f64, timeout_s: f64) -> f64 {
    if timeout_s > 0.0 {
        time_s / timeout_s
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::EpisodeSpec;
    use crate::record::fixture;

    /// A run of `n` episodes of 100 s budgets, driven `slots` at a time a
    /// second per round, each ending at its share in `shares`; returns
    /// (driven so far, expected in all) after every round, and the total
    /// really driven.
    fn simulate(shares: &[f64], slots: usize) -> (Vec<(f64, f64)>, f64) {
        let specs: Vec<EpisodeSpec> = (0..shares.len()).map(fixture::spec).collect();
        let p = Progress::with_meter(Meter::hidden(), budgets(&specs));
        let mut live: Vec<(usize, f64)> = Vec::new();
        let (mut next, mut trace) = (0, Vec::new());
        loop {
            while live.len() < slots && next < shares.len() {
                live.push((next, 0.0));
                next += 1;
            }
            if live.is_empty() {
                break;
            }
            for (i, t) in live.iter_mut() {
                *t = (*t + 1.0).min(100.0 * shares[*i]);
            }
            let (ended, going): (Vec<_>, Vec<_>) =
                live.iter().partition(|(i, t)| *t >= 100.0 * shares[*i]);
            let under: Vec<Underway> = going
                .iter()
                .map(|&&(i, t)| Underway {
                    key: &specs[i].key,
                    time_s: t,
                    timeout_s: 100.0,
                })
                .collect();
            p.underway(&under);
            for &&(i, t) in &ended {
                p.done(&fixture::ended(&specs[i], t));
            }
            live.retain(|(i, t)| *t < 100.0 * shares[*i]);
            let s = p.state();
            trace.push((s.driven_s, s.expected_s));
        }
        let total = shares.iter().map(|x| 100.0 * x).sum();
        (trace, total)
    }

    /// Each of `specs` with a budget of 100 s (the fixture's timeout).
    fn budgets(specs: &[EpisodeSpec]) -> Vec<(EpisodeKey, f64)> {
        specs.iter().map(|s| (s.key.clone(), 100.0)).collect()
    }

    /// `spec` in repetition `rep`.
    fn in_rep(mut spec: EpisodeSpec, rep: u32) -> EpisodeSpec {
        spec.key.rep = rep;
        spec
    }

    #[test]
    fn a_resumed_run_starts_from_what_its_folder_recorded() {
        let earlier: Vec<EpisodeRecord> = (4..8)
            .map(|pose| fixture::ended(&fixture::spec(pose), 50.0))
            .collect();
        let specs: Vec<EpisodeSpec> = (0..10).map(|p| in_rep(fixture::spec(p), 1)).collect();
        let p = Progress::with_meter(Meter::hidden(), budgets(&specs)).knowing(&earlier);
        let s = p.state();
        assert_eq!((s.driven_s, s.episodes), (0.0, 0));
        assert!((s.expected_s - 500.0).abs() < 1e-9, "{}", s.expected_s);
    }

    /// The bias twins remove: the episodes that end early finish first,
    /// and pooled with them the ones that stand to their timeouts look
    /// short; their twins in the results file's earlier repetition say
    /// they stand.
    #[test]
    fn an_episode_is_expected_to_drive_as_its_twin_did() {
        // Repetition 0: poses 0 and 1 reached their goals at 10 s, 2 and
        // 3 stood to their 100-s timeouts.
        let earlier: Vec<EpisodeRecord> = (0..4)
            .map(|pose| fixture::ended(&fixture::spec(pose), if pose < 2 { 10.0 } else { 100.0 }))
            .collect();
        let specs: Vec<EpisodeSpec> = (0..4).map(|p| in_rep(fixture::spec(p), 1)).collect();
        // Only the two that stood left to run: all of their budgets
        // (pooled, (0.1 + 0.1 + 1 + 1) / 4 of them: 110 s).
        let p = Progress::with_meter(Meter::hidden(), budgets(&specs[2..])).knowing(&earlier);
        let expected = p.state().expected_s;
        assert!((expected - 200.0).abs() < 1e-9, "{expected}");
        // All four: the first two end early as their twins did, in their
        // first round; pooled, the evidence is then four early ends at 0.1
        // and two timeouts (100 s in all), but the two left have twins
        // that stood.
        let p = Progress::with_meter(Meter::hidden(), budgets(&specs)).knowing(&earlier);
        for spec in &specs[..2] {
            p.done(&fixture::ended(spec, 10.0));
        }
        let s = p.state();
        assert!((s.expected_s - 220.0).abs() < 1e-9, "{}", s.expected_s);
        // Under way past where its only twin ended, the pooled estimate
        // takes over: one at 20 s of a route whose twin ended at 10. Past
        // 0.2 only the two timeouts (and this one) are left, so it drives
        // to its timeout: 100 s (110 if it were still counted unstarted).
        let extra = in_rep(fixture::spec(0), 2);
        let p = Progress::with_meter(Meter::hidden(), budgets(std::slice::from_ref(&extra)))
            .knowing(&earlier);
        p.underway(&[Underway {
            key: &extra.key,
            time_s: 20.0,
            timeout_s: 100.0,
        }]);
        let s = p.state();
        assert!((s.expected_s - 100.0).abs() < 1e-9, "{}", s.expected_s);
    }

    #[test]
    fn the_meter_ends_at_what_was_driven() {
        // 0.005: an episode that ends in its first round, never seen under
        // way.
        let shares = [0.3, 1.0, 0.05, 0.005, 0.7, 1.0, 0.5];
        let (trace, total) = simulate(&shares, 2);
        let (driven, expected) = *trace.last().unwrap();
        assert!((driven - total).abs() < 1e-9, "{driven} vs {total}");
        assert!((expected - total).abs() < 1e-9, "{expected} vs {total}");
        // Driven only grows; the estimate never falls below it.
        assert!(trace.windows(2).all(|w| w[1].0 >= w[0].0));
        assert!(trace.iter().all(|(d, e)| e >= d));
    }

    /// The case that made the budget-counting ETA run half short: half of
    /// the episodes crash in their first seconds, half stand to their
    /// timeouts, mixed in the queue. After a tenth of the run the
    /// estimate of what is left is within 15 % of the truth (counting
    /// budget, it would say half the remaining budget is done).
    #[test]
    fn early_crashes_do_not_make_the_rest_look_short() {
        let shares: Vec<f64> = (0..64)
            .map(|i| if i % 2 == 0 { 0.03 } else { 1.0 })
            .collect();
        let (trace, total) = simulate(&shares, 8);
        let rounds = trace.len();
        for &(driven, expected) in &trace[rounds / 10..rounds * 9 / 10] {
            let left = total - driven;
            let guess = expected - driven;
            assert!(
                (guess - left).abs() <= 0.15 * left,
                "at {driven:.0} s of {total:.0}: {guess:.0} s left estimated, {left:.0} s true"
            );
        }
    }
}
