//! Two drivers, or two repetitions of one, compared episode by episode.
//!
//! An episode's key fixes its route, weather and traffic seed, so two
//! drivers' records with the same key differ only in the driver, and two
//! repetitions of one driver with the same route and weather differ only
//! in the traffic. Counting the pairs — passed by both, by one only, by
//! neither — says more than two success rates do: which episodes fail is
//! seen to be the driver's or the traffic's doing, and McNemar's exact
//! test on the pairs passed by one only gives the chance of a split at
//! least as lopsided between two equally good drivers. That test takes
//! the episodes as independent, which the episodes of one route in other
//! weathers and traffic are not; so the pairs are also summed per route
//! (town × pose), and a sign test over the routes — on which side each
//! route leans — asks the same question with the route as the unit.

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
    /// the repetition (for comparing repetitions of one driver). Given on
    /// one side only, it holds for both.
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

    /// McNemar's exact two-sided p-value: the chance, were both sides
    /// equally good, of the pairs passed by one side only splitting at
    /// least this unevenly (1 when there are none).
    pub fn p_value(&self) -> f64 {
        two_sided_binomial_half(self.only_a.min(self.only_b), self.only_a + self.only_b)
    }
}

fn percent(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

/// `min(1, 2·P(X ≤ k))` for `X ~ Binomial(n, ½)`, `k ≤ n/2`. The terms
/// are summed from their logarithms, built up one factor at a time, so
/// that thousands of pairs neither overflow nor need a gamma function (a
/// statistics crate would bring a second linear-algebra crate with it).
fn two_sided_binomial_half(k: usize, n: usize) -> f64 {
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    let mut ln_choose = 0.0; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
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
    /// Routes (town × pose) by which side passed more of their pairs.
    pub routes: Routes,
    /// Episodes of the first side with no partner on the second.
    pub unmatched_a: usize,
    /// … of the second side with none on the first.
    pub unmatched_b: usize,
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

    /// The sign test's exact two-sided p-value over the routes that lean.
    pub fn p_value(&self) -> f64 {
        two_sided_binomial_half(self.a_ahead.min(self.b_ahead), self.a_ahead + self.b_ahead)
    }
}

/// What two records must share to be a pair: the whole key, or all of it
/// but the repetition when a side is one chosen repetition.
fn match_key(k: &EpisodeKey, any_rep: bool) -> EpisodeKey {
    let mut k = k.clone();
    if any_rep {
        k.rep = 0;
    }
    k
}

/// Pairs `a`'s and `b`'s episodes under `score`, over the suite's columns
/// whose task is in `tasks` (all when empty).
pub fn pair(suite: &Suite, score: Score, tasks: &[&str], a: Side, b: Side) -> Pairing {
    let any_rep = a.rep.is_some() || b.rep.is_some();
    let (a, b) = (
        Side {
            rep: a.rep.or(b.rep),
            ..a
        },
        Side {
            rep: b.rep.or(a.rep),
            ..b
        },
    );
    // Key → (town, passed).
    let chosen = |s: Side<'_>| -> BTreeMap<EpisodeKey, (String, bool)> {
        s.records
            .iter()
            .filter(|r| s.rep.is_none_or(|rep| r.spec.key.rep == rep))
            .filter(|r| tasks.is_empty() || tasks.contains(&r.spec.key.task.as_str()))
            .map(|r| {
                let k = match_key(&r.spec.key, any_rep);
                (k, (r.spec.town.clone(), score.passes(r)))
            })
            .collect()
    };
    let (ma, mb) = (chosen(a), chosen(b));
    let mut per: BTreeMap<(String, String), Tally> = BTreeMap::new();
    let mut leads: BTreeMap<(String, usize), i64> = BTreeMap::new();
    let mut total = Tally::default();
    for (k, (town, pa)) in &ma {
        if let Some(&(_, pb)) = mb.get(k) {
            per.entry((k.condition.clone(), k.task.clone()))
                .or_default()
                .add(*pa, pb);
            total.add(*pa, pb);
            *leads.entry((town.clone(), k.pose)).or_default() += i64::from(*pa) - i64::from(pb);
        }
    }
    let bm = &suite.benchmark;
    let columns = bm
        .conditions
        .iter()
        .flat_map(|c| {
            bm.tasks
                .iter()
                .map(move |t| (c.name.clone(), t.name.clone()))
        })
        .filter_map(|col| per.remove(&col).map(|t| (col, t)))
        .collect();
    Pairing {
        score,
        columns,
        total,
        routes: Routes::of(leads.into_values()),
        unmatched_a: ma.len() - total.pairs(),
        unmatched_b: mb.len() - total.pairs(),
    }
}

