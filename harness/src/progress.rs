//! A run's progress, counted in simulated seconds of its episodes' time
//! budget.
//!
//! Counting finished episodes alone, a learned driver's run said nothing
//! useful for its first half hour: its episodes start longest first, 32 at
//! a time, and most run to their timeouts of several simulated minutes, so
//! the log read "0.0 episodes/s" with an ETA of a day or more for a run
//! that took 3.5 hours. The budget (the sum of the timeouts) moves every
//! lockstep round — with the time driven as it is driven, and what an
//! episode that ends early leaves undriven — so the rate is steady from the
//! first minute, and it reads as how many times faster than real time the
//! run drives.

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
    /// Simulated seconds counted so far.
    counted_s: Mutex<f64>,
    /// Episodes to run, and (finished, successes).
    todo: usize,
    tally: Mutex<(usize, usize)>,
}

impl Progress {
    /// A meter on stderr (a bar on a terminal, lines in a log) labelled
    /// `label` over the budget of `run`'s episodes not yet recorded.
    pub fn new(label: &str, run: &Run) -> Result<Self, RunError> {
        let budget_s = run.budget_s()?;
        let meter = Meter::new(label, budget_s.ceil() as u64, "sim-s");
        Ok(Self::with_meter(meter, budget_s, run.pending().len()))
    }

    /// The same over `meter`, whose length must be `budget_s` rounded up
    /// (tests hand it a meter writing into a buffer).
    pub fn with_meter(meter: Meter, budget_s: f64, todo: usize) -> Self {
        Self {
            meter,
            budget_s,
            counted_s: Mutex::new(0.0),
            todo,
            tally: Mutex::new((0, 0)),
        }
    }

    /// `s` simulated seconds driven.
    pub fn driven(&self, s: f64) {
        let mut c = self.counted_s.lock().unwrap_or_else(|e| e.into_inner());
        *c += s;
        // A lockstep episode counts its last frame past its timeout too;
        // rounded, so that sums of tenths end on the meter's length.
        self.meter.set_position(c.min(self.budget_s).round() as u64);
    }

    /// An episode finished: the rest of its budget, and the tallies.
    pub fn done(&self, rec: &EpisodeRecord) {
        {
            let mut t = self.tally.lock().unwrap_or_else(|e| e.into_inner());
            t.0 += 1;
            t.1 += usize::from(rec.success);
            self.meter.set_message(format!(
                "{}/{} episodes, success {}/{}",
                t.0, self.todo, t.1, t.0
            ));
        }
        self.driven(undriven_s(rec));
    }

    /// Simulated seconds counted so far (all of the budget once every
    /// episode has been counted).
    pub fn counted_s(&self) -> f64 {
        *self.counted_s.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Episodes finished and, of them, successes.
    pub fn tally(&self) -> (usize, usize) {
        *self.tally.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Ends the meter (a log gets its last line).
    pub fn finish(&self) {
        self.meter.finish();
    }
}

/// The part of a finished episode's budget it did not drive (it reached
/// the goal or failed before its timeout): with the time it drove, its
/// whole timeout, so a meter over [`Run::budget_s`] ends at its total.
pub fn undriven_s(rec: &EpisodeRecord) -> f64 {
    (rec.timeout_s - rec.time_s).max(0.0)
}
