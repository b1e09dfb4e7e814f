//! `bench`: the paper's closed-loop benchmarks and tables.

use std::collections::BTreeSet;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use bench::driver_spec::DriverSpec;
use bench::folder;
use bench::lockstep;
use bench::machine::Machine;
use bench::progress::Progress;
use bench::record::{EpisodeKey, EpisodeRecord, EpisodeSpec, Results};
use bench::report;
use bench::runner::{self, Filter, Run, Underway};
use bench::shard::{self, Shard};
use bench::suite::Suite;
use bench::table::Score;
use clap::{Args, Parser, Subcommand};

mod compare;

/// Lockstep slots for network drivers unless `--batch` says otherwise.
const DEFAULT_BATCH: usize = 32;

#[derive(Parser)]
#[command(
    name = "bench",
    about = "NoCrash, Traffic-light, Traffic-school and CoRL2017 (CARLA's and SAM's) in closed loop"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// NoCrash: 4 conditions × Empty/Regular/Dense × 25 routes.
    Nocrash(RunArgs),
    /// Traffic-light: NoCrash's Empty episodes, judged on red lights.
    TrafficLight(RunArgs),
    /// Traffic-school: NoCrash episodes with no red light, opposite-lane or off-road infraction.
    TrafficSchool(RunArgs),
    /// CoRL2017: straight, one turn, navigation, navigation with traffic.
    Corl2017(RunArgs),
    /// CoRL2017 as the SAM repository runs it: navigation without and with
    /// traffic ("Static" / "Dynamic"), 5 km/h + 10 s timeouts (the
    /// paper's supplementary Table 6).
    #[command(name = "corl2017-sam")]
    Corl2017Sam(RunArgs),
    /// Two drivers' results, or two repetitions of one, episode by
    /// episode: pairs passed by both, by one only, by neither, McNemar's
    /// exact test, and a sign test over the routes.
    Compare(compare::CompareArgs),
    /// Tables of every driver under a results directory, with the paper's numbers.
    Report {
        /// The results directory (`results/`).
        #[arg(default_value = "results")]
        dir: PathBuf,
        /// Markdown file to write (also printed).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum DrivePrecision {
    Fp32,
    Bf16,
}

#[derive(Args, Clone)]
struct RunArgs {
    /// A shipped network (sam, the default: the paper's method; sam-nm,
    /// squeeze, cilrs, res-nm: models/*-cpu); expert (the privileged ceiling); or your own run, squeeze:RUN_DIR, mimic:RUN_DIR,
    /// sam-nm:RUN_DIR, cilrs:RUN_DIR, control-mimic:RUN_DIR, res-nm:RUN_DIR, multi-task:RUN_DIR or net:RUN_DIR, with @stale (default), @best or @last
    /// for the checkpoint.
    #[arg(long, default_value = "sam")]
    driver: DriverSpec,
    /// Repetitions, each with its own traffic seeds (the paper: 3).
    #[arg(long, default_value_t = 3)]
    reps: u32,
    /// Run only the repetitions from this one on (0-based): `--reps 3
    /// --first-rep 2` runs the third alone, to add it to the first two run
    /// elsewhere or earlier; the tables cover the repetitions run.
    #[arg(long, default_value_t = 0)]
    first_rep: u32,
    /// Only these conditions (comma-separated names, e.g. "Training,New town").
    #[arg(long, value_delimiter = ',')]
    conditions: Vec<String>,
    /// Only these traffic tasks (e.g. "Empty,Regular").
    #[arg(long, value_delimiter = ',')]
    traffic: Vec<String>,
    /// Only these route indices, `A..B` (e.g. 0..5).
    #[arg(long, value_parser = parse_range)]
    routes: Option<std::ops::Range<usize>>,
    /// Parallel episodes (default: one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Episodes driven side by side in lockstep, one batched network call
    /// per frame (network drivers; default 32, measured fastest here);
    /// 1 runs one episode per worker with batch-1 inference.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    batch: Option<u32>,
    /// libtorch threads: per worker with --batch 1 (default 1), for the
    /// batched call otherwise (default: one per core).
    #[arg(long)]
    threads: Option<i32>,
    /// Numbers a network drives with (lockstep batches only): fp32 as
    /// trained, or bf16 (faster on AMX / AVX-512-BF16 CPUs, slightly
    /// different controls). Results are filed apart (`<driver>-bf16`).
    #[arg(long, value_enum, default_value = "fp32")]
    precision: DrivePrecision,
    /// Base seed of the traffic.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where results go.
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// A suite file to use instead of the built-in one.
    #[arg(long)]
    suite: Option<PathBuf>,
    /// Bird's-eye and camera GIFs (last 30 s) of: failures, all or none.
    #[arg(long, value_enum, default_value = "failures")]
    videos: bench::video::Videos,
    /// Run only shard I of N (0-based, e.g. 0/4), or `env` for a Slurm array
    /// task or a Kubernetes Indexed Job; each shard files its episodes in
    /// episodes.shard-I-of-N.jsonl and the tables read every shard's file.
    #[arg(long, value_parser = Shard::parse)]
    shard: Option<Shard>,
}

