//! Progress of a long command, for a person watching a terminal and for
//! one reading a log.
//!
//! On a terminal a [`Meter`] is an `indicatif` bar. When stderr is not a
//! terminal (`nohup … > run.log`, a CI job, a cluster's batch system) a bar
//! hides itself and a log would say nothing for the whole run, so the meter
//! writes one plain line every [`LOG_EVERY`] instead — done / total, rate,
//! ETA and the message — with no escape codes, and a last line when it
//! finishes. Wall-clock time is used only for what is printed, never for
//! what a command computes.

use std::collections::VecDeque;
use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often a meter writing to a log prints a line.
pub const LOG_EVERY: Duration = Duration::from_secs(10);

/// How far back a log line's rate looks. Long enough to smooth over a
/// validation pass or a slow batch; short enough that a pause (a job
/// stopped with SIGSTOP, a suspended laptop) or a job starting beside this
/// one shows in the rate and the ETA within minutes, not for the rest of
/// the run, as an average since the start did (a training run paused for
/// 20 minutes then said 2h12m-3h39m left of about one hour).
pub const RATE_WINDOW: Duration = Duration::from_secs(300);

/// A progress meter over a known amount of work.
pub struct Meter {
    out: Out,
}

/// Where a meter's progress goes.
enum Out {
    /// A live bar (stderr is a terminal).
    Bar(ProgressBar),
    /// Plain lines to a writer (a log), at most one per `every`.
    Lines(Mutex<Lines>),
    /// Nothing (a library caller asked for quiet).
    Hidden,
}

/// The state of a meter that writes plain lines.
struct Lines {
    label: String,
    unit: String,
    len: u64,
    sink: Box<dyn Write + Send>,
    every: Duration,
    pos: u64,
    msg: String,
    /// Where the rate is measured from.
    window: Window,
    last_print: Instant,
}

/// The (time, position) of recent log lines, which the rate is measured
/// over: the oldest of them within [`RATE_WINDOW`], or the latest one
/// where none is (the first line after a long pause).
#[derive(Debug)]
struct Window {
    /// Never empty: the rate always has a sample to start from.
    samples: VecDeque<(Instant, u64)>,
}

impl Window {
    /// Measuring from `pos` at `now`.
    fn new(now: Instant, pos: u64) -> Self {
        Self {
            samples: VecDeque::from([(now, pos)]),
        }
    }

    /// The units done and the time taken since the sample the rate at
    /// `now` is measured from; then `pos` at `now` becomes a sample.
    fn advance(&mut self, now: Instant, pos: u64) -> (u64, Duration) {
        while self.samples.len() > 1
            && now.saturating_duration_since(self.samples[0].0) > RATE_WINDOW
        {
            self.samples.pop_front();
        }
        let (t0, p0) = self.samples.front().copied().unwrap_or((now, pos));
        self.samples.push_back((now, pos));
        (pos.saturating_sub(p0), now.saturating_duration_since(t0))
    }
}

impl Meter {
    /// A meter on stderr: a bar on a terminal, plain lines otherwise.
    /// `label` names the work ("collect", "train"), `unit` what is
    /// counted ("frames", "steps").
    pub fn new(label: &str, len: u64, unit: &str) -> Self {
        if std::io::stderr().is_terminal() {
            Self::bar(label, len, unit)
        } else {
            Self::lines(label, len, unit, Box::new(std::io::stderr()), LOG_EVERY)
        }
    }

    /// A meter that shows nothing.
    pub fn hidden() -> Self {
        Self { out: Out::Hidden }
    }

    /// A meter that writes plain lines to `sink`, at most one per `every`
    /// (tests pass a buffer and a zero interval).
    pub fn lines(
        label: &str,
        len: u64,
        unit: &str,
        sink: Box<dyn Write + Send>,
        every: Duration,
    ) -> Self {
        let now = Instant::now();
        Self {
            out: Out::Lines(Mutex::new(Lines {
                label: label.into(),
                unit: unit.into(),
                len,
                sink,
                every,
                pos: 0,
                msg: String::new(),
                window: Window::new(now, 0),
                last_print: now,
            })),
        }
    }

