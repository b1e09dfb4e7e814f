//! The data collector: the expert drives random routes in traffic under
//! the training weathers, with the original's noise injection, and every
//! frame's camera, measurements, command and intentions are written.
//!
//! Episodes are numbered and each is fully determined by the collection's
//! seed and its number. The dataset is the shortest prefix of episode
//! numbers whose kept frames reach the target: workers take numbers in
//! order, an episode whose expert collides is discarded (a marker file
//! remembers it), and once the prefix is long enough the numbers past it
//! are dropped. So a collection killed at any moment and run again with the
//! same command resumes where it was and ends with the same episodes, the
//! same frames, the same bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::Town;
use crate::dataset::{self, EpisodeMeta, EpisodeWriter, Frame};
use crate::driver::Driver;
use crate::episode::Episode;
use crate::expert::{EpisodeNoise, Expert, eval::MIN_ROUTE_M};
use crate::fsutil::write_atomic;
use crate::render::{CameraImage, Renderer, TownScene};
use crate::shard::Shard;
use crate::weather::Weather;
use crate::world::{FRAME_DT, Purpose, Scenario, stream};

/// Which set is collected: they use disjoint seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Split {
    /// The training set.
    Train,
    /// The validation set.
    Val,
}

/// What to collect (saved as `collection.ron`, and checked on resume).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectConfig {
    /// Train or validation.
    pub split: Split,
    /// Hours of 10 Hz frames to collect.
    pub hours: f64,
    /// Town name.
    pub town: String,
    /// Weather ids, drawn uniformly per episode.
    pub weathers: Vec<u8>,
    /// NPC vehicles per episode, inclusive range.
    pub vehicles: (usize, usize),
    /// Pedestrians per episode, inclusive range.
    pub pedestrians: (usize, usize),
    /// Episode length in seconds, inclusive range.
    pub episode_seconds: (f64, f64),
    /// Seed of the whole collection.
    pub seed: u64,
    /// How far before the stop line the expert waits at a light that is not
    /// green, m, beyond the usual stop zone (see
    /// [`crate::driver::TL_STOP_ZONE_M`]). 0, the default, is the stop the
    /// shipped networks learned; 13 puts the waiting car where its own
    /// light's lamps are in the camera's view (README, "Why SAM stands at
    /// junctions"), a diagnostic, not the original's rule.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub light_setback_m: f64,
}

/// Leaves the default setback out of `collection.ron`, so a file written
/// before the field existed reads and writes the same.
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl CollectConfig {
    /// The paper's training set: 10 hours of Town01 under the four training
    /// weathers, 30–60 vehicles, 50–100 pedestrians, 1–5 minute episodes.
    pub fn paper(split: Split) -> Self {
        Self {
            split,
            hours: match split {
                Split::Train => 10.0,
                Split::Val => 1.0,
            },
            town: "Town01".into(),
            weathers: crate::weather::TRAIN.to_vec(),
            vehicles: (30, 60),
            pedestrians: (50, 100),
            episode_seconds: (60.0, 300.0),
            seed: 0,
            light_setback_m: 0.0,
        }
    }

    /// Frames the collection aims at.
    pub fn target_frames(&self) -> u64 {
        (self.hours * 3600.0 / FRAME_DT).ceil() as u64
    }

    /// Frames shard `shard` of the collection aims at (its `1/N` share;
    /// all of them unsharded).
    pub fn shard_target(&self, shard: Option<Shard>) -> u64 {
        self.target_frames()
            .div_ceil(shard.map_or(1, |s| s.count as u64))
    }
}

