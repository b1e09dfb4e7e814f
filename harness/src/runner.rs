//! Runs a suite's episodes in closed loop, in parallel: one world (and,
//! for drivers that look, one renderer) per worker thread, one episode at
//! a time each (the lockstep runner, [`crate::lockstep`], drives batches).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use sim::driver::Driver;
use sim::render::{Renderer, TownScene};

/// Where the meters and callbacks of both runners find it.
pub use crate::episode::Underway;
use crate::episode::{Assets, Camera, RunError, run_episode};
pub use crate::record::EpisodeSpec;
use crate::record::{EpisodeKey, EpisodeRecord, Results};
use crate::shard::Shard;
use crate::suite::Suite;
use crate::video::Videos;

/// Which part of a suite to run.
#[derive(Clone, Debug, Default)]
pub struct Filter {
    /// Condition names (all when empty).
    pub conditions: Vec<String>,
    /// Task names (all when empty).
    pub tasks: Vec<String>,
    /// Pose indices (all when `None`).
    pub routes: Option<std::ops::Range<usize>>,
    /// The first repetition planned (0: all of them). A repetition's seeds
    /// depend on its number only, so the later ones alone are exactly
    /// those of a run of all of them.
    pub first_rep: u32,
}

fn wanted(list: &[String], name: &str) -> bool {
    list.is_empty() || list.iter().any(|n| n.eq_ignore_ascii_case(name))
}

/// The seed of an episode: a function of its key and the base seed only,
/// so every episode is reproducible on its own, in any order.
pub fn episode_seed(base: u64, key: &EpisodeKey) -> u64 {
    let mut h = crc32fast::Hasher::new();
    h.update(key.condition.as_bytes());
    h.update(&[0]);
    h.update(key.task.as_bytes());
    h.update(&[0, key.weather]);
    h.update(&(key.pose as u64).to_le_bytes());
    let lo = h.finalize() as u64;
    base.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (lo | (key.rep as u64) << 32)
}

/// Every episode of `suite` that `filter` keeps, in repetitions
/// `filter.first_rep..reps`.
pub fn plan(suite: &Suite, filter: &Filter, reps: u32, seed: u64) -> Vec<EpisodeSpec> {
    let mut out = Vec::new();
    let b = &suite.benchmark;
    for rep in filter.first_rep..reps {
        for c in b
            .conditions
            .iter()
            .filter(|c| wanted(&filter.conditions, &c.name))
        {
            for t in b.tasks.iter().filter(|t| wanted(&filter.tasks, &t.name)) {
                let (vehicles, pedestrians) = t.traffic[&c.town];
                for &weather in &c.weathers {
                    for (pose, &(start, goal)) in suite.poses_of(&c.town, t).iter().enumerate() {
                        if filter.routes.as_ref().is_some_and(|r| !r.contains(&pose)) {
                            continue;
                        }
                        let key = EpisodeKey {
                            condition: c.name.clone(),
                            task: t.name.clone(),
                            weather,
                            pose,
                            rep,
                        };
                        out.push(EpisodeSpec {
                            seed: episode_seed(seed, &key),
                            key,
                            town: c.town.clone(),
                            start,
                            goal,
                            vehicles,
                            pedestrians,
                        });
                    }
                }
            }
        }
    }
    out
}

/// A planned run: every episode of the plan (what the tables cover, all
/// shards together) and the part this run drives (its shard's, or all).
pub struct Part {
    /// The keys of every planned episode.
    pub wanted: BTreeSet<EpisodeKey>,
    /// The episodes this run drives.
    pub specs: Vec<EpisodeSpec>,
}

/// [`plan`], and the part of it that shard `part` (all when `None`)
/// drives; empty when the filter matches nothing.
pub fn plan_part(
    suite: &Suite,
    filter: &Filter,
    reps: u32,
    seed: u64,
    part: Option<Shard>,
) -> Part {
    let all = plan(suite, filter, reps, seed);
    let wanted = all.iter().map(|s| s.key.clone()).collect();
    let specs = match part {
        Some(s) => s.of(all),
        None => all,
    };
    Part { wanted, specs }
}

/// What a run drives and where it files it — the part both runners (one
/// episode per worker, [`run`]; lockstep batches, [`crate::lockstep::run`])
/// share.
#[derive(Clone, Copy)]
pub struct Run<'a> {
    /// The planned episodes; those already in `results` are skipped.
    pub specs: &'a [EpisodeSpec],
    /// The suite they come from (its judging rules).
    pub suite: &'a Suite,
    /// Where finished episodes are appended.
    pub results: &'a Results,
    /// Worker threads stepping worlds and cameras.
    pub workers: usize,
    /// Which episodes get videos …
    pub videos: Videos,
    /// … written here.
    pub video_dir: &'a Path,
    /// Sees every finished record (progress, tallies).
    pub on_done: &'a (dyn Fn(&EpisodeRecord) + Sync),
    /// Sees episodes under way, with how far each has driven, so that
    /// progress moves while long episodes run ([`crate::progress`]): all
    /// of them after each lockstep round, and each worker's own episode
    /// every [`crate::episode::REPORT_EVERY_S`] simulated seconds in the
    /// one-episode-per-worker runner.
    pub on_underway: &'a (dyn Fn(&[Underway<'_>]) + Sync),
}

