//! Two drivers, or two repetitions of one, compared episode by episode.
//!
//! An episode's key and seed fix its route, weather and traffic, so two
//! drivers' records with the same key and seed differ only in the driver,
//! and two repetitions of one driver with the same route and weather
//! differ only in the traffic. Counting the pairs — passed by both, by one
//! only, by neither — says more than two success rates do: which episodes
//! fail is seen to be the driver's or the traffic's doing, and McNemar's
//! exact test on the pairs passed by one only gives the chance of a split
//! at least as lopsided between two equally good drivers. That test takes
//! the episodes as independent, which the episodes of one route in other
//! weathers and traffic are not; so the pairs are also summed per route
//! (town, start and goal), and a sign test over the routes — on which side
//! each route leans — asks the same question with the route as the unit.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::record::{EpisodeKey, EpisodeRecord};
use crate::suite::Suite;
use crate::table::Score;

/// Which records of a run take part: all of them, or one repetition.
#[derive(Clone, Copy, Debug)]
pub struct Side<'a> {
    /// The run's records.
    pub records: &'a [EpisodeRecord],
    /// Only this repetition; its pairs are then matched on everything but
    /// the repetition and the traffic seed (for comparing repetitions of
    /// one driver). Given on one side only, it holds for both.
    pub rep: Option<u32>,
}

/// Pairs of episodes by outcome under one score.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Tally {
    /// Passed by both.
    pub both: usize,
    /// Passed by the first side only.
    pub only_a: usize,
    /// Passed by the second side only.
    pub only_b: usize,
    /// Passed by neither.
    pub neither: usize,
}

impl Tally {
    fn add(&mut self, a: bool, b: bool) {
        match (a, b) {
            (true, true) => self.both += 1,
            (true, false) => self.only_a += 1,
            (false, true) => self.only_b += 1,
            (false, false) => self.neither += 1,
        }
    }

    /// Pairs counted.
    pub fn pairs(&self) -> usize {
        self.both + self.only_a + self.only_b + self.neither
    }

    /// The first side's success rate over the pairs, %.
    pub fn rate_a(&self) -> f64 {
        percent(self.both + self.only_a, self.pairs())
    }

    /// The second side's success rate over the pairs, %.
    pub fn rate_b(&self) -> f64 {
        percent(self.both + self.only_b, self.pairs())
    }

    /// The natural logarithm of McNemar's exact two-sided p-value: the
    /// chance, were both sides equally good, of the pairs passed by one
    /// side only splitting at least this unevenly (ln 1 = 0 when there are
    /// none). A logarithm, since thousands of one-sided pairs give a p
    /// below the smallest `f64`.
    pub fn ln_p_value(&self) -> f64 {
        ln_two_sided_binomial_half(self.only_a, self.only_b)
    }
}

fn percent(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

/// `ln min(1, 2·P(X ≤ k))` for `X ~ Binomial(n, ½)`, `k = min(a, b)`,
/// `n = a + b`. The terms' logarithms are built up one factor at a time
/// and summed by log-sum-exp, so that thousands of pairs neither overflow
/// nor underflow and need no gamma function (a statistics crate would
/// bring a second linear-algebra crate with it).
fn ln_two_sided_binomial_half(a: usize, b: usize) -> f64 {
    let (k, n) = (a.min(b), a + b);
    let mut ln_terms = Vec::with_capacity(k + 1);
    let mut ln_choose = 0.0; // ln C(n, 0)
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        ln_terms.push(ln_choose - n as f64 * std::f64::consts::LN_2);
    }
    let top = ln_terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ln_tail = top + ln_terms.iter().map(|t| (t - top).exp()).sum::<f64>().ln();
    (std::f64::consts::LN_2 + ln_tail).min(0.0)
}

/// Routes by which side passed more of their pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Routes {
    /// Routes where the first side passed more.
    pub a_ahead: usize,
    /// … the second side.
    pub b_ahead: usize,
    /// Routes where both passed as many.
    pub even: usize,
}

impl Routes {
    /// From each route's pairs passed by the first side only minus those
    /// passed by the second only.
    fn of(leads: impl IntoIterator<Item = i64>) -> Self {
        let mut r = Self::default();
        for d in leads {
            match d.cmp(&0) {
                std::cmp::Ordering::Greater => r.a_ahead += 1,
                std::cmp::Ordering::Less => r.b_ahead += 1,
                std::cmp::Ordering::Equal => r.even += 1,
            }
        }
        r
    }

    /// The natural logarithm of the sign test's exact two-sided p-value
    /// over the routes that lean.
    pub fn ln_p_value(&self) -> f64 {
        ln_two_sided_binomial_half(self.a_ahead, self.b_ahead)
    }
}