/// Why a collection cannot run.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// A directory or file could not be used.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The directory holds a collection made with other settings.
    #[error(
        "{path} was collected with other settings ({diff}); use another --out or the same flags"
    )]
    Mismatch {
        /// `collection.ron`.
        path: PathBuf,
        /// What differs.
        diff: String,
    },
    /// Bad settings.
    #[error("{0}")]
    Config(String),
    /// An episode file.
    #[error(transparent)]
    File(#[from] dataset::FileError),
    /// The camera.
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    /// A town or weather file.
    #[error(transparent)]
    Data(#[from] crate::DataError),
    /// The world or route.
    #[error(transparent)]
    Episode(#[from] crate::episode::EpisodeError),
    /// Another collection is writing to the same directory.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CollectError + '_ {
    move |source| CollectError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One episode's plan, drawn from (collection seed, split, number).
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodePlan {
    /// Episode number.
    pub index: u64,
    /// Scenario seed.
    pub seed: u64,
    /// Weather id.
    pub weather: u8,
    /// NPC vehicles.
    pub vehicles: usize,
    /// Pedestrians.
    pub pedestrians: usize,
    /// Frames to record.
    pub frames: u64,
    /// Start spawn point.
    pub start: usize,
    /// First goal.
    pub goal: usize,
    /// The expert's extra stop distance before a light, m (the
    /// collection's `light_setback_m`).
    pub light_setback_m: f64,
}

/// The plan of episode `index`.
pub fn plan_episode(cfg: &CollectConfig, town: &Town, index: u64) -> EpisodePlan {
    let salt = match cfg.split {
        Split::Train => 0x5A3D_0001u64,
        Split::Val => 0x5A3D_0002u64,
    };
    // SplitMix-style mixing: neighbouring numbers give unrelated seeds.
    let mut z = cfg.seed ^ salt.rotate_left(32) ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    let seed = z ^ (z >> 31);
    let mut rng = stream(seed, Purpose::Episode);
    let weather = cfg.weathers[rng.random_range(0..cfg.weathers.len())];
    let vehicles = rng.random_range(cfg.vehicles.0..=cfg.vehicles.1);
    let pedestrians = rng.random_range(cfg.pedestrians.0..=cfg.pedestrians.1);
    let secs = rng.random_range(cfg.episode_seconds.0..=cfg.episode_seconds.1);
    let (start, goal) = crate::expert::eval::random_route(town, &mut rng);
    EpisodePlan {
        index,
        seed,
        weather,
        vehicles,
        pedestrians,
        frames: (secs / FRAME_DT).round().max(1.0) as u64,
        start,
        goal,
        light_setback_m: cfg.light_setback_m,
    }
}

/// How an episode ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Written, with this many frames.
    Kept(u64),
    /// Thrown away, and why.
    Discarded(String),
    /// Given up because the dataset was complete without it.
    Abandoned,
}

/// Where the collector's time went, summed over workers, s.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timing {
    /// World steps (physics, traffic, pedestrians).
    pub world: f64,
    /// Expert, intentions, noise.
    pub expert: f64,
    /// Camera: RGB + segmentation + read-back.
    pub render: f64,
    /// Compression, checksums, writing.
    pub write: f64,
}

impl Timing {
    fn add(&mut self, o: &Timing) {
        self.world += o.world;
        self.expert += o.expert;
        self.render += o.render;
        self.write += o.write;
    }
}

/// What a collection did.
#[derive(Clone, Debug, Default)]
pub struct CollectReport {
    /// Episodes in the dataset.
    pub episodes: usize,
    /// Frames in the dataset.
    pub frames: u64,
    /// Frames written by this run (the rest were there before).
    pub new_frames: u64,
    /// Episodes discarded (this run and before).
    pub discarded: usize,
    /// Discard reasons seen by this run.
    pub reasons: BTreeMap<String, usize>,
    /// Bytes of the dataset's episode files.
    pub bytes: u64,
    /// Wall-clock seconds of this run.
    pub wall_s: f64,
    /// Where this run's time went.
    pub timing: Timing,
}

/// The summary written when a collection is complete.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Episode numbers in the dataset (0..=last, minus discarded ones).
    pub last_episode: u64,
    /// Episodes kept.
    pub episodes: usize,
    /// Frames.
    pub frames: u64,
    /// Hours.
    pub hours: f64,
}

