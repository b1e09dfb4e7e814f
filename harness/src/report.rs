//! The markdown (and CSV and JSON) a run files beside its records, and the
//! report over every driver of a results directory: what `bench` prints
//! after a run and `bench report` gathers, and what the Python package's
//! `samdrive.bench` gives back — one text for every runner.

use std::path::{Path, PathBuf};

use crate::published;
use crate::record::{EpisodeRecord, RecordError};
use crate::shard;
use crate::suite::{Suite, SuiteError};
use crate::table::{self, Score};

/// Why tables cannot be made or filed.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A table file could not be written.
    #[error("writing {0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// Records could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A suite could not be read.
    #[error(transparent)]
    Suite(#[from] SuiteError),
    /// Nothing to report.
    #[error("{0}: no results (run `bench nocrash` first)")]
    Empty(PathBuf),
}

/// The scores each benchmark command tables, and the tasks they keep.
pub fn scores_of(command: &str) -> (&'static [Score], &'static [&'static str]) {
    match command {
        "traffic-light" => (&[Score::TrafficLight], Score::TrafficLight.tasks()),
        "traffic-school" => (&[Score::TrafficSchool, Score::NoCrash], &[]),
        "corl2017" | "corl2017-sam" => (&[Score::Success], &[]),
        _ => (&[Score::NoCrash], &[]),
    }
}

/// The scores a suite's episodes are judged by: NoCrash's three, or
/// arrival alone (the CoRL suites, where collisions do not end episodes).
pub fn suite_scores(suite: &str) -> Vec<Score> {
    if suite == "nocrash" {
        vec![Score::NoCrash, Score::TrafficLight, Score::TrafficSchool]
    } else {
        vec![Score::Success]
    }
}

/// The traffic tasks a run of `command` drives, given the user's
/// `traffic` filter: a command whose tables keep fixed tasks
/// ([`scores_of`]: Traffic-light, NoCrash's Empty task) drives those and
/// refuses a filter asking for others; every other command keeps the
/// filter.
pub fn tasks_for(command: &str, traffic: Vec<String>) -> Result<Vec<String>, String> {
    let (_, fixed) = scores_of(command);
    if fixed.is_empty() {
        return Ok(traffic);
    }
    if traffic
        .iter()
        .any(|t| !fixed.iter().any(|f| f.eq_ignore_ascii_case(t)))
    {
        return Err("the Traffic-light benchmark is NoCrash's Empty task only".into());
    }
    Ok(fixed.iter().map(|t| t.to_string()).collect())
}

/// Writes one run's tables into `dir` — `<score>.csv` and `<score>.json`
/// per score, all of them as markdown in `<name>.md` — and returns the
/// markdown.
pub fn file_tables(
    dir: &Path,
    name: &str,
    suite: &Suite,
    driver: &str,
    recs: &[EpisodeRecord],
    scores: &[Score],
    tasks: &[&str],
) -> Result<String, ReportError> {
    let runs = vec![(driver.to_string(), recs.to_vec())];
    let mut md = String::new();
    for &score in scores {
        let t = table::table(suite, score, tasks, &runs);
        md += &t.markdown(&[]);
        md += "\n";
        let stem = format!("{score:?}").to_lowercase();
        write(&dir.join(format!("{stem}.csv")), t.csv().as_bytes())?;
        let json = serde_json::to_vec_pretty(&t).expect("tables serialise");
        write(&dir.join(format!("{stem}.json")), &json)?;
    }
    if scores.contains(&Score::TrafficLight) {
        md += &green_shares(suite, recs, tasks);
    }
    md += &infractions(recs);
    write(&dir.join(format!("{name}.md")), md.as_bytes())?;
    Ok(md)
}

/// The share of light crossings made on green, per condition: CILRS's
/// traffic-light success, which the paper's table compares against.
pub fn green_shares(suite: &Suite, recs: &[EpisodeRecord], tasks: &[&str]) -> String {
    let mut md = String::from(
        "**Light crossings on green (CILRS's traffic-light success, %)**\n\n| condition | green share |\n|---|---:|\n",
    );
    for (c, v) in table::green_share(suite, recs, tasks) {
        md += &format!(
            "| {c} | {} |\n",
            v.map_or("no crossing".into(), |v| format!("{v:.1}"))
        );
    }
    md += "\n";
    md
}

/// Km driven per infraction, as a markdown table.
pub fn infractions(recs: &[EpisodeRecord]) -> String {
    let km: f64 = recs.iter().map(|r| r.driven_km).sum();
    let mut s = format!(
        "**Km driven per infraction** ({km:.1} km in {} episodes)\n\n| infraction | count | km per |\n|---|---:|---:|\n",
        recs.len()
    );
    for (name, per, n) in table::km_per_infraction(recs) {
        let per = if per.is_finite() {
            format!("{per:.2}")
        } else {
            "–".into()
        };
        s += &format!("| {name} | {n} | {per} |\n");
    }
    s
}

/// Every driver's records under `dir/<suite>/`, by driver folder name.
fn runs_of(suite_dir: &Path) -> Result<Vec<(String, Vec<EpisodeRecord>)>, ReportError> {
    let Ok(entries) = std::fs::read_dir(suite_dir) else {
        return Ok(Vec::new());
    };
    let mut names: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    names.sort();
    let mut runs = Vec::new();
    for d in names {
        if !shard::result_files(&d).is_empty() {
            let name = d.file_name().unwrap_or_default().to_string_lossy();
            runs.push((name.into_owned(), shard::read_all(&d)?));
        }
    }
    Ok(runs)
}

/// The tables of every driver under a results directory (`results/`),
/// beside the paper's numbers, as one markdown document.
pub fn report(dir: &Path) -> Result<String, ReportError> {
    let mut md = String::from("# Benchmark report\n\n");
    let published = published::tables();
    let mut any = false;
    for name in ["nocrash", "corl2017", "corl2017-sam"] {
        let runs = runs_of(&dir.join(name))?;
        if runs.is_empty() {
            continue;
        }
        any = true;
        let suite = Suite::named(name)?;
        md += &format!("## {}\n\n", suite.name);
        for score in suite_scores(name) {
            let extra = match score {
                Score::NoCrash => published::rows(&published.nocrash),
                Score::TrafficLight => published::rows(&published.traffic_light),
                Score::TrafficSchool => published::rows(&published.traffic_school),
                Score::Success if name == "corl2017-sam" => {
                    published::rows(&published.corl2017_sam)
                }
                Score::Success => vec![],
            };
            md += &table::table(&suite, score, score.tasks(), &runs).markdown(&extra);
            md += "\n";
        }
        if name == "nocrash" {
            md += &halves(&suite, &runs, &published);
        }
        for (driver, recs) in &runs {
            md += &format!("_{driver}_ — ");
            md += &infractions(recs);
            md += "\n";
        }
    }
    if !any {
        return Err(ReportError::Empty(dir.to_path_buf()));
    }
    Ok(md)
}

/// NoCrash and Traffic-school in the paper's half-table layouts: the new
/// town (its Table 4, the comparison of the ways of using the side tasks)
/// and the training town (the supplementary versions), each with its own
/// mean, ours beside the paper's rows.
fn halves(
    suite: &Suite,
    runs: &[(String, Vec<EpisodeRecord>)],
    published: &published::PublishedTables,
) -> String {
    let mut md = String::new();
    let layouts = [
        (
            "New town (the paper's Table 4 layout)",
            ["New town", "New town/weather"],
            6..12,
        ),
        (
            "Training town (the supplementary layout)",
            ["Training", "New weather"],
            0..6,
        ),
    ];
    for (title, conditions, cells) in layouts {
        let mut part = suite.clone();
        part.benchmark
            .conditions
            .retain(|c| conditions.contains(&c.name.as_str()));
        if part.benchmark.conditions.len() != conditions.len() {
            continue;
        }
        md += &format!("### {title}\n\n");
        for (score, list) in [
            (Score::NoCrash, &published.nocrash),
            (Score::TrafficSchool, &published.traffic_school),
        ] {
            let extra = published::part(list, cells.clone());
            md += &table::table(&part, score, &[], runs).markdown(&extra);
            md += "\n";
        }
    }
    md
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    sim::fsutil::write_atomic(path, bytes).map_err(|e| ReportError::Io(path.to_path_buf(), e))
}