    fn bar(label: &str, len: u64, unit: &str) -> Self {
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{label} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}} {{msg}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { out: Out::Bar(bar) }
    }

    /// Moves to `pos` (e.g. where a resumed job starts).
    pub fn set_position(&self, pos: u64) {
        match &self.out {
            Out::Bar(b) => b.set_position(pos),
            Out::Lines(l) => update(l, |s| s.pos = pos),
            Out::Hidden => {}
        }
    }

    /// Changes the amount of work to `len` (for work whose total is an
    /// estimate that improves as it goes).
    pub fn set_length(&self, len: u64) {
        match &self.out {
            Out::Bar(b) => b.set_length(len),
            Out::Lines(l) => update(l, |s| s.len = len),
            Out::Hidden => {}
        }
    }

    /// Moves to `pos` of a new length `len` at once, so that no line shows
    /// one without the other.
    pub fn set_position_of(&self, pos: u64, len: u64) {
        match &self.out {
            Out::Bar(b) => {
                b.set_length(len);
                b.set_position(pos);
            }
            Out::Lines(l) => update(l, |s| (s.pos, s.len) = (pos, len)),
            Out::Hidden => {}
        }
    }

    /// Adds `n` units of work done.
    pub fn inc(&self, n: u64) {
        match &self.out {
            Out::Bar(b) => b.inc(n),
            Out::Lines(l) => update(l, |s| s.pos += n),
            Out::Hidden => {}
        }
    }

    /// The text shown after the rate (a loss, a success count).
    pub fn set_message(&self, msg: String) {
        match &self.out {
            Out::Bar(b) => b.set_message(msg),
            Out::Lines(l) => update(l, |s| s.msg = msg),
            Out::Hidden => {}
        }
    }

    /// Measures the rate and ETA from here on: for a job that resumed, so
    /// the work done before does not count as done now.
    pub fn rebase(&self) {
        match &self.out {
            Out::Bar(b) => b.reset_eta(),
            Out::Lines(l) => {
                let mut s = l.lock().unwrap_or_else(|e| e.into_inner());
                s.window = Window::new(Instant::now(), s.pos);
            }
            Out::Hidden => {}
        }
    }

    /// Ends the meter: the bar is cleared, a log gets its last line.
    pub fn finish(&self) {
        match &self.out {
            Out::Bar(b) => b.finish_and_clear(),
            Out::Lines(l) => {
                l.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .print(Instant::now());
            }
            Out::Hidden => {}
        }
    }
}

/// Applies `f` to a log meter's state, and prints a line if one is due.
fn update(l: &Mutex<Lines>, f: impl FnOnce(&mut Lines)) {
    let mut s = l.lock().unwrap_or_else(|e| e.into_inner());
    f(&mut s);
    let now = Instant::now();
    if now.duration_since(s.last_print) >= s.every {
        s.print(now);
    }
}

impl Lines {
    fn print(&mut self, now: Instant) {
        let (done, elapsed) = self.window.advance(now, self.pos);
        let line = line(
            &self.label,
            self.pos,
            self.len,
            &self.unit,
            done,
            elapsed,
            &self.msg,
        );
        // Resident memory in every log line: a long run's log shows
        // whether it stays flat.
        let line = match rss_bytes() {
            Some(b) => format!("{line} · rss {} MB", b >> 20),
            None => line,
        };
        // A log that cannot be written to must not stop the work.
        let _ = writeln!(self.sink, "{line}");
        let _ = self.sink.flush();
        self.last_print = now;
    }
}

/// One log line: `label: pos/len unit (pct %), rate unit/s, ETA t · msg`,
/// with the rate over the `done` units of the last `elapsed`.
pub fn line(
    label: &str,
    pos: u64,
    len: u64,
    unit: &str,
    done: u64,
    elapsed: Duration,
    msg: &str,
) -> String {
    let secs = elapsed.as_secs_f64();
    let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
    let pct = if len > 0 {
        100.0 * pos as f64 / len as f64
    } else {
        100.0
    };
    let eta = if rate > 0.0 {
        duration(len.saturating_sub(pos) as f64 / rate)
    } else {
        "?".into()
    };
    let mut s = format!("{label}: {pos}/{len} {unit} ({pct:.1} %), {rate:.1} {unit}/s, ETA {eta}");
    if !msg.is_empty() {
        s += " · ";
        s += msg;
    }
    s
}

/// This process's resident memory (Linux: `VmRSS` of
/// `/proc/self/status`; `None` elsewhere).
pub fn rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .trim()
        .strip_suffix("kB")?
        .trim()
        .parse::<u64>()
        .ok()?;
    Some(kb << 10)
}