/// One worker's share: its timing, discard reasons and frames written.
type WorkerReport = (Timing, BTreeMap<String, usize>, u64);

fn discarded_path(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("episode_{index:05}.discarded"))
}

struct Shared {
    done: BTreeMap<u64, Option<u64>>,
    /// How many of the shard's episode numbers have been handed out.
    next: u64,
    cutoff: Option<u64>,
    target: u64,
    /// Whose episode numbers these are (0 of 1 when unsharded: all).
    shard: Shard,
}

impl Shared {
    /// Recomputes the cut-off: the first number at which the contiguous
    /// prefix of finished episodes holds the target.
    fn update(&mut self) {
        if self.cutoff.is_some() {
            return;
        }
        let mut sum = 0;
        for (j, (&k, v)) in self.done.iter().enumerate() {
            if k != self.shard.nth(j as u64) {
                return;
            }
            sum += v.unwrap_or(0);
            if sum >= self.target {
                self.cutoff = Some(k);
                return;
            }
        }
    }

    fn take(&mut self) -> Option<u64> {
        while self.cutoff.is_none() {
            let k = self.shard.nth(self.next);
            self.next += 1;
            if !self.done.contains_key(&k) {
                return Some(k);
            }
        }
        None
    }
}

/// Runs (or resumes) the collection `cfg` into `dir` with `workers`
/// threads, each with its own world and renderer. `progress` gets
/// (frames so far, target) now and then.
pub fn collect(
    cfg: &CollectConfig,
    dir: &Path,
    workers: usize,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<CollectReport, CollectError> {
    collect_shard(cfg, dir, workers, None, progress)
}

/// [`collect`], or only shard `I` of `N` of it: the episode numbers `I`,
/// `I + N`, `I + 2N`, … until they hold `1/N` of the target, into the same
/// directory as the other shards (each has its own lock and
/// `summary.shard-I-of-N.ron`; an episode file is byte for byte what an
/// unsharded run writes for that number). Shards share `dir` — on one
/// machine or a shared file system — but not with an unsharded run.
pub fn collect_shard(
    cfg: &CollectConfig,
    dir: &Path,
    workers: usize,
    shard: Option<Shard>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<CollectReport, CollectError> {
    check_config(cfg)?;
    let _lock = match shard {
        None => crate::lock::OutputLock::dir(dir, "sim collect")?,
        Some(s) => {
            crate::lock::OutputLock::file(&summary_path(dir, Some(s)), "sim collect --shard")?
        }
    };
    let part = shard.unwrap_or(Shard { index: 0, count: 1 });
    write_or_match_config(cfg, dir)?;
    let town = Arc::new(Town::load(crate::assets::town_path(&cfg.town))?);
    let weather_dir = crate::assets::data_root().join("weathers");
    let weathers: BTreeMap<u8, Weather> = cfg
        .weathers
        .iter()
        .map(|&w| Weather::load_id(&weather_dir, w).map(|x| (w, x)))
        .collect::<Result<_, _>>()?;
    let mut shared = Shared {
        done: earlier_episodes(dir, part)?,
        next: 0,
        cutoff: None,
        target: cfg.shard_target(shard),
        shard: part,
    };
    shared.update();
    let already: u64 = shared.done.values().flatten().sum();
    let target = shared.target;
    let shared = Mutex::new(shared);
    let live = AtomicU64::new(0);
    let started = Instant::now();
    progress(already.min(target), target);
    let results: Vec<Result<WorkerReport, CollectError>> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..workers.max(1))
            .map(|_| {
                let (town, weathers, shared, live) = (&town, &weathers, &shared, &live);
                sc.spawn(move || worker(cfg, dir, town, weathers, shared, live, progress))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("collector worker panicked"))
            .collect()
    });
    let mut report = CollectReport {
        wall_s: started.elapsed().as_secs_f64(),
        ..CollectReport::default()
    };
    for r in results {
        let (t, reasons, written) = r?;
        report.timing.add(&t);
        report.new_frames += written;
        for (k, v) in reasons {
            *report.reasons.entry(k).or_default() += v;
        }
    }
    finish(dir, shared.into_inner().unwrap(), shard, &mut report)?;
    Ok(report)
}

