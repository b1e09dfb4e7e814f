//! Runs a suite's episodes in closed loop, in parallel: one world (and,
//! for drivers that look, one renderer) per worker thread, one episode at
//! a time each (the lockstep runner, [`crate::lockstep`], drives batches).

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use sim::driver::Driver;
use sim::render::{Renderer, TownScene};

use crate::episode::{Assets, Camera, RunError, run_episode};
pub use crate::record::EpisodeSpec;
use crate::record::{EpisodeKey, EpisodeRecord, Results};
use crate::suite::Suite;

/// Which part of a suite to run.
#[derive(Clone, Debug, Default)]
pub struct Filter {
    /// Condition names (all when empty).
    pub conditions: Vec<String>,
    /// Task names (all when empty).
    pub tasks: Vec<String>,
    /// Pose indices (all when `None`).
    pub routes: Option<std::ops::Range<usize>>,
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

/// Every episode of `suite` that `filter` keeps, `reps` times.
pub fn plan(suite: &Suite, filter: &Filter, reps: u32, seed: u64) -> Vec<EpisodeSpec> {
    let mut out = Vec::new();
    let b = &suite.benchmark;
    for rep in 0..reps {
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

/// Runs the episodes of `specs` not yet in `results`, on `workers`
/// threads, each with its own driver from `make_driver`; `on_done` sees
/// every finished record. Episodes `videos` wants are replayed into GIFs
/// under `video_dir`.
#[allow(clippy::too_many_arguments)]
pub fn run(
    specs: &[EpisodeSpec],
    suite: &Suite,
    results: &Results,
    workers: usize,
    make_driver: &(dyn Fn() -> Result<Box<dyn Driver>, String> + Sync),
    videos: crate::video::Videos,
    video_dir: &std::path::Path,
    on_done: &(dyn Fn(&EpisodeRecord) + Sync),
) -> Result<usize, RunError> {
    let pending: Vec<&EpisodeSpec> = specs.iter().filter(|s| !results.has(&s.key)).collect();
    if pending.is_empty() {
        return Ok(0);
    }
    let assets = Assets::load(specs)?;
    let next = AtomicUsize::new(0);
    let failure: Mutex<Option<RunError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1).min(pending.len()) {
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
                    if looks || videos != crate::video::Videos::None {
                        if renderer.is_none() {
                            match Renderer::new() {
                                Ok(r) => renderer = Some(r),
                                Err(e) => return fail(e.into()),
                            }
                        }
                        if !scenes.contains_key(&spec.town) {
                            match renderer.as_mut().expect("just made").prepare(&town) {
                                Ok(s) => {
                                    scenes.insert(spec.town.clone(), s);
                                }
                                Err(e) => return fail(e.into()),
                            }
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
                    match run_episode(spec, suite, town.clone(), weather, driver.as_mut(), camera) {
                        Ok(rec) => {
                            if videos.wants(&rec) {
                                let r = renderer.as_mut().expect("made above");
                                let scene = &scenes[&spec.town];
                                if let Err(e) = crate::video::record(
                                    spec,
                                    suite,
                                    town,
                                    weather,
                                    driver.as_mut(),
                                    r,
                                    scene,
                                    video_dir,
                                ) {
                                    return fail(e);
                                }
                            }
                            if let Err(e) = results.append(&rec) {
                                return fail(e.into());
                            }
                            on_done(&rec);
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