fn parse_range(s: &str) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("'{s}': expected A..B"))?;
    let a: usize = a.parse().map_err(|_| format!("'{s}': bad start"))?;
    let b: usize = b.parse().map_err(|_| format!("'{s}': bad end"))?;
    if a >= b {
        return Err(format!("'{s}': empty range"));
    }
    Ok(a..b)
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match Cli::parse().cmd {
        Cmd::Nocrash(a) => run_suite("nocrash", a, "nocrash"),
        Cmd::TrafficLight(mut a) => {
            a.traffic =
                report::tasks_for("traffic-light", a.traffic).map_err(anyhow::Error::msg)?;
            run_suite("nocrash", a, "traffic-light")
        }
        Cmd::TrafficSchool(a) => run_suite("nocrash", a, "traffic-school"),
        Cmd::Corl2017(a) => run_suite("corl2017", a, "corl2017"),
        Cmd::Corl2017Sam(a) => run_suite("corl2017-sam", a, "corl2017-sam"),
        Cmd::Compare(a) => compare::run(&a),
        Cmd::Report { dir, out } => write_report(&dir, out.as_deref()),
    }
}

/// Runs one suite for one driver and files the tables of `command`
/// (`nocrash`, `traffic-light`, …): each step is a helper below, in the
/// order their checks and messages must come.
fn run_suite(name: &str, a: RunArgs, command: &str) -> Result<()> {
    let (scores, tasks) = report::scores_of(command);
    let job = prepare(name, &a)?;
    announce(&job);
    let (timings, wall) = run_episodes(&a, &job)?;
    let recs = shard::read_planned(&job.dir, &job.wanted)?;
    report_speed(&job, &recs, timings, wall);
    write_tables(command, &job, &recs, scores, tasks)
}

/// What a suite run has settled before its first episode, so that running,
/// reporting and tabling each take one argument instead of ten.
struct Job {
    /// The suite the episodes come from.
    suite: Suite,
    /// Every episode of the plan (all shards): the tables cover these.
    wanted: BTreeSet<EpisodeKey>,
    /// This run's part of the plan.
    specs: Vec<EpisodeSpec>,
    /// Whether the network drives in bfloat16.
    bf16: bool,
    /// The driver's name in the results (`-bf16` runs are filed apart).
    driver_name: String,
    /// Where this driver's results for the suite go.
    dir: PathBuf,
    /// This run's results file, knowing what every shard has done.
    results: Results,
    /// Episodes of `specs` not recorded yet.
    todo: usize,
    /// The machine, for the log and the folder's list of machines; its
    /// cores are the default for workers and batched threads.
    machine: Machine,
    /// Episodes run in parallel.
    workers: usize,
    /// Lockstep slots (1: one episode per worker).
    batch: usize,
}

