//! Replays a finished run's episodes through the progress meter's
//! estimate, in simulated time, to measure how good its ETA was: the
//! episodes enter `--slots` lockstep slots longest timeout first, as
//! `harness::lockstep` starts them, each slot drives a frame per round,
//! and each episode ends at its recorded time. At a tenth, a quarter, half,
//! three quarters and nine tenths of what the run drove, it prints the
//! simulated seconds truly left against the estimates of them: the
//! meter's (`harness::progress`, driven out of expected: the episode's
//! twins in other repetitions where known, Kaplan–Meier over shares
//! otherwise), Kaplan–Meier over shares for every episode (the meter
//! before twins), the budget counting it replaced (the rest of the budget
//! at the rate budget was counted, early ends credited at once), and
//! Kaplan–Meier over simulated seconds rather than shares of the budget
//! (an alternative measured and not taken). Wall time follows driven time
//! at a steady frame rate, so the ratios are the ETAs' ratios too.
//!
//! With `--rep N` it replays repetition N knowing the records of the
//! repetitions before it, as `bench … --reps N+1 --first-rep N` would
//! find them in its results file (`--alone`: knowing nothing, as a first
//! run). Only the meter and the pooled column use that knowledge; budget
//! counting and Kaplan–Meier in seconds see this repetition alone, as
//! they were measured.
//!
//! `cargo run --release -p harness --example progress_replay --
//! models/cilrs-cpu/results/nocrash/cilrs/episodes.jsonl [--slots 32]
//! [--rep N] [--alone]`

use std::collections::BTreeMap;
use std::path::PathBuf;

use harness::judge::End;
use harness::progress::Progress;
use harness::record::{self, EpisodeKey, EpisodeRecord};
use harness::runner::Underway;
use harness::runner::{self, Filter};
use harness::suite::Suite;
use harness::survival::Survival;
use meter::Meter;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let (mut slots, mut rep, mut suite) = (32usize, None::<u32>, "nocrash".to_string());
    let mut alone = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--slots" => slots = args.next().ok_or("--slots N")?.parse()?,
            "--rep" => rep = Some(args.next().ok_or("--rep N")?.parse()?),
            "--suite" => suite = args.next().ok_or("--suite NAME")?,
            "--alone" => alone = true,
            flag if flag.starts_with("--") => return Err(format!("unknown flag {flag}").into()),
            _ => path = Some(PathBuf::from(a)),
        }
    }
    let path = path.ok_or(
        "usage: progress_replay EPISODES.jsonl [--slots N] [--rep N] [--suite NAME] [--alone]",
    )?;
    let all = record::read(&path)?;
    let (mut recs, mut earlier): (Vec<_>, Vec<_>) = match rep {
        Some(r) => (all.into_iter())
            .filter(|e| e.spec.key.rep <= r)
            .partition(|e| e.spec.key.rep == r),
        None => (all, Vec::new()),
    };
    if alone {
        earlier.clear();
    }
    if recs.is_empty() {
        return Err(format!("{}: no episodes", path.display()).into());
    }
    queue_order(&mut recs, &Suite::named(&suite)?);
    replay(&recs, &earlier, slots.max(1));
    Ok(())
}

/// The order `harness::lockstep` starts episodes in: longest timeout
/// first, ties in plan order (the records are in the order they ended).
fn queue_order(recs: &mut [EpisodeRecord], suite: &Suite) {
    let reps = recs.iter().map(|r| r.spec.key.rep + 1).max().unwrap_or(1);
    let plan = runner::plan(suite, &Filter::default(), reps, 0);
    let index: BTreeMap<&EpisodeKey, usize> =
        plan.iter().enumerate().map(|(i, s)| (&s.key, i)).collect();
    let at = |r: &EpisodeRecord| index.get(&r.spec.key).copied().unwrap_or(usize::MAX);
    recs.sort_by(|a, b| {
        b.timeout_s
            .total_cmp(&a.timeout_s)
            .then_with(|| at(a).cmp(&at(b)))
    });
}

