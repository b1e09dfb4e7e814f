//! A run's progress, counted in simulated seconds of its episodes' time
//! budget.
//!
//! Counting finished episodes alone, a learned driver's run said nothing
//! useful for its first hour: its episodes start longest first, 32 at a
//! time, and most run to their timeouts of several simulated minutes, so
//! the log read "0.0 episodes/s" with ETAs of 15–56 hours for a run of
//! about 3.5. The budget (the sum of the timeouts) moves every lockstep
//! round, with the time driven as it is driven, and jumps by what an
//! episode that ends early leaves undriven. So its rate is budget per
//! second, more than the real-time factor by those jumps.

use std::sync::Mutex;

use meter::Meter;

use crate::episode::RunError;
use crate::record::EpisodeRecord;
use crate::runner::Run;

/// The meter and tallies of one run; feed it through [`Progress::driven`]
/// (`Run::on_driven`) and [`Progress::done`] (`Run::on_done`).
pub struct Progress {
    meter: Meter,
    budget_s: f64,
    /// Episodes to run.
    todo: usize,
    state: Mutex<State>,
}

/// What has been counted so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Simulated seconds of the budget: driven, or left undriven by
    /// episodes that ended early.
    pub counted_s: f64,
    /// Episodes finished.
    pub episodes: usize,
    /// Of them, successes.
    pub successes: usize,
}

impl Progress {
    /// A meter on stderr (a bar on a terminal, lines in a log) labelled
    /// `label` over the budget of `run`'s episodes not yet recorded.
    pub fn new(label: &str, run: &Run) -> Result<Self, RunError> {
        let budget_s = run.budget_s()?;
        let meter = Meter::new(label, Self::length(budget_s), "sim-s");
        Ok(Self::with_meter(meter, budget_s, run.pending().len()))
    }

    /// The same over `meter` (of length [`Progress::length`] of
    /// `budget_s`), for `todo` episodes.
    pub fn with_meter(meter: Meter, budget_s: f64, todo: usize) -> Self {
        Self {
            meter,
            budget_s,
            todo,
            state: Mutex::new(State::default()),
        }
    }

    /// A meter's length for a budget of `budget_s`: rounded as positions
    /// are, so that the last line reads the whole budget.
    pub fn length(budget_s: f64) -> u64 {
        budget_s.round() as u64
    }

    /// `s` simulated seconds driven.
    pub fn driven(&self, s: f64) {
        let mut st = self.lock();
        st.counted_s += s;
        // An episode stepped past its timeout counts that last frame too,
        // so the count can pass the budget by a frame per episode.
        self.meter
            .set_position(Self::length(st.counted_s.min(self.budget_s)));
    }

    /// An episode finished: the tallies, and the rest of its budget.
    pub fn done(&self, rec: &EpisodeRecord) {
        let left = undriven_s(rec);
        let mut st = self.lock();
        st.episodes += 1;
        st.successes += usize::from(rec.success);
        self.meter.set_message(format!(
            "{}/{} episodes, success {}/{}",
            st.episodes, self.todo, st.successes, st.episodes
        ));
        drop(st);
        self.driven(left);
    }

    /// What has been counted so far.
    pub fn state(&self) -> State {
        *self.lock()
    }

    /// Ends the meter (a log gets its last line).
    pub fn finish(&self) {
        self.meter.finish();
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The part of a finished episode's budget it did not drive (it reached
/// the goal or failed before its timeout): with the time it drove, its
/// whole timeout, so a meter over [`Run::budget_s`] ends at its total.
pub fn undriven_s(rec: &EpisodeRecord) -> f64 {
    (rec.timeout_s - rec.time_s).max(0.0)
}