/// Settles everything a suite run needs before its first episode, failing
/// on a bad argument before anything runs (the checks in this order).
fn prepare(name: &str, a: &RunArgs) -> Result<Job> {
    let suite = load_suite(name, a)?;
    a.driver.check().map_err(anyhow::Error::msg)?;
    let (wanted, specs) = plan_episodes(&suite, a)?;
    let (bf16, driver_name) = driver_name(a)?;
    let batch = batch_size(a, bf16)?;
    let dir = a.results.join(name).join(&driver_name);
    let identity = a.driver.identity().map_err(anyhow::Error::msg)?;
    let machine = Machine::this();
    let folder = folder::open(&dir, a.shard, &specs, &identity, &machine)?;
    if let Some(note) = folder.adopted_note(&dir, &identity) {
        eprintln!("{note}");
    }
    if a.driver.is_network()
        && let Some(note) = folder.machines_note(&dir, &machine)
    {
        eprintln!("{note}");
    }
    let workers = a.workers.unwrap_or(machine.cores);
    Ok(Job {
        suite,
        wanted,
        specs,
        bf16,
        driver_name,
        dir,
        results: folder.results,
        todo: folder.todo,
        machine,
        workers,
        batch,
    })
}

/// The suite to run: `--suite`'s file when given, else the built-in one.
fn load_suite(name: &str, a: &RunArgs) -> Result<Suite> {
    let suite = match &a.suite {
        Some(p) => Suite::load(p)?,
        None => Suite::named(name)?,
    };
    Ok(suite)
}

/// The filtered plan's keys (for the tables) and this shard's part of it
/// (to run); an empty plan is a mistyped filter, not a finished run.
fn plan_episodes(suite: &Suite, a: &RunArgs) -> Result<(BTreeSet<EpisodeKey>, Vec<EpisodeSpec>)> {
    let filter = Filter {
        conditions: a.conditions.clone(),
        tasks: a.traffic.clone(),
        routes: a.routes.clone(),
        first_rep: a.first_rep,
    };
    if a.first_rep >= a.reps {
        bail!(
            "--first-rep {} is not one of the {} repetitions (0..{})",
            a.first_rep,
            a.reps,
            a.reps
        );
    }
    // Every episode of the plan, for the tables; this run's part of it.
    let part = runner::plan_part(suite, &filter, a.reps, a.seed, a.shard);
    if part.wanted.is_empty() {
        bail!("no episode matches --conditions/--traffic/--routes");
    }
    Ok((part.wanted, part.specs))
}

/// Whether the run is in bf16, and the name its results are filed under:
/// bf16 results must not mix with fp32 ones, and only networks have bf16.
fn driver_name(a: &RunArgs) -> Result<(bool, String)> {
    let bf16 = a.precision == DrivePrecision::Bf16;
    if bf16 && !a.driver.is_network() {
        bail!("--precision bf16 is for network drivers");
    }
    let driver_name = if bf16 {
        format!("{}-bf16", a.driver.name())
    } else {
        a.driver.name()
    };
    Ok((bf16, driver_name))
}

/// Lockstep slots: networks batch unless told otherwise, the expert gains
/// nothing from it; bf16 exists only in batches.
fn batch_size(a: &RunArgs, bf16: bool) -> Result<usize> {
    let default_batch = if a.driver.is_network() {
        DEFAULT_BATCH
    } else {
        1
    };
    let batch = a.batch.map_or(default_batch, |b| b as usize);
    if bf16 && batch == 1 {
        bail!("--precision bf16 drives in lockstep batches only (use --batch 2 or more)");
    }
    Ok(batch)
}

/// Says on stderr what is about to run, so that a long run shows its
/// scope (and what it skips) before its first episode.
fn announce(job: &Job) {
    let batch = job.batch;
    eprintln!(
        "{}: {} episodes ({} done before, {} to run) with {} on {} workers{} → {}",
        job.suite.name,
        job.specs.len(),
        job.specs.len() - job.todo,
        job.todo,
        job.driver_name,
        job.workers,
        if batch > 1 {
            format!(", {batch} in lockstep")
        } else {
            String::new()
        },
        job.dir.display()
    );
    eprintln!("  on {}", job.machine);
}