fn replay(recs: &[EpisodeRecord], earlier: &[EpisodeRecord], slots: usize) {
    let frame = sim::world::FRAME_DT;
    let budget: f64 = recs.iter().map(|r| r.timeout_s).sum();
    let total: f64 = recs.iter().map(|r| frames(r) as f64 * frame).sum();
    let budgets = recs.iter().map(|r| (r.spec.key.clone(), r.timeout_s));
    let p = Progress::with_meter(Meter::hidden(), budgets.collect()).knowing(earlier);
    // (record, frames driven) of each live slot; budget counted the old way.
    let (mut live, mut next, mut counted) = (Vec::<(usize, u64)>::new(), 0, 0.0);
    let mut finished: Vec<usize> = Vec::new();
    let mut marks = [0.1, 0.25, 0.5, 0.75, 0.9].into_iter().peekable();
    println!(
        "{} episodes ({} known before), {slots} slots: budget {budget:.0} sim-s, driven {total:.0}",
        recs.len(),
        earlier.len()
    );
    println!(
        "driven | truly left | the meter's estimate | pooled shares | budget counting's | Kaplan-Meier in seconds"
    );
    while next < recs.len() || !live.is_empty() {
        while live.len() < slots && next < recs.len() {
            live.push((next, 0));
            next += 1;
        }
        for s in live.iter_mut() {
            s.1 += 1;
        }
        counted += live.len() as f64 * frame;
        let (ended, going): (Vec<_>, Vec<_>) =
            live.iter().partition(|&&(i, f)| f >= frames(&recs[i]));
        let under: Vec<Underway> = going
            .iter()
            .map(|&&(i, f)| Underway {
                key: &recs[i].spec.key,
                time_s: f as f64 * frame,
                timeout_s: recs[i].timeout_s,
            })
            .collect();
        p.underway(&under);
        for &&(i, f) in &ended {
            let mut r = recs[i].clone();
            r.time_s = f as f64 * frame;
            p.done(&r);
            finished.push(i);
            counted += (r.timeout_s - r.time_s).max(0.0);
        }
        live.retain(|&(i, f)| f < frames(&recs[i]));
        let s = p.state();
        if let Some(&m) = marks.peek()
            && s.driven_s >= m * total
        {
            marks.next();
            let left = total - s.driven_s;
            let meter = s.expected_s - s.driven_s;
            let old = (budget - counted).max(0.0) * s.driven_s / counted;
            let secs = in_seconds(recs, &finished, &live, next);
            let pool = pooled(recs, earlier, &finished, &live, next);
            let off = |x: f64| 100.0 * (x / left - 1.0);
            println!(
                "{:>4.0} % | {left:>8.0} | {meter:>8.0} ({:>+4.0} %) | {pool:>8.0} ({:>+4.0} %) | {old:>8.0} ({:>+4.0} %) | {secs:>8.0} ({:>+4.0} %)",
                100.0 * m,
                off(meter),
                off(pool),
                off(old),
                off(secs)
            );
        }
    }
}

/// The frames an episode drove (its recorded time, a frame at least).
fn frames(r: &EpisodeRecord) -> u64 {
    ((r.time_s / sim::world::FRAME_DT).round() as u64).max(1)
}

/// The estimate of what is left that Kaplan–Meier over shares of the
/// budget gives when every episode is pooled: the meter before it read
/// twins.
fn pooled(
    recs: &[EpisodeRecord],
    earlier: &[EpisodeRecord],
    finished: &[usize],
    live: &[(usize, u64)],
    next: usize,
) -> f64 {
    let share = |r: &EpisodeRecord, t: f64| (t / r.timeout_s).min(1.0);
    let (mut ended, mut lasted) = (Vec::new(), Vec::new());
    for r in earlier.iter().chain(finished.iter().map(|&i| &recs[i])) {
        if r.end == End::Timeout {
            lasted.push(1.0);
        } else {
            ended.push(share(r, r.time_s));
        }
    }
    let at = |&(i, f): &(usize, u64)| share(&recs[i], f as f64 * sim::world::FRAME_DT);
    lasted.extend(live.iter().map(at));
    let s = Survival::fit(&ended, &lasted);
    let under_way: f64 = (live.iter())
        .map(|l| recs[l.0].timeout_s * s.expected_rest(at(l), 1.0))
        .sum();
    let unstarted: f64 = recs[next..].iter().map(|r| r.timeout_s).sum();
    under_way + unstarted * s.expected_rest(0.0, 1.0)
}

/// The estimate of what is left that Kaplan–Meier gives over simulated
/// seconds instead of shares of the budget (each episode stopping at its
/// own timeout): the alternative the meter's design was measured against.
fn in_seconds(
    recs: &[EpisodeRecord],
    finished: &[usize],
    live: &[(usize, u64)],
    next: usize,
) -> f64 {
    let seconds = |f: u64| f as f64 * sim::world::FRAME_DT;
    let (mut ended, mut lasted) = (Vec::new(), Vec::new());
    for &i in finished {
        if recs[i].end == End::Timeout {
            lasted.push(recs[i].time_s);
        } else {
            ended.push(recs[i].time_s);
        }
    }
    lasted.extend(live.iter().map(|&(_, f)| seconds(f)));
    let s = Survival::fit(&ended, &lasted);
    let under_way: f64 = live
        .iter()
        .map(|&(i, f)| s.expected_rest(seconds(f), recs[i].timeout_s))
        .sum();
    let unstarted: f64 = recs[next..]
        .iter()
        .map(|r| s.expected_rest(0.0, r.timeout_s))
        .sum();
    under_way + unstarted
}