/// Two sides' pairs under one score, per column of the suite's table
/// (condition × traffic) and in all.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Pairing {
    /// The score judged.
    pub score: Score,
    /// (condition, task) and its pairs, in the suite's order; columns
    /// without a pair are left out.
    pub columns: Vec<((String, String), Tally)>,
    /// All pairs.
    pub total: Tally,
    /// Routes by which side passed more of their pairs.
    pub routes: Routes,
    /// Each route's pairs, in route order (town, start, goal).
    pub route_leads: Vec<RouteLead>,
    /// Episodes of the first side with no partner on the second (counting
    /// those whose partner had another traffic seed).
    pub unmatched_a: usize,
    /// … of the second side with none on the first.
    pub unmatched_b: usize,
    /// Keys on both sides whose traffic seeds differ (runs made with other
    /// `--seed`s): not pairs, since their traffic differs.
    pub other_seed: usize,
}

/// One route's pairs: where on the map a side is ahead, and by how much.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RouteLead {
    /// The town.
    pub town: String,
    /// The start's spawn point (pose index).
    pub start: usize,
    /// The goal's.
    pub goal: usize,
    /// The route's pairs by outcome.
    pub tally: Tally,
}

impl RouteLead {
    /// Pairs passed by the first side only, less those by the second only.
    pub fn lead(&self) -> i64 {
        self.tally.only_a as i64 - self.tally.only_b as i64
    }
}

/// One side's episode, as the pairing sees it.
struct Outcome {
    /// The route: town, start and goal (pose indices are per pose list).
    route: (String, usize, usize),
    seed: u64,
    passed: bool,
}

/// A side's chosen episodes under `score`, by the key they pair on: the
/// whole key, or all of it but the repetition when a repetition is chosen.
/// Only the suite's columns whose task is in `tasks` (all when empty).
fn outcomes(
    side: Side,
    columns: &[(String, String)],
    score: Score,
    tasks: &[&str],
) -> BTreeMap<EpisodeKey, Outcome> {
    side.records
        .iter()
        .filter(|r| side.rep.is_none_or(|rep| r.spec.key.rep == rep))
        .filter(|r| tasks.is_empty() || tasks.contains(&r.spec.key.task.as_str()))
        .filter(|r| {
            let k = &r.spec.key;
            columns
                .iter()
                .any(|(c, t)| *c == k.condition && *t == k.task)
        })
        .map(|r| {
            let mut key = r.spec.key.clone();
            if side.rep.is_some() {
                key.rep = 0;
            }
            let s = &r.spec;
            let route = (s.town.clone(), s.start, s.goal);
            let passed = score.passes(r);
            (
                key,
                Outcome {
                    route,
                    seed: s.seed,
                    passed,
                },
            )
        })
        .collect()
}

/// The suite's table columns: every condition × task.
fn suite_columns(suite: &Suite) -> Vec<(String, String)> {
    let b = &suite.benchmark;
    b.conditions
        .iter()
        .flat_map(|c| {
            b.tasks
                .iter()
                .map(move |t| (c.name.clone(), t.name.clone()))
        })
        .collect()
}

/// Pairs `a`'s and `b`'s episodes under `score`, over the suite's columns
/// whose task is in `tasks` (all when empty).
pub fn pair(suite: &Suite, score: Score, tasks: &[&str], a: Side, b: Side) -> Pairing {
    let rep = a.rep.or(b.rep);
    let (a, b) = (
        Side { rep, ..a },
        Side {
            rep: b.rep.or(a.rep),
            ..b
        },
    );
    let all_columns = suite_columns(suite);
    let (ma, mb) = (
        outcomes(a, &all_columns, score, tasks),
        outcomes(b, &all_columns, score, tasks),
    );
    let mut per: BTreeMap<(String, String), Tally> = BTreeMap::new();
    let mut leads: BTreeMap<(String, usize, usize), Tally> = BTreeMap::new();
    let (mut total, mut other_seed) = (Tally::default(), 0);
    for (k, x) in &ma {
        let Some(y) = mb.get(k) else { continue };
        if rep.is_none() && x.seed != y.seed {
            other_seed += 1;
            continue;
        }
        let column = (k.condition.clone(), k.task.clone());
        per.entry(column).or_default().add(x.passed, y.passed);
        total.add(x.passed, y.passed);
        leads
            .entry(x.route.clone())
            .or_default()
            .add(x.passed, y.passed);
    }
    let columns = all_columns
        .into_iter()
        .filter_map(|col| per.remove(&col).map(|t| (col, t)))
        .collect();
    let route_leads: Vec<RouteLead> = leads
        .into_iter()
        .map(|((town, start, goal), tally)| RouteLead {
            town,
            start,
            goal,
            tally,
        })
        .collect();
    Pairing {
        score,
        columns,
        total,
        routes: Routes::of(route_leads.iter().map(RouteLead::lead)),
        route_leads,
        unmatched_a: ma.len() - total.pairs(),
        unmatched_b: mb.len() - total.pairs(),
        other_seed,
    }
}