/// `summary.ron`, or a shard's `summary.shard-I-of-N.ron`.
fn summary_path(dir: &Path, shard: Option<Shard>) -> PathBuf {
    match shard {
        None => dir.join("summary.ron"),
        Some(s) => dir.join(format!("summary.{}.ron", s.tag())),
    }
}

/// Settings that cannot give a collection are refused before anything is
/// written.
fn check_config(cfg: &CollectConfig) -> Result<(), CollectError> {
    cfg.check().map_err(|(field, why)| {
        CollectError::Config(format!("invalid collection settings: {field}: {why}"))
    })
}

impl CollectConfig {
    /// The first setting out of its bounds, with what is wrong. The bounds
    /// are wide (a thousand vehicles, a day-long episode, a million hours)
    /// but finite: a number from a damaged file must not become a world
    /// with 10^19 cars.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.weathers.is_empty() {
            return Err(("weathers", "needs at least one weather".into()));
        }
        if let Some(w) = self.weathers.iter().find(|&&w| !(1..=14).contains(&w)) {
            return Err((
                "weathers",
                format!("CARLA's weather ids are 1..14, found {w}"),
            ));
        }
        let (v, p) = (self.vehicles, self.pedestrians);
        if v.0 > v.1 || v.1 > 1000 {
            return Err((
                "vehicles",
                format!("must be (lo, hi) with lo <= hi <= 1000, found {v:?}"),
            ));
        }
        if p.0 > p.1 || p.1 > 2000 {
            return Err((
                "pedestrians",
                format!("must be (lo, hi) with lo <= hi <= 2000, found {p:?}"),
            ));
        }
        let (a, b) = self.episode_seconds;
        if !(a.is_finite() && b.is_finite() && a > 0.0 && a <= b && b <= 86_400.0) {
            return Err((
                "episode_seconds",
                format!("must be (lo, hi) with 0 < lo <= hi <= 86400, found ({a}, {b})"),
            ));
        }
        let s = self.light_setback_m;
        if !(s.is_finite() && (0.0..=30.0).contains(&s)) {
            return Err((
                "light_setback_m",
                format!("must be in [0, 30] m, found {s}"),
            ));
        }
        if !(self.hours.is_finite() && self.hours > 0.0 && self.hours <= 1e6) {
            return Err((
                "hours",
                format!("must be in (0, 1000000], found {}", self.hours),
            ));
        }
        Ok(())
    }

    /// Parses and checks the text of a `collection.ron`; `file` names it
    /// in errors, with the line of the offending setting.
    pub fn from_ron(src: &str, file: &Path) -> Result<Self, CollectError> {
        let cfg: CollectConfig = ron::from_str(src).map_err(|e| {
            CollectError::Config(format!(
                "{}:{}: {}",
                file.display(),
                e.span.start.line,
                e.code
            ))
        })?;
        cfg.check().map_err(|(field, why)| {
            let line =
                crate::data_error::line_of(src, field).map_or(String::new(), |l| format!(":{l}"));
            CollectError::Config(format!("{}{line}: {field}: {why}", file.display()))
        })?;
        Ok(cfg)
    }
}