impl Pairing {
    /// Markdown: one row per column and one for all pairs; `a` and `b`
    /// name the sides.
    pub fn markdown(&self, a: &str, b: &str) -> String {
        let mut s = format!(
            "**{} — episode by episode: A = {a}, B = {b}**\n\n\
             | condition | traffic | pairs | both | only A | only B | neither | A % | B % | McNemar p |\n\
             |---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.score.title()
        );
        let row = |c: &str, t: &str, x: &Tally| {
            format!(
                "| {c} | {t} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} |\n",
                x.pairs(),
                x.both,
                x.only_a,
                x.only_b,
                x.neither,
                x.rate_a(),
                x.rate_b(),
                p_text(x.p_value())
            )
        };
        for ((c, t), x) in &self.columns {
            s += &row(c, t, x);
        }
        s += &row("**all**", "", &self.total);
        let r = &self.routes;
        s += &format!(
            "\nA %, B %: share of the pairs passed (episodes weighted alike, not the tables' mean of cells). \
             By route (town × pose; one route's episodes in other weathers and traffic are not independent): \
             A ahead on {}, B ahead on {}, even on {}; sign test p = {}.\n",
            r.a_ahead,
            r.b_ahead,
            r.even,
            p_text(r.p_value())
        );
        if self.unmatched_a + self.unmatched_b > 0 {
            s += &format!(
                "\n{} episodes of A and {} of B have no partner and are not counted.\n",
                self.unmatched_a, self.unmatched_b
            );
        }
        s
    }
}

/// A p-value as text: small ones in powers of ten, not as zeros.
fn p_text(p: f64) -> String {
    if p >= 0.001 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_binomial_tail_matches_hand_values() {
        // n = 10, k = 2: 2·(1 + 10 + 45)/1024.
        let p = two_sided_binomial_half(2, 10);
        assert!((p - 112.0 / 1024.0).abs() < 1e-12, "{p}");
        // An even split, and no discordant pair at all, are no evidence.
        assert_eq!(two_sided_binomial_half(5, 10), 1.0);
        assert_eq!(two_sided_binomial_half(0, 0), 1.0);
        // All of 20 on one side: 2/2^20.
        let p = two_sided_binomial_half(0, 20);
        assert!((p - 2.0 / 1_048_576.0).abs() < 1e-18, "{p}");
    }

    #[test]
    fn thousands_of_pairs_neither_overflow_nor_vanish() {
        let p = two_sided_binomial_half(900, 2000);
        assert!(p.is_finite() && p > 0.0 && p < 1e-5, "{p}");
        let p = two_sided_binomial_half(999, 2000);
        assert!(p > 0.9 && p <= 1.0, "{p}");
    }

    #[test]
    fn routes_lean_by_their_summed_pairs() {
        let r = Routes::of([2, 1, -1, 0, 0, 3]);
        assert_eq!((r.a_ahead, r.b_ahead, r.even), (3, 1, 2));
        assert_eq!(r.p_value(), 2.0 * 5.0 / 16.0);
    }

    #[test]
    fn p_values_print_small_ones_in_powers_of_ten() {
        assert_eq!(p_text(0.5), "0.500");
        assert_eq!(p_text(2.0e-7), "2.0e-7");
    }
}
