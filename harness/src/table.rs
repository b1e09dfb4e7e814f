//! The paper's tables from episode records: success rates per
//! (condition, task) cell as `mean ± std` over repetitions (sample std,
//! ddof = 1, as SAM's `compute_trafficschool.py`), a Mean column, and
//! km driven per infraction.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::record::EpisodeRecord;
use crate::suite::Suite;

/// Which rule makes an episode a success.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
pub enum Score {
    /// Arrived in time without a collision.
    NoCrash,
    /// NoCrash success and no red-light crossing (SAM's "NoTraffLight").
    TrafficLight,
    /// NoCrash success and no red light, opposite-lane or off-road
    /// infraction.
    TrafficSchool,
    /// Arrived in time (CoRL2017; collisions do not end episodes).
    Success,
}

impl Score {
    /// Whether `r` passes.
    pub fn passes(self, r: &EpisodeRecord) -> bool {
        let c = &r.counts;
        match self {
            Score::NoCrash | Score::Success => r.success,
            Score::TrafficLight => r.success && c.red_lights == 0,
            Score::TrafficSchool => {
                r.success && c.red_lights == 0 && c.otherlane == 0 && c.offroad == 0
            }
        }
    }

    /// The traffic tasks its tables keep (all of the suite's when empty):
    /// Traffic-light judges NoCrash's Empty task alone.
    pub fn tasks(self) -> &'static [&'static str] {
        match self {
            Score::TrafficLight => &["Empty"],
            _ => &[],
        }
    }

    /// Its name on the command line (`--score`), in file names and in
    /// Python: what clap's `ValueEnum` derive calls it.
    pub fn name(self) -> &'static str {
        match self {
            Score::NoCrash => "no-crash",
            Score::TrafficLight => "traffic-light",
            Score::TrafficSchool => "traffic-school",
            Score::Success => "success",
        }
    }

    /// Title of its table.
    pub fn title(self) -> &'static str {
        match self {
            Score::NoCrash => "NoCrash success rate (%)",
            Score::TrafficLight => {
                "Traffic-light: NoCrash Empty success without running a red light (%)"
            }
            Score::TrafficSchool => "Traffic-school success rate (%)",
            Score::Success => "Success rate (%)",
        }
    }
}

/// `mean ± std` over repetitions (std `None` with one repetition).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// Mean, %.
    pub mean: f64,
    /// Sample standard deviation, %.
    pub std: Option<f64>,
    /// Repetitions.
    pub reps: usize,
    /// Episodes in all.
    pub episodes: usize,
}

impl Cell {
    /// From per-repetition values.
    pub fn of(values: &[f64], episodes: usize) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let std = (values.len() > 1)
            .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        Some(Self {
            mean,
            std,
            reps: values.len(),
            episodes,
        })
    }

    fn text(&self, decimals: usize) -> String {
        match self.std {
            Some(s) => format!("{:.*} ± {:.*}", decimals, self.mean, decimals, s),
            None => format!("{:.*}", decimals, self.mean),
        }
    }
}

/// One driver's row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    /// Driver name.
    pub driver: String,
    /// Cells, in the table's column order.
    pub cells: Vec<Option<Cell>>,
    /// The Mean column.
    pub mean: Option<Cell>,
}

/// A results table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Table {
    /// Title.
    pub title: String,
    /// Column groups (conditions) and their columns (tasks).
    pub columns: Vec<(String, String)>,
    /// Rows.
    pub rows: Vec<Row>,
}

/// The table of `score` over `tasks` (all the suite's when empty).
pub fn table(
    suite: &Suite,
    score: Score,
    tasks: &[&str],
    runs: &[(String, Vec<EpisodeRecord>)],
) -> Table {
    let b = &suite.benchmark;
    let columns: Vec<(String, String)> = b
        .conditions
        .iter()
        .flat_map(|c| {
            b.tasks
                .iter()
                .filter(|t| tasks.is_empty() || tasks.contains(&t.name.as_str()))
                .map(move |t| (c.name.clone(), t.name.clone()))
        })
        .collect();
    let rows = runs
        .iter()
        .map(|(driver, recs)| {
            // (column, rep) → (passed, total)
            let mut tally: BTreeMap<(usize, u32), (usize, usize)> = BTreeMap::new();
            for r in recs {
                if let Some(col) = columns
                    .iter()
                    .position(|(c, t)| *c == r.spec.key.condition && *t == r.spec.key.task)
                {
                    let e = tally.entry((col, r.spec.key.rep)).or_default();
                    e.0 += usize::from(score.passes(r));
                    e.1 += 1;
                }
            }
            let cells: Vec<Option<Cell>> = (0..columns.len())
                .map(|col| {
                    let per_rep: Vec<(f64, usize)> = tally
                        .range((col, 0)..=(col, u32::MAX))
                        .map(|(_, &(p, n))| (100.0 * p as f64 / n as f64, n))
                        .collect();
                    let v: Vec<f64> = per_rep.iter().map(|x| x.0).collect();
                    Cell::of(&v, per_rep.iter().map(|x| x.1).sum())
                })
                .collect();
            // Mean column: the mean over cells within each repetition, then
            // mean ± std over repetitions; only over repetitions that have
            // every cell.
            let reps: Vec<u32> = {
                let mut r: Vec<u32> = tally.keys().map(|k| k.1).collect();
                r.sort_unstable();
                r.dedup();
                r
            };
            let mut per_rep = Vec::new();
            for rep in reps {
                let vals: Vec<f64> = (0..columns.len())
                    .filter_map(|col| {
                        tally
                            .get(&(col, rep))
                            .map(|&(p, n)| 100.0 * p as f64 / n as f64)
                    })
                    .collect();
                if vals.len() == columns.len() {
                    per_rep.push(vals.iter().sum::<f64>() / vals.len() as f64);
                }
            }
            let total = cells.iter().flatten().map(|c| c.episodes).sum();
            Row {
                driver: driver.clone(),
                cells,
                mean: Cell::of(&per_rep, total),
            }
        })
        .collect();
    Table {
        title: score.title().into(),
        columns,
        rows,
    }
}