/// Runs the episodes still to do under a meter of simulated seconds
/// driven, out of those expected
/// (`harness::progress`: simulated seconds, finished episodes and
/// successes as its message); returns the lockstep timings (none for
/// per-episode runs) and the wall time in seconds.
fn run_episodes(a: &RunArgs, job: &Job) -> Result<(Option<lockstep::Timings>, f64)> {
    let video_dir = job.dir.join("videos");
    let run =
        Run::new(&job.specs, &job.suite, &job.results, job.workers).videos(a.videos, &video_dir);
    let progress = Progress::new(&job.suite.name, &run)?;
    let on_done = |r: &EpisodeRecord| progress.done(r);
    let on_underway = |u: &[Underway<'_>]| progress.underway(u);
    let run = run.on_done(&on_done).on_underway(&on_underway);
    let t0 = Instant::now();
    let timings = if job.batch > 1 {
        run_lockstep(a, job, &run).map(Some)
    } else {
        run_each(a, &run).map(|()| None)
    };
    // A log gets its last line whether the run ended or failed.
    progress.finish();
    let wall = t0.elapsed().as_secs_f64();
    Ok((timings?, wall))
}

/// Drives the episodes side by side, one batched network call per frame
/// on all cores (unless `--threads`): the fast path for networks.
fn run_lockstep(a: &RunArgs, job: &Job, run: &Run) -> Result<lockstep::Timings> {
    let threads = a.threads.unwrap_or(job.machine.cores as i32);
    let mut driver = a
        .driver
        .build_batched(job.batch, threads, job.bf16)
        .map_err(anyhow::Error::msg)?;
    Ok(lockstep::run(run, job.batch, driver.as_mut())?)
}

/// Drives one episode per worker, each with its own batch-1 driver on one
/// libtorch thread (unless `--threads`): `--batch 1`, and the expert.
fn run_each(a: &RunArgs, run: &Run) -> Result<()> {
    let spec = a.driver.clone();
    let threads = a.threads.unwrap_or(1);
    runner::run(run, &|| spec.build(threads))?;
    Ok(())
}

/// Says on stderr how fast the episodes ran (when any did) and where a
/// lockstep frame's time went, for tuning `--batch` and `--workers`.
fn report_speed(job: &Job, recs: &[EpisodeRecord], timings: Option<lockstep::Timings>, wall: f64) {
    let (todo, workers) = (job.todo, job.workers);
    if todo > 0 {
        let sim_s: f64 = recs.iter().map(|r| r.time_s).sum();
        eprintln!(
            "ran {todo} episodes in {wall:.0} s ({:.0}× real time over the whole set)",
            sim_s / wall.max(1e-9)
        );
    }
    if let Some(t) = timings.filter(|t| t.frames > 0) {
        let parts: Vec<String> = t
            .per_frame_ms()
            .iter()
            .map(|(name, ms)| format!("{name} {ms:.3}"))
            .collect();
        eprintln!(
            "lockstep: {} frames in {} rounds, {:.0} frames/s; ms per frame: {} (worker parts summed over {workers} workers)",
            t.frames,
            t.rounds,
            t.frames_per_s(),
            parts.join(", ")
        );
    }
}

/// Writes the suite's tables beside its results (CSV and JSON per score,
/// all of them in `<command>.md`: nocrash, traffic-light, …) and prints
/// the markdown.
fn write_tables(
    name: &str,
    job: &Job,
    recs: &[EpisodeRecord],
    scores: &[Score],
    tasks: &[&str],
) -> Result<()> {
    let md = report::file_tables(
        &job.dir,
        name,
        &job.suite,
        &job.driver_name,
        recs,
        scores,
        tasks,
    )?;
    println!("{md}");
    Ok(())
}

fn write_report(dir: &Path, out: Option<&Path>) -> Result<()> {
    let md = report::report(dir)?;
    if let Some(o) = out {
        sim::fsutil::write_atomic(o, md.as_bytes())
            .with_context(|| format!("writing {}", o.display()))?;
    }
    println!("{md}");
    Ok(())
}