/// `1h05m`, `4m07s`, `12s`.
pub fn duration(secs: f64) -> String {
    let t = secs.max(0.0).round() as u64;
    let (h, m, s) = (t / 3600, t / 60 % 60, t % 60);
    if h > 0 {
        format!("{h}h{m:02}m")
    } else if m > 0 {
        format!("{m}m{s:02}s")
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A writer the test can read back.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Shared {
        /// Everything written so far.
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_line_says_done_total_rate_and_eta() {
        let l = line(
            "train",
            250,
            1000,
            "steps",
            250,
            Duration::from_secs(50),
            "loss 0.1",
        );
        assert_eq!(
            l,
            "train: 250/1000 steps (25.0 %), 5.0 steps/s, ETA 2m30s · loss 0.1"
        );
        // No work timed yet: no rate, unknown ETA.
        let l = line("embed", 0, 10, "frames", 0, Duration::ZERO, "");
        assert_eq!(l, "embed: 0/10 frames (0.0 %), 0.0 frames/s, ETA ?");
    }

    #[test]
    fn resident_memory_is_read_on_linux() {
        if cfg!(target_os = "linux") {
            let b = rss_bytes().unwrap();
            assert!(b > 1 << 20 && b < 1 << 40, "{b}");
        }
    }

    #[test]
    fn durations_read_as_hours_minutes_seconds() {
        assert_eq!(duration(12.4), "12s");
        assert_eq!(duration(247.0), "4m07s");
        assert_eq!(duration(3900.0), "1h05m");
        assert_eq!(duration(-3.0), "0s");
    }

    #[test]
    fn a_log_meter_prints_plain_lines_and_a_last_one() {
        let buf = Shared::default();
        let m = Meter::lines(
            "bench",
            3,
            "episodes",
            Box::new(buf.clone()),
            Duration::ZERO,
        );
        m.inc(1);
        m.set_message("success 1/1".into());
        m.inc(2);
        m.finish();
        let text = buf.text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(
            lines[0].starts_with("bench: 1/3 episodes (33.3 %)"),
            "{text}"
        );
        assert!(
            lines[3].starts_with("bench: 3/3 episodes (100.0 %)"),
            "{text}"
        );
        assert!(lines[3].contains("· success 1/1"), "{text}");
        if cfg!(target_os = "linux") {
            assert!(
                lines[3].contains(" · rss ") && lines[3].ends_with(" MB"),
                "{text}"
            );
        }
        assert!(!text.contains('\u{1b}'), "escape codes in a log: {text:?}");
    }

    #[test]
    fn a_log_meter_prints_at_most_once_per_interval() {
        let buf = Shared::default();
        let m = Meter::lines(
            "collect",
            100,
            "frames",
            Box::new(buf.clone()),
            Duration::from_secs(3600),
        );
        for _ in 0..100 {
            m.inc(1);
        }
        assert!(buf.text().is_empty(), "printed before the interval");
        m.finish();
        let text = buf.text();
        assert_eq!(text.lines().count(), 1);
        assert!(text.starts_with("collect: 100/100 frames"));
    }

    #[test]
    fn rebase_measures_the_rate_from_the_resumed_position() {
        let buf = Shared::default();
        let m = Meter::lines(
            "train",
            100,
            "steps",
            Box::new(buf.clone()),
            Duration::from_secs(3600),
        );
        m.set_position(90);
        m.rebase();
        m.finish();
        let text = buf.text();
        // No step done since the rebase: the 90 resumed steps give no rate.
        assert!(text.contains("0.0 steps/s, ETA ?"), "{text}");
    }

    /// The rate `advance` gives at `t` seconds after `t0`, position `pos`.
    fn rate_at(w: &mut Window, t0: Instant, t: u64, pos: u64) -> f64 {
        let (done, elapsed) = w.advance(t0 + Duration::from_secs(t), pos);
        done as f64 / elapsed.as_secs_f64()
    }

    #[test]
    fn the_rate_follows_a_change_within_the_window() {
        let t0 = Instant::now();
        let mut w = Window::new(t0, 0);
        // 10 units/s for 20 minutes, one line per 10 s.
        for t in (10..=1200).step_by(10) {
            rate_at(&mut w, t0, t, 10 * t);
        }
        // Then 2 units/s (a job started beside this one): after the window
        // the rate is the new one, where an average since the start would
        // still say 6.8.
        let mut rate = 0.0;
        for t in (1210..=1500).step_by(10) {
            rate = rate_at(&mut w, t0, t, 12_000 + 2 * (t - 1200));
        }
        assert!((rate - 2.0).abs() < 0.1, "{rate}");
    }

    #[test]
    fn a_pause_leaves_the_rate_after_one_line() {
        let t0 = Instant::now();
        let mut w = Window::new(t0, 0);
        for t in (10..=600).step_by(10) {
            rate_at(&mut w, t0, t, 5 * t);
        }
        // Stopped for 25 minutes: the first line after it counts the pause,
        // the next ones only what came after.
        let first = rate_at(&mut w, t0, 2100, 3000);
        assert!(first < 0.1, "{first}");
        let next = rate_at(&mut w, t0, 2110, 3050);
        assert!((next - 5.0).abs() < 1e-9, "{next}");
        // Early in a run, every line so far is inside the window.
        let mut w = Window::new(t0, 100);
        rate_at(&mut w, t0, 10, 130);
        assert!((rate_at(&mut w, t0, 20, 140) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_new_length_shows_in_the_next_line() {
        let buf = Shared::default();
        let m = Meter::lines(
            "bench",
            1000,
            "sim-s",
            Box::new(buf.clone()),
            Duration::from_secs(3600),
        );
        m.set_position(50);
        m.set_length(200);
        m.set_position_of(60, 120);
        m.finish();
        assert!(
            buf.text().starts_with("bench: 60/120 sim-s (50.0 %)"),
            "{}",
            buf.text()
        );
    }

    #[test]
    fn a_hidden_meter_accepts_everything() {
        let m = Meter::hidden();
        m.set_position(5);
        m.inc(1);
        m.set_message("x".into());
        m.rebase();
        m.finish();
    }
}