/// Writes `collection.ron` for a new collection; for one that exists,
/// requires the same settings (a resumed collection must not mix two).
fn write_or_match_config(cfg: &CollectConfig, dir: &Path) -> Result<(), CollectError> {
    let cfg_path = dir.join("collection.ron");
    let pretty = ron::ser::PrettyConfig::default();
    let text = ron::ser::to_string_pretty(cfg, pretty).expect("config serialises");
    match std::fs::read_to_string(&cfg_path) {
        Ok(old) => {
            let old = CollectConfig::from_ron(&old, &cfg_path)?;
            if &old != cfg {
                return Err(CollectError::Mismatch {
                    path: cfg_path,
                    diff: format!("there: {old:?}; here: {cfg:?}"),
                });
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            write_atomic(&cfg_path, text.as_bytes()).map_err(io(&cfg_path))
        }
        Err(e) => Err(io(&cfg_path)(e)),
    }
}

/// The episode number a file of `dir` belongs to (`episode_00012.…`).
fn number_of(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("episode_")?;
    let end = digits.find(|c: char| !c.is_ascii_digit())?;
    digits[..end].parse().ok()
}

/// What earlier runs of `shard` left in `dir`: whole episodes (index →
/// frames), discard markers (index → `None`); its partial and temporary
/// files are removed. Other shards' files are not touched: they may be
/// being written right now.
fn earlier_episodes(dir: &Path, shard: Shard) -> Result<BTreeMap<u64, Option<u64>>, CollectError> {
    let mut done = BTreeMap::new();
    let sharded = shard.count > 1;
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let path = entry.map_err(io(dir))?.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        let mine = number_of(&name).map_or(!sharded, |k| shard.owns(k));
        if !mine {
            continue;
        }
        if name.ends_with(".partial") || name.contains(".tmp") {
            std::fs::remove_file(&path).map_err(io(&path))?;
        } else if let Some(k) = dataset::episode_index(&path) {
            let r = dataset::EpisodeReader::open(&path)?;
            done.insert(k, Some(r.len() as u64));
        } else if let Some(k) = name
            .strip_prefix("episode_")
            .and_then(|n| n.strip_suffix(".discarded"))
            .and_then(|n| n.parse::<u64>().ok())
        {
            done.insert(k, None);
        }
    }
    Ok(done)
}