impl Table {
    /// Markdown, one row per driver; `extra` rows (published numbers) are
    /// appended as given.
    pub fn markdown(&self, extra: &[(String, Vec<String>)]) -> String {
        let mut s = format!("**{}**\n\n| driver |", self.title);
        for (c, t) in &self.columns {
            s += &format!(" {c} {t} |");
        }
        s += " Mean |\n|---|";
        for _ in 0..=self.columns.len() {
            s += "---:|";
        }
        s += "\n";
        for r in &self.rows {
            s += &format!("| {} |", r.driver);
            for c in &r.cells {
                s += &format!(" {} |", c.map_or("–".into(), |c| c.text(0)));
            }
            s += &format!(" {} |\n", r.mean.map_or("–".into(), |c| c.text(1)));
        }
        for (name, cells) in extra {
            s += &format!("| {name} |");
            for c in cells {
                s += &format!(" {c} |");
            }
            s += "\n";
        }
        s
    }

    /// CSV: driver, condition, task, mean, std, reps, episodes.
    pub fn csv(&self) -> String {
        let mut s = String::from("driver,condition,task,mean,std,reps,episodes\n");
        for r in &self.rows {
            let cols = self
                .columns
                .iter()
                .map(|(c, t)| (c.as_str(), t.as_str()))
                .chain([("Mean", "")]);
            for ((c, t), cell) in cols.zip(r.cells.iter().chain([&r.mean])) {
                if let Some(x) = cell {
                    s += &format!(
                        "{},{},{},{:.2},{},{},{}\n",
                        r.driver,
                        c,
                        t,
                        x.mean,
                        x.std.map_or(String::new(), |v| format!("{v:.2}")),
                        x.reps,
                        x.episodes
                    );
                }
            }
        }
        s
    }
}

/// CILRS's traffic-light success: green crossings / all crossings, %, per
/// condition (over every task given).
pub fn green_share(
    suite: &Suite,
    recs: &[EpisodeRecord],
    tasks: &[&str],
) -> Vec<(String, Option<f64>)> {
    suite
        .benchmark
        .conditions
        .iter()
        .map(|c| {
            let (g, r) = recs
                .iter()
                .filter(|e| {
                    e.spec.key.condition == c.name
                        && (tasks.is_empty() || tasks.contains(&e.spec.key.task.as_str()))
                })
                .fold((0u64, 0u64), |(g, r), e| {
                    (
                        g + e.counts.green_lights as u64,
                        r + e.counts.red_lights as u64,
                    )
                });
            (
                c.name.clone(),
                (g + r > 0).then(|| 100.0 * g as f64 / (g + r) as f64),
            )
        })
        .collect()
}

/// Km driven per infraction, by type, over all records (`∞` when none).
pub fn km_per_infraction(recs: &[EpisodeRecord]) -> Vec<(&'static str, f64, u64)> {
    let km: f64 = recs.iter().map(|r| r.driven_km).sum();
    let sum = |f: &dyn Fn(&EpisodeRecord) -> u32| recs.iter().map(|r| f(r) as u64).sum::<u64>();
    let collided = |r: &EpisodeRecord, k: crate::judge::Class| {
        u32::from(matches!(r.end, crate::judge::End::Collision(c) if c == k))
    };
    let items: [(&str, u64); 8] = [
        (
            "vehicle collision",
            sum(&|r| {
                r.counts
                    .vehicle_collisions
                    .max(collided(r, crate::judge::Class::Vehicle))
            }),
        ),
        (
            "pedestrian collision",
            sum(&|r| {
                r.counts
                    .pedestrian_collisions
                    .max(collided(r, crate::judge::Class::Pedestrian))
            }),
        ),
        (
            "other collision",
            sum(&|r| {
                r.counts
                    .other_collisions
                    .max(collided(r, crate::judge::Class::Other))
            }),
        ),
        ("red light", sum(&|r| r.counts.red_lights)),
        ("  of which on yellow", sum(&|r| r.counts.yellow_lights)),
        (
            "  of which unavoidable (yellow inside the braking distance)",
            sum(&|r| r.counts.unavoidable_yellows),
        ),
        ("opposite lane", sum(&|r| r.counts.otherlane)),
        ("off road", sum(&|r| r.counts.offroad)),
    ];
    items
        .into_iter()
        .map(|(n, c)| (n, if c == 0 { f64::INFINITY } else { km / c as f64 }, c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::Score;
    use clap::ValueEnum;

    /// File names and Python use `Score::name`; the command line clap's
    /// names: one spelling for both.
    #[test]
    fn score_names_are_the_command_lines() {
        for s in Score::value_variants() {
            let clap = s.to_possible_value().expect("no skipped variant");
            assert_eq!(s.name(), clap.get_name());
            assert_eq!(Score::from_str(s.name(), false), Ok(*s));
        }
    }
}
