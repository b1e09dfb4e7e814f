//! Runs a suite's episodes in closed loop, in parallel: one world (and,
//! for drivers that look, one renderer) per worker thread.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use sim::Town;
use sim::driver::Driver;
use sim::episode::Episode;
use sim::render::{Renderer, TownScene};
use sim::weather::Weather;
use sim::world::{Control, Scenario};

use crate::judge::{End, Judge, Rules};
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

/// Why an episode could not run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The town, a weather or a route is unusable.
    #[error("{0}")]
    Setup(String),
    /// The camera failed.
    #[error(transparent)]
    Render(#[from] sim::render::RenderError),
    /// Results could not be written.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
}

/// What a worker sees: the camera, when its driver looks.
pub struct Camera<'a> {
    /// The renderer.
    pub renderer: &'a mut Renderer,
    /// The town's prepared scene.
    pub scene: &'a TownScene,
}

/// An episode under way with its judge: what both runners (one episode
/// per worker, and lockstep batches) step frame by frame.
pub struct Running {
    /// What is being run.
    pub spec: EpisodeSpec,
    /// The episode.
    pub ep: Episode,
    judge: Judge,
    rules: Rules,
    route_m: f64,
}

impl Running {
    /// Builds the episode's world and route and its judge.
    pub fn start(spec: &EpisodeSpec, suite: &Suite, town: Arc<Town>) -> Result<Self, RunError> {
        let goal_pos = town
            .spawn_points()
            .get(spec.goal)
            .ok_or_else(|| {
                RunError::Setup(format!("{} has no spawn point {}", town.name(), spec.goal))
            })?
            .pos;
        let scenario = Scenario {
            town: town.clone(),
            weather: spec.key.weather,
            vehicles: spec.vehicles,
            pedestrians: spec.pedestrians,
            seed: spec.seed,
            ego: Some(spec.start),
        };
        let ep = Episode::new(scenario, spec.goal).map_err(|e| {
            RunError::Setup(format!("{} {}→{}: {e}", town.name(), spec.start, spec.goal))
        })?;
        let b = &suite.benchmark;
        let route_m = ep.route().length();
        let rules = Rules {
            success_m: b.success_distance_m,
            timeout_s: b.timeout.seconds(route_m),
            collisions_end: b.collisions_end_episode,
        };
        Ok(Self {
            spec: spec.clone(),
            ep,
            judge: Judge::new(rules, goal_pos),
            rules,
            route_m,
        })
    }

    /// Steps one frame with `control` and judges it: the episode's end,
    /// once there is one.
    pub fn step(&mut self, control: Control) -> Option<End> {
        self.ep.step(control);
        self.judge_frame()
    }

    /// Judges the frame just stepped: the episode's end, once there is one.
    pub fn judge_frame(&mut self) -> Option<End> {
        let world = self.ep.world();
        self.judge
            .frame(&world.scenario().town, world.measurements())
    }

    /// The record of the episode, ended by `end`.
    pub fn record(&self, end: End) -> EpisodeRecord {
        let (initial, last) = self.judge.distances();
        EpisodeRecord {
            spec: self.spec.clone(),
            end,
            success: end == End::Success,
            route_m: self.route_m,
            timeout_s: self.rules.timeout_s,
            time_s: self.ep.world().time(),
            initial_distance_m: initial,
            final_distance_m: last,
            driven_km: self.judge.driven_m() / 1000.0,
            counts: self.judge.counts(),
            intensity: self.judge.intensity(),
        }
    }

    /// Drives the episode to its end with `driver`, rendering the camera
    /// when there is one and taping each frame when asked: the loop of the
    /// one-episode runner and of a replayed video.
    pub fn drive(
        &mut self,
        weather: &Weather,
        driver: &mut dyn Driver,
        mut camera: Option<Camera>,
        mut tape: Option<&mut crate::video::Tape>,
    ) -> Result<End, RunError> {
        driver.reset(self.ep.info());
        loop {
            let cam = match camera.as_mut() {
                Some(c) => Some(c.renderer.render(c.scene, self.ep.world(), weather)?),
                None => None,
            };
            let command = self.ep.command();
            let control = driver.act(&self.ep.observe(cam.as_ref()), command);
            let end = self.step(control);
            if let Some(t) = tape.as_mut() {
                t.frame(&self.ep, cam.as_ref());
            }
            if let Some(end) = end {
                return Ok(end);
            }
        }
    }
}

/// Drives one episode to its end and judges it.
pub fn run_episode(
    spec: &EpisodeSpec,
    suite: &Suite,
    town: Arc<Town>,
    weather: &Weather,
    driver: &mut dyn Driver,
    camera: Option<Camera>,
) -> Result<EpisodeRecord, RunError> {
    let mut run = Running::start(spec, suite, town)?;
    let end = run.drive(weather, driver, camera, None)?;
    Ok(run.record(end))
}

/// Loads towns and weathers once for all workers.
pub struct Assets {
    /// Town by name.
    pub towns: BTreeMap<String, Arc<Town>>,
    /// Weather by id.
    pub weathers: BTreeMap<u8, Weather>,
}

impl Assets {
    /// Everything `specs` need.
    pub fn load(specs: &[EpisodeSpec]) -> Result<Self, RunError> {
        let mut towns = BTreeMap::new();
        let mut weathers = BTreeMap::new();
        let dir = sim::assets::data_root().join("weathers");
        for s in specs {
            if !towns.contains_key(&s.town) {
                let t = Town::load(sim::assets::town_path(&s.town))
                    .map_err(|e| RunError::Setup(e.to_string()))?;
                towns.insert(s.town.clone(), Arc::new(t));
            }
            if let std::collections::btree_map::Entry::Vacant(v) = weathers.entry(s.key.weather) {
                v.insert(
                    Weather::load_id(&dir, s.key.weather)
                        .map_err(|e| RunError::Setup(e.to_string()))?,
                );
            }
        }
        Ok(Self { towns, weathers })
    }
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
