//! Commands about the training data: recording it (`collect`) and checking,
//! summarising or exporting what was recorded (`dataset verify`, `stats`,
//! `export`). They are grouped because each writes or reads a dataset
//! directory of recorded episodes.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use meter::Meter;
use sim::collect::{CollectConfig, CollectReport, Split};
use sim::fsutil;
use sim::weather;
use sim::world::FRAME_DT;

use crate::common::emit;

/// `sim collect`: collect the training set.
#[derive(clap::Args)]
pub struct CollectArgs {
    /// Which set: train (10 h by default) or val (1 h, other seeds).
    #[arg(long, value_enum, default_value = "train")]
    split: SplitArg,
    /// Hours of 10 Hz frames (default: 10 for train, 1 for val).
    #[arg(long)]
    hours: Option<f64>,
    /// Town.
    #[arg(long, default_value = "Town01")]
    town: String,
    /// Weather ids.
    #[arg(long, value_delimiter = ',', default_values_t = weather::TRAIN)]
    weathers: Vec<u8>,
    /// NPC vehicles per episode, MIN..MAX.
    #[arg(long, default_value = "30..60", value_parser = parse_inclusive_range::<usize>)]
    vehicles: (usize, usize),
    /// Pedestrians per episode, MIN..MAX.
    #[arg(long, default_value = "50..100", value_parser = parse_inclusive_range::<usize>)]
    pedestrians: (usize, usize),
    /// Episode length in seconds, MIN..MAX.
    #[arg(long, default_value = "60..300", value_parser = parse_inclusive_range::<f64>)]
    episode_seconds: (f64, f64),
    /// Collection seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The expert waits this many metres further before the stop line of a
    /// light that is not green (0: the usual stop, the shipped networks'
    /// data; 13: where its own light's lamps are in the camera's view).
    #[arg(long, default_value_t = 0.0)]
    light_setback: f64,
    /// Output directory (default: data/<split>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads, each with a world and a renderer (default: one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Collect only shard I of N (0-based, e.g. 0/4), or `env` for a Slurm
    /// array task or a Kubernetes Indexed Job: episodes I, I+N, I+2N, …
    /// until they hold 1/N of the hours, into the same --out as the other
    /// shards (a shared file system across machines).
    #[arg(long, value_parser = sim::shard::Shard::parse)]
    shard: Option<sim::shard::Shard>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SplitArg {
    Train,
    Val,
}

/// `sim dataset`: check, summarise or export a collected dataset.
#[derive(clap::Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    command: DatasetCmd,
}

#[derive(Subcommand)]
enum DatasetCmd {
    /// Check every file and frame; exits non-zero on any damage.
    Verify(VerifyArgs),
    /// Hours, frames per command and weather, intention and control histograms.
    Stats(StatsArgs),
    /// Write the dataset in another layout.
    Export(ExportArgs),
}

/// `sim dataset verify`.
#[derive(clap::Args)]
struct VerifyArgs {
    /// Dataset directory.
    dir: PathBuf,
}

/// `sim dataset stats`.
#[derive(clap::Args)]
struct StatsArgs {
    /// Dataset directory.
    dir: PathBuf,
    /// Where to draw the histograms (default: DIR/stats.png).
    #[arg(long)]
    png: Option<PathBuf>,
}

/// `sim dataset export`.
#[derive(clap::Args)]
struct ExportArgs {
    /// Target layout.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Dataset directory.
    dir: PathBuf,
    /// Output directory.
    out: PathBuf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ExportFormat {
    /// coiltraine's episode folders of PNGs and JSON.
    Coil,
}

/// Parses an inclusive range `A..B` (also written `A..=B`) or a single
/// value `A` (meaning `A..A`); the minimum may not be above the maximum.
fn parse_inclusive_range<T: std::str::FromStr + PartialOrd + Copy>(
    s: &str,
) -> Result<(T, T), String> {
    let parse = |x: &str| {
        x.trim()
            .parse::<T>()
            .map_err(|_| format!("{x:?} is not a number"))
    };
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (parse(a)?, parse(b.trim_start_matches('='))?),
        None => {
            let v = parse(s)?;
            (v, v)
        }
    };
    if a > b {
        return Err(format!("{s:?}: the minimum is above the maximum"));
    }
    Ok((a, b))
}

/// `sim collect`: the paper's settings for the split, overridden by the
/// flags given, collected into `--out` with a progress meter.
pub fn run_collect(args: CollectArgs) -> Result<()> {
    let shard = args.shard;
    let (cfg, out, workers) = collect_setup(args);
    let bar = Meter::new("collect", cfg.shard_target(shard), "frames");
    let first = std::sync::atomic::AtomicBool::new(true);
    let report = sim::collect::collect_shard(&cfg, &out, workers, shard, &|pos, _| {
        bar.set_position(pos);
        bar.set_message(format!("{:.2} h", pos as f64 * FRAME_DT / 3600.0));
        if first.swap(false, std::sync::atomic::Ordering::Relaxed) {
            bar.rebase();
        }
    })
    .with_context(|| format!("collecting into {}", out.display()))?;
    bar.finish();
    let mut text = String::new();
    collect_summary(&mut text, &out, workers, &report)?;
    emit(&text)
}

