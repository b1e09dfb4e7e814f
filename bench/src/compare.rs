//! `bench compare A B`: two drivers' results, or two repetitions of one,
//! episode by episode ([`bench::comparison`], over [`bench::pairs`]).

use std::path::PathBuf;

use anyhow::{Context, Result};
use bench::comparison::{self, Request};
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
    /// Folder for each score's map of who is ahead on which route
    /// (`<score>-<town>.png`).
    #[arg(long)]
    maps: Option<PathBuf>,
}

/// Prints (and writes, with `--out`) the paired tables.
pub fn run(args: &CompareArgs) -> Result<()> {
    let c = comparison::compare(&Request {
        a: &args.a,
        b: &args.b,
        reps: args.rep_a.zip(args.rep_b),
        scores: &args.score,
        suite: &args.suite,
    })?;
    for score in &c.without_pairs {
        eprintln!("{}: no pairs", score.title());
    }
    let md = c.markdown();
    if let Some(o) = &args.out {
        sim::fsutil::write_atomic(o, md.as_bytes())
            .with_context(|| format!("writing {}", o.display()))?;
    }
    println!("{md}");
    if let Some(dir) = &args.maps {
        for path in c.write_maps(dir)? {
            eprintln!("map: {}", path.display());
        }
    }
    Ok(())
}