/// An `on_done` that does nothing.
static IGNORE: &(dyn Fn(&EpisodeRecord) + Sync) = &|_| {};

/// An `on_underway` that does nothing.
static IGNORE_UNDERWAY: &(dyn Fn(&[Underway<'_>]) + Sync) = &|_| {};

impl<'a> Run<'a> {
    /// `specs` of `suite` on `workers` threads into `results`, without
    /// videos or a progress callback.
    pub fn new(
        specs: &'a [EpisodeSpec],
        suite: &'a Suite,
        results: &'a Results,
        workers: usize,
    ) -> Self {
        Self {
            specs,
            suite,
            results,
            workers,
            videos: Videos::None,
            video_dir: Path::new("."),
            on_done: IGNORE,
            on_underway: IGNORE_UNDERWAY,
        }
    }

    /// With the videos `videos` wants written into `dir`.
    pub fn videos(self, videos: Videos, dir: &'a Path) -> Self {
        Self {
            videos,
            video_dir: dir,
            ..self
        }
    }

    /// With `on_done` called for every finished record.
    pub fn on_done(self, on_done: &'a (dyn Fn(&EpisodeRecord) + Sync)) -> Self {
        Self { on_done, ..self }
    }

    /// With `on_underway` told the episodes under way as they run (see
    /// the field).
    pub fn on_underway(self, on_underway: &'a (dyn Fn(&[Underway<'_>]) + Sync)) -> Self {
        Self {
            on_underway,
            ..self
        }
    }

    /// The episodes not yet recorded, in plan order.
    pub(crate) fn pending(&self) -> Vec<&'a EpisodeSpec> {
        let results = self.results;
        self.specs.iter().filter(|s| !results.has(&s.key)).collect()
    }

    /// Each episode not yet recorded with its timeout, in plan order: the
    /// timeouts' sum is the most a run can drive (what a progress meter
    /// expects before any episode has ended). Loads only the towns those
    /// episodes need, and nothing when none is left.
    pub fn budgets(&self) -> Result<Vec<(EpisodeKey, f64)>, RunError> {
        let pending: Vec<EpisodeSpec> = self.pending().into_iter().cloned().collect();
        if pending.is_empty() {
            return Ok(Vec::new());
        }
        let assets = Assets::load(&pending)?;
        pending
            .iter()
            .map(|s| Ok((s.key.clone(), assets.timeout_s(s, self.suite)?)))
            .collect()
    }
}

/// Runs the episodes of `run` not yet recorded, on its workers, each with
/// its own driver from `make_driver`. Episodes its `videos` wants are
/// replayed into GIFs.
pub fn run(
    run: &Run,
    make_driver: &(dyn Fn() -> Result<Box<dyn Driver>, String> + Sync),
) -> Result<usize, RunError> {
    let pending = run.pending();
    if pending.is_empty() {
        return Ok(0);
    }
    let assets = Assets::load(run.specs)?;
    let next = AtomicUsize::new(0);
    let failure: Mutex<Option<RunError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..run.workers.max(1).min(pending.len()) {
            scope.spawn(|| {
                let fail = |e: RunError| {
                    failure.lock().expect("unpoisoned").get_or_insert(e);
                };
                let mut driver = match make_driver() {
                    Ok(d) => d,
                    Err(e) => return fail(RunError::Setup(e)),
                };
                let mut renderer = None;
                let mut scenes: BTreeMap<String, TownScene> = BTreeMap::new();
                loop {
                    if failure.lock().expect("unpoisoned").is_some() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = pending.get(i) else { return };
                    let town = assets.towns[&spec.town].clone();
                    let weather = &assets.weathers[&spec.key.weather];
                    let looks = driver.needs_camera();
                    if (looks || run.videos != Videos::None) && renderer.is_none() {
                        let made = Renderer::new()
                            .map_err(RunError::from)
                            .and_then(|r| Ok((assets.scenes(&r, &pending)?, r)));
                        match made {
                            Ok((s, r)) => (scenes, renderer) = (s, Some(r)),
                            Err(e) => return fail(e),
                        }
                    }
                    let camera = if looks {
                        let r = renderer.as_mut().expect("made above");
                        Some(Camera {
                            renderer: r,
                            scene: &scenes[&spec.town],
                        })
                    } else {
                        None
                    };
                    match run_episode(
                        spec,
                        run.suite,
                        town.clone(),
                        weather,
                        driver.as_mut(),
                        camera,
                        run.on_underway,
                    ) {
                        Ok(rec) => {
                            if run.videos.wants(&rec) {
                                let r = renderer.as_mut().expect("made above");
                                let scene = &scenes[&spec.town];
                                if let Err(e) = crate::video::record(
                                    spec,
                                    run.suite,
                                    town,
                                    weather,
                                    driver.as_mut(),
                                    r,
                                    scene,
                                    run.video_dir,
                                ) {
                                    return fail(e);
                                }
                            }
                            if let Err(e) = run.results.append(&rec) {
                                return fail(e.into());
                            }
                            (run.on_done)(&rec);
                        }
                        Err(e) => return fail(e),
                    }
                }
            });
        }
    });
    match failure.into_inner().expect("unpoisoned") {
        Some(e) => Err(e),
        None => Ok(pending.len()),
    }
}
