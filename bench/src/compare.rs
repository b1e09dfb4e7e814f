//! `bench compare A B`: two drivers' results, or two repetitions of one,
//! episode by episode ([`bench::pairs`]), for each score.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bench::pairs::{self, Side};
use bench::record::EpisodeRecord;
use bench::report;
use bench::shard;
use bench::suite::Suite;
use bench::table::Score;
use clap::Args;

/// What `bench compare` is given.
#[derive(Args)]
pub struct CompareArgs {
    /// The first driver's results folder (e.g. results/nocrash/mimic-sam-s13).
    a: PathBuf,
    /// The second driver's (the same folder, with --rep-a and --rep-b,
    /// compares two repetitions of one driver).
    b: PathBuf,
    /// Only this repetition of A (0-based); with repetitions chosen,
    /// episodes pair on route, weather and traffic task alone.
    #[arg(long, requires = "rep_b")]
    rep_a: Option<u32>,
    /// Only this repetition of B.
    #[arg(long, requires = "rep_a")]
    rep_b: Option<u32>,
    /// Scores to compare (default: no-crash, traffic-light, traffic-school).
    #[arg(long, value_enum, value_delimiter = ',')]
    score: Vec<Score>,
    /// The suite the results are of.
    #[arg(long, default_value = "nocrash")]
    suite: String,
    /// Markdown file to write (also printed).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Prints (and writes, with `--out`) the paired tables.
pub fn run(args: &CompareArgs) -> Result<()> {
    let suite = Suite::named(&args.suite)?;
    let (a, b) = (records(&args.a)?, records(&args.b)?);
    let scores = if args.score.is_empty() {
        report::suite_scores(&args.suite)
    } else {
        args.score.clone()
    };
    let name = |p: &Path, rep: Option<u32>| {
        let base = p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        rep.map_or(base.clone(), |r| format!("{base} (rep {r})"))
    };
    let (na, nb) = (name(&args.a, args.rep_a), name(&args.b, args.rep_b));
    let mut md = String::new();
    for score in scores {
        let side = |records, rep| Side { records, rep };
        let p = pairs::pair(
            &suite,
            score,
            score.tasks(),
            side(&a, args.rep_a),
            side(&b, args.rep_b),
        );
        if p.total.pairs() == 0 {
            eprintln!("{}: no pairs", score.title());
            continue;
        }
        md += &p.markdown(&na, &nb);
        md += "\n";
    }
    if md.is_empty() {
        bail!(
            "{} and {}: no episode of one has a partner in the other (same condition, traffic, weather, route{} in suite {})",
            args.a.display(),
            args.b.display(),
            if args.rep_a.is_some() {
                ""
            } else {
                ", repetition and traffic seed"
            },
            args.suite
        );
    }
    if let Some(o) = &args.out {
        sim::fsutil::write_atomic(o, md.as_bytes())
            .with_context(|| format!("writing {}", o.display()))?;
    }
    println!("{md}");
    Ok(())
}

/// A driver folder's records; an error naming it when it has none.
fn records(dir: &Path) -> Result<Vec<EpisodeRecord>> {
    let recs = shard::read_all(dir)?;
    if recs.is_empty() {
        bail!(
            "{}: no episodes.jsonl with records (a driver's folder under results/<suite>/)",
            dir.display()
        );
    }
    Ok(recs)
}