/// The collection settings, output directory and worker count the flags ask for.
fn collect_setup(args: CollectArgs) -> (CollectConfig, PathBuf, usize) {
    let CollectArgs {
        split,
        hours,
        town,
        weathers,
        vehicles,
        pedestrians,
        episode_seconds,
        seed,
        light_setback,
        out,
        workers,
        shard: _,
    } = args;
    let split = match split {
        SplitArg::Train => Split::Train,
        SplitArg::Val => Split::Val,
    };
    let mut cfg = CollectConfig::paper(split);
    if let Some(h) = hours {
        cfg.hours = h;
    }
    cfg.town = town;
    cfg.weathers = weathers;
    cfg.vehicles = vehicles;
    cfg.pedestrians = pedestrians;
    cfg.episode_seconds = episode_seconds;
    cfg.seed = seed;
    cfg.light_setback_m = light_setback;
    let out = out.unwrap_or_else(|| {
        PathBuf::from("data").join(match split {
            Split::Train => "train",
            Split::Val => "val",
        })
    });
    let workers =
        workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    (cfg, out, workers)
}

/// `sim collect`'s summary: the dataset as it now stands and, if this run
/// added frames, its rate and where a frame's time went.
fn collect_summary(
    text: &mut String,
    out: &std::path::Path,
    workers: usize,
    report: &CollectReport,
) -> Result<()> {
    let t = report.timing;
    let busy = t.world + t.expert + t.render + t.write;
    writeln!(
        text,
        "{}: {} episodes, {} frames ({:.2} h), {:.1} KB per frame; {} episodes discarded{}",
        out.display(),
        report.episodes,
        report.frames,
        report.frames as f64 * FRAME_DT / 3600.0,
        report.bytes as f64 / report.frames.max(1) as f64 / 1000.0,
        report.discarded,
        if report.reasons.is_empty() {
            String::new()
        } else {
            format!(" ({:?} in this run)", report.reasons)
        }
    )?;
    if report.new_frames > 0 {
        writeln!(
            text,
            "this run: {} frames in {:.1} s = {:.0} frames/s with {workers} workers; time per frame: world {:.2} ms, expert {:.2} ms, camera {:.2} ms, encode + write {:.2} ms ({:.0} % camera)",
            report.new_frames,
            report.wall_s,
            report.new_frames as f64 / report.wall_s,
            1000.0 * t.world / report.new_frames as f64,
            1000.0 * t.expert / report.new_frames as f64,
            1000.0 * t.render / report.new_frames as f64,
            1000.0 * t.write / report.new_frames as f64,
            100.0 * t.render / busy.max(1e-9)
        )?;
    }
    Ok(())
}

/// `sim dataset ...`.
pub fn run_dataset(args: DatasetArgs) -> Result<()> {
    match args.command {
        DatasetCmd::Verify(args) => run_verify(args),
        DatasetCmd::Stats(args) => run_stats(args),
        DatasetCmd::Export(args) => run_export(args),
    }
}

/// `sim dataset verify`: prints every damaged file's problem and fails if
/// there is one.
fn run_verify(args: VerifyArgs) -> Result<()> {
    let VerifyArgs { dir } = args;
    let files =
        sim::dataset::episodes(&dir).with_context(|| format!("reading {}", dir.display()))?;
    let bar = Meter::new("verify", files.len() as u64, "episodes");
    let started = std::time::Instant::now();
    let r = sim::dataset::verify(&dir, &|_| bar.inc(1))?;
    bar.finish();
    let secs = started.elapsed().as_secs_f64();
    if !r.problems.is_empty() {
        for p in &r.problems {
            eprintln!("error: {p}");
        }
        bail!(
            "{}: {} of {} episode files are damaged",
            dir.display(),
            r.problems.len(),
            r.episodes
        );
    }
    let mut text = String::new();
    writeln!(
        text,
        "{}: {} episodes, {} frames ({:.2} h), all checksums and images good ({:.0} frames/s decoded)",
        dir.display(),
        r.episodes,
        r.frames,
        r.frames as f64 * FRAME_DT / 3600.0,
        r.frames as f64 / secs
    )?;
    emit(&text)
}

/// `sim dataset stats`: the report on stdout, the histograms as a PNG.
fn run_stats(args: StatsArgs) -> Result<()> {
    let StatsArgs { dir, png } = args;
    let s = sim::dataset::stats::gather(&dir)?;
    let mut text = sim::dataset::stats::report(&s);
    let png = png.unwrap_or_else(|| dir.join("stats.png"));
    let img = sim::dataset::stats::picture(&s);
    fsutil::write_png(&png, &img).with_context(|| format!("writing {}", png.display()))?;
    writeln!(text, "wrote {}", png.display())?;
    emit(&text)
}

/// `sim dataset export`: in coiltraine's layout, the one format there is.
fn run_export(args: ExportArgs) -> Result<()> {
    let ExportArgs {
        format: ExportFormat::Coil,
        dir,
        out,
    } = args;
    let files =
        sim::dataset::episodes(&dir).with_context(|| format!("reading {}", dir.display()))?;
    let bar = Meter::new("export", files.len() as u64, "episodes");
    let (eps, frames) = sim::dataset::coil::export(&dir, &out, &|_| bar.inc(1))?;
    bar.finish();
    let mut text = String::new();
    writeln!(
        text,
        "wrote {eps} episodes, {frames} frames in coiltraine's layout to {}",
        out.display()
    )?;
    emit(&text)
}