/// One collector thread: its own renderer; takes the next episode index
/// until the collection's prefix is complete, drives and records it.
#[allow(clippy::too_many_arguments)]
fn worker(
    cfg: &CollectConfig,
    dir: &Path,
    town: &Arc<Town>,
    weathers: &BTreeMap<u8, Weather>,
    shared: &Mutex<Shared>,
    live: &AtomicU64,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<WorkerReport, CollectError> {
    let mut renderer = Renderer::new()?;
    let scene = renderer.prepare(town)?;
    let mut timing = Timing::default();
    let mut reasons = BTreeMap::new();
    let mut written = 0;
    loop {
        let Some(k) = shared.lock().unwrap().take() else {
            break;
        };
        let plan = plan_episode(cfg, town, k);
        let outcome = run_episode(
            &plan,
            town,
            dir,
            &mut renderer,
            &scene,
            &weathers[&plan.weather],
            &mut timing,
            &|| shared.lock().unwrap().cutoff.is_some_and(|c| k > c),
            &|n| {
                live.fetch_add(n, Ordering::Relaxed);
                let s = shared.lock().unwrap();
                let kept: u64 = s.done.values().flatten().sum();
                progress(
                    (kept + live.load(Ordering::Relaxed)).min(s.target),
                    s.target,
                );
            },
        )?;
        let mut s = shared.lock().unwrap();
        match &outcome {
            Outcome::Kept(n) => {
                s.done.insert(k, Some(*n));
                written += n;
            }
            Outcome::Discarded(why) => {
                *reasons.entry(why.clone()).or_default() += 1;
                s.done.insert(k, None);
            }
            Outcome::Abandoned => {}
        }
        s.update();
        live.store(0, Ordering::Relaxed);
    }
    Ok((timing, reasons, written))
}

/// Drops what lies past the cut-off, counts what the collection holds
/// into `report`, and writes `summary.ron`.
fn finish(
    dir: &Path,
    s: Shared,
    shard: Option<Shard>,
    report: &mut CollectReport,
) -> Result<(), CollectError> {
    let cutoff = s
        .cutoff
        .expect("workers stop only once the prefix is complete");
    for (&k, v) in s.done.range(cutoff + 1..) {
        let p = match v {
            Some(_) => dataset::episode_path(dir, k),
            None => discarded_path(dir, k),
        };
        std::fs::remove_file(&p).map_err(io(&p))?;
    }
    for (&k, v) in s.done.range(..=cutoff) {
        match v {
            Some(n) => {
                report.episodes += 1;
                report.frames += n;
                let p = dataset::episode_path(dir, k);
                report.bytes += std::fs::metadata(&p).map_err(io(&p))?.len();
            }
            None => report.discarded += 1,
        }
    }
    let summary = Summary {
        last_episode: cutoff,
        episodes: report.episodes,
        frames: report.frames,
        hours: report.frames as f64 * FRAME_DT / 3600.0,
    };
    let p = summary_path(dir, shard);
    write_atomic(
        &p,
        ron::ser::to_string_pretty(&summary, ron::ser::PrettyConfig::default())
            .unwrap()
            .as_bytes(),
    )
    .map_err(io(&p))?;
    Ok(())
}

/// Ego stopped this long: the episode is stuck and thrown away, s.
pub const STUCK_S: f64 = 60.0;

/// Drives and records episode `plan` into `dir`, throwing it away on an
/// expert collision or a stuck ego, and stopping early when `abandon`
/// says the collection no longer needs it.
#[allow(clippy::too_many_arguments)]
fn run_episode(
    plan: &EpisodePlan,
    town: &Arc<Town>,
    dir: &Path,
    renderer: &mut Renderer,
    scene: &TownScene,
    weather: &Weather,
    timing: &mut Timing,
    abandon: &dyn Fn() -> bool,
    recorded: &dyn Fn(u64),
) -> Result<Outcome, CollectError> {
    let (mut ep, mut noise, mut goal_rng) = open_episode(plan, town)?;
    let mut meta = episode_meta(plan, town, &noise);
    let path = dataset::episode_path(dir, plan.index);
    let mut expert = Expert::default();
    expert.reset(ep.info());
    let mut w = EpisodeWriter::create(&path, meta.clone())?;
    let mut stopped = 0.0;
    let mut t0 = Instant::now();
    let mut lap = |slot: &mut f64| {
        let now = Instant::now();
        *slot += (now - t0).as_secs_f64();
        t0 = now;
    };
    for i in 0..plan.frames {
        if i % 100 == 0 && abandon() {
            drop(w); // deletes the partial file
            return Ok(Outcome::Abandoned);
        }
        let cam = renderer.render(scene, ep.world(), weather)?;
        lap(&mut timing.render);
        let frame = observe_frame(i, &ep, &mut expert, &mut noise, cam);
        let (applied, speed) = (frame.applied, frame.speed);
        lap(&mut timing.expert);
        w.push(&frame)?;
        lap(&mut timing.write);
        ep.step(applied);
        lap(&mut timing.world);
        if i % 10 == 9 {
            recorded(10);
        }
        if ep.infractions().collided() {
            return discard(dir, plan.index, w, "expert collision", i);
        }
        stopped = if speed < 0.1 { stopped + FRAME_DT } else { 0.0 };
        if stopped > STUCK_S {
            return discard(dir, plan.index, w, "stuck for a minute", i);
        }
        if ep.at_goal() {
            // Drive on to a new goal: episodes are as long as planned.
            let goal = next_goal(town, &meta.goals, &mut goal_rng);
            ep.replan(goal)?;
            meta.goals.push(goal);
        }
        lap(&mut timing.expert);
    }
    // Only a whole, collision-free episode gets its final name.
    let n = w.frames() as u64;
    w.set_meta(meta);
    w.finish()?;
    lap(&mut timing.write);
    Ok(Outcome::Kept(n))
}

/// The episode's world, its noise and its stream of later goals, each
/// from the plan's seed alone: that is what makes an episode the same
/// bytes on every run.
fn open_episode(
    plan: &EpisodePlan,
    town: &Arc<Town>,
) -> Result<(Episode, EpisodeNoise, ChaCha8Rng), CollectError> {
    let scenario = Scenario {
        town: town.clone(),
        weather: plan.weather,
        vehicles: plan.vehicles,
        pedestrians: plan.pedestrians,
        seed: plan.seed,
        ego: Some(plan.start),
    };
    let ep = Episode::new(scenario, plan.goal)?.with_light_setback(plan.light_setback_m);
    let noise = EpisodeNoise::new(stream(plan.seed, Purpose::Noise));
    // Later goals come from their own stream (the plan's seed, moved apart),
    // so how many goals an episode reaches never shifts its other draws.
    let goal_rng = stream(plan.seed ^ 0x60A1, Purpose::Episode);
    Ok((ep, noise, goal_rng))
}

/// The episode file's header: the plan, the noise it drew and (so far)
/// its first goal; the goals reached later are added as it drives.
fn episode_meta(plan: &EpisodePlan, town: &Town, noise: &EpisodeNoise) -> EpisodeMeta {
    let (lateral_noise, longitudinal_noise) = noise.kinds();
    EpisodeMeta {
        index: plan.index,
        town: town.name().into(),
        weather: plan.weather,
        vehicles: plan.vehicles,
        pedestrians: plan.pedestrians,
        seed: plan.seed,
        start: plan.start,
        goals: vec![plan.goal],
        lateral_noise,
        longitudinal_noise,
        width: renderer_size().0,
        height: renderer_size().1,
    }
}

/// Frame `i` as recorded: what the expert would do, what the noise made
/// of it (the control actually applied), and where the ego is, with the
/// camera's pictures.
fn observe_frame(
    i: u64,
    ep: &Episode,
    expert: &mut Expert,
    noise: &mut EpisodeNoise,
    cam: CameraImage,
) -> Frame {
    let command = ep.command();
    let (expert_control, intentions, speed) = {
        let obs = ep.observe(Some(&cam));
        (expert.act(&obs, command), obs.intentions, obs.speed)
    };
    let applied = noise.apply(expert_control, ep.world().time(), speed * 3.6);
    let e = ep.world().measurements().ego.expect("episodes have an ego");
    Frame {
        frame: i as u32,
        time: ep.world().time(),
        speed,
        expert: expert_control,
        applied,
        command,
        intentions,
        pos: [e.pos.x, e.pos.y],
        yaw: e.yaw,
        accel: e.accel,
        rgb: cam.rgb,
        seg: cam.seg,
    }
}

/// Throws episode `index` away at frame `i`: its partial file goes, and a
/// marker saying why stays, so that a resumed collection skips the number.
fn discard(
    dir: &Path,
    index: u64,
    w: EpisodeWriter,
    why: &str,
    i: u64,
) -> Result<Outcome, CollectError> {
    drop(w); // deletes the partial file
    let p = discarded_path(dir, index);
    write_atomic(&p, format!("{why} at frame {i}\n").as_bytes()).map_err(io(&p))?;
    Ok(Outcome::Discarded(why.to_string()))
}

/// A new goal after `goals` (the last one reached): drawn from `goal_rng`
/// until one differs from the last and has a long enough route to it.
fn next_goal(town: &Town, goals: &[usize], goal_rng: &mut ChaCha8Rng) -> usize {
    let n = town.spawn_points().len();
    let here = town.spawn_points()[*goals.last().unwrap()].clone();
    loop {
        let g = goal_rng.random_range(0..n);
        if g != goals[goals.len() - 1]
            && crate::route::plan(
                town,
                (here.lane, here.s),
                (town.spawn_points()[g].lane, town.spawn_points()[g].s),
            )
            .is_ok_and(|r| r.length() >= MIN_ROUTE_M)
        {
            break g;
        }
    }
}

fn renderer_size() -> (u32, u32) {
    crate::camera::CameraSpec::default().out
}