impl Pairing {
    /// Markdown: one row per column and one for all pairs, then the routes'
    /// sign test; `a` and `b` name the sides.
    pub fn markdown(&self, a: &str, b: &str) -> String {
        let mut s = format!(
            "**{} — episode by episode: A = {a}, B = {b}**\n\n\
             | condition | traffic | pairs | both | only A | only B | neither | A % | B % | McNemar p |\n\
             |---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.score.title()
        );
        for ((c, t), x) in &self.columns {
            s += &row(c, t, x);
        }
        s += &row("**all**", "", &self.total);
        let r = &self.routes;
        s += &format!(
            "\nA %, B %: share of the pairs passed (episodes weighted alike, not the tables' mean of cells). \
             By route (town, start and goal; one route's episodes in other weathers and traffic are not \
             independent): A ahead on {}, B ahead on {}, even on {}; sign test p = {}.\n",
            r.a_ahead,
            r.b_ahead,
            r.even,
            p_text(r.ln_p_value())
        );
        if self.unmatched_a + self.unmatched_b > 0 {
            s += &format!(
                "\n{} episodes of A and {} of B have no partner and are not counted",
                self.unmatched_a, self.unmatched_b
            );
            if self.other_seed > 0 {
                s += &format!(
                    " ({} of them share a key but not the traffic seed: runs made with other `--seed`s)",
                    self.other_seed
                );
            }
            s += ".\n";
        }
        s
    }
}

/// One table row.
fn row(condition: &str, task: &str, x: &Tally) -> String {
    format!(
        "| {condition} | {task} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} |\n",
        x.pairs(),
        x.both,
        x.only_a,
        x.only_b,
        x.neither,
        x.rate_a(),
        x.rate_b(),
        p_text(x.ln_p_value())
    )
}

/// A p-value, given as its natural logarithm, as text: small ones in
/// powers of ten (from the logarithm, so none prints as zero).
fn p_text(ln_p: f64) -> String {
    let p = ln_p.exp();
    if p >= 0.001 {
        return format!("{p:.3}");
    }
    let log10 = ln_p / std::f64::consts::LN_10;
    let mut exponent = log10.floor();
    let mut mantissa = 10f64.powf(log10 - exponent);
    if format!("{mantissa:.1}") == "10.0" {
        mantissa = 1.0;
        exponent += 1.0;
    }
    format!("{mantissa:.1}e{exponent}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(a: usize, b: usize) -> f64 {
        ln_two_sided_binomial_half(a, b).exp()
    }

    #[test]
    fn exact_binomial_tail_matches_hand_values() {
        // 2 against 8: 2·(1 + 10 + 45)/1024, either way round.
        assert!((p(2, 8) - 112.0 / 1024.0).abs() < 1e-12, "{}", p(2, 8));
        assert!((p(8, 2) - 112.0 / 1024.0).abs() < 1e-12);
        // An even split, and no discordant pair at all, are no evidence.
        assert!((p(5, 5) - 1.0).abs() < 1e-12);
        assert_eq!(p(0, 0), 1.0);
        // All of 20 on one side: 2/2^20.
        assert!((p(0, 20) - 2.0 / 1_048_576.0).abs() < 1e-18, "{}", p(0, 20));
    }

    #[test]
    fn thousands_of_pairs_neither_overflow_nor_vanish() {
        let q = p(900, 1100);
        assert!(q.is_finite() && q > 0.0 && q < 1e-5, "{q}");
        assert!(p(1000, 1000) > 0.9);
        // 2 · 2^-3000: far below the smallest f64, but its logarithm is
        // exact: ln 2 − 3000 ln 2.
        let ln = ln_two_sided_binomial_half(3000, 0);
        assert!(
            (ln - (1.0 - 3000.0) * std::f64::consts::LN_2).abs() < 1e-9,
            "{ln}"
        );
        assert_eq!(p_text(ln), "1.6e-903");
    }

    #[test]
    fn routes_lean_by_their_summed_pairs() {
        let r = Routes::of([2, 1, -1, 0, 0, 3]);
        assert_eq!((r.a_ahead, r.b_ahead, r.even), (3, 1, 2));
        assert!((r.ln_p_value().exp() - 2.0 * 5.0 / 16.0).abs() < 1e-12);
    }

    #[test]
    fn p_values_print_small_ones_in_powers_of_ten() {
        assert_eq!(p_text(0.5f64.ln()), "0.500");
        assert_eq!(p_text(2.0e-7f64.ln()), "2.0e-7");
        assert_eq!(p_text(9.99e-7f64.ln()), "1.0e-6");
    }
}
