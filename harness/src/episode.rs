//! One episode under way with its judge — its world and route built from
//! a spec, stepped frame by frame, judged, recorded — and the towns and
//! weathers loaded once for all episodes: what both runners (one episode
//! per worker, and lockstep batches) and the video replay share.

use std::collections::BTreeMap;
use std::sync::Arc;

use sim::Town;
use sim::driver::Driver;
use sim::episode::Episode;
use sim::judged::Judged;
use sim::render::{Renderer, TownScene};
use sim::weather::Weather;
use sim::world::{Control, Scenario};

use crate::judge::{End, Rules};
use crate::record::{EpisodeKey, EpisodeRecord, EpisodeSpec};
use crate::suite::Suite;
use crate::tape::Tape;

/// Why an episode could not run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The town, a weather or a route is unusable.
    #[error("{0}")]
    Setup(String),
    /// The driver failed (a Python policy raised, or answered a batch
    /// with the wrong number of controls).
    #[error("the driver failed: {0}")]
    Driver(String),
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

/// An episode under way: how far it has driven of its time budget (what
/// a progress meter is told while episodes run).
#[derive(Clone, Copy, Debug)]
pub struct Underway<'a> {
    /// Which episode.
    pub key: &'a EpisodeKey,
    /// Simulated time so far, s.
    pub time_s: f64,
    /// Its time budget, s.
    pub timeout_s: f64,
}

/// How often, in simulated seconds, the one-episode loop tells its
/// `report` how far it has driven: often enough that a meter of a run of
/// minutes-long episodes moves every few wall seconds, seldom enough to
/// cost nothing beside the frames.
pub const REPORT_EVERY_S: f64 = 5.0;

/// An episode of a suite under way with its judge: what both runners (one
/// episode per worker, and lockstep batches) step frame by frame.
pub struct Running {
    /// What is being run.
    pub spec: EpisodeSpec,
    /// The episode and its judge.
    pub judged: Judged,
}

impl Running {
    /// Builds the episode's world and route and its judge.
    pub fn start(spec: &EpisodeSpec, suite: &Suite, town: Arc<Town>) -> Result<Self, RunError> {
        if spec.goal >= town.spawn_points().len() {
            return Err(RunError::Setup(format!(
                "{} has no spawn point {}",
                town.name(),
                spec.goal
            )));
        }
        let scenario = Scenario {
            town: town.clone(),
            weather: spec.key.weather,
            vehicles: spec.vehicles,
            pedestrians: spec.pedestrians,
            seed: spec.seed,
            ego: Some(spec.start),
        };
        let judged = Judged::start(scenario, spec.goal, |route_m| {
            Rules::of(&suite.benchmark, route_m)
        })
        .map_err(|e| {
            RunError::Setup(format!("{} {}→{}: {e}", town.name(), spec.start, spec.goal))
        })?;
        Ok(Self {
            spec: spec.clone(),
            judged,
        })
    }

    /// The episode.
    pub fn ep(&self) -> &Episode {
        &self.judged.ep
    }

    /// How far it has driven of its time budget.
    pub fn underway(&self) -> Underway<'_> {
        Underway {
            key: &self.spec.key,
            time_s: self.ep().world().time(),
            timeout_s: self.judged.rules().timeout_s,
        }
    }

    /// Steps one frame with `control` and judges it: the episode's end,
    /// once there is one.
    pub fn step(&mut self, control: Control) -> Option<End> {
        self.judged.step(control)
    }

    /// Judges the frame just stepped: the episode's end, once there is one.
    pub fn judge_frame(&mut self) -> Option<End> {
        self.judged.judge_frame()
    }

    /// The record of the episode, ended by `end`.
    pub fn record(&self, end: End) -> EpisodeRecord {
        let judge = self.judged.judge();
        let (initial, last) = judge.distances();
        EpisodeRecord {
            spec: self.spec.clone(),
            end,
            success: end == End::Success,
            route_m: self.judged.route_m(),
            timeout_s: self.judged.rules().timeout_s,
            time_s: self.ep().world().time(),
            initial_distance_m: initial,
            final_distance_m: last,
            driven_km: judge.driven_m() / 1000.0,
            counts: judge.counts(),
            intensity: judge.intensity(),
        }
    }

    /// Drives the episode to its end with `driver`, rendering the camera
    /// when there is one and taping each frame when asked: the loop of the
    /// one-episode runner and of a replayed video. `report` is told how
    /// far it has driven every [`REPORT_EVERY_S`] simulated seconds (the
    /// lockstep runner tells its meter after every round instead).
    pub fn drive(
        &mut self,
        weather: &Weather,
        driver: &mut dyn Driver,
        mut camera: Option<Camera>,
        mut tape: Option<&mut Tape>,
        report: &dyn Fn(&[Underway<'_>]),
    ) -> Result<End, RunError> {
        driver.reset(self.judged.ep.info());
        let mut next_report_s = REPORT_EVERY_S;
        loop {
            if self.ep().world().time() >= next_report_s {
                report(&[self.underway()]);
                next_report_s += REPORT_EVERY_S;
            }
            let cam = match camera.as_mut() {
                Some(c) => Some(
                    c.renderer
                        .render(c.scene, self.judged.ep.world(), weather)?,
                ),
                None => None,
            };
            let command = self.judged.ep.command();
            let control = driver.act(&self.judged.ep.observe(cam.as_ref()), command);
            let end = self.step(control);
            if let Some(t) = tape.as_mut() {
                t.frame(&self.judged.ep, cam.as_ref());
            }
            if let Some(end) = end {
                return Ok(end);
            }
        }
    }
}

/// Drives one episode to its end and judges it, telling `report` how far
/// it has got as it goes.
pub fn run_episode(
    spec: &EpisodeSpec,
    suite: &Suite,
    town: Arc<Town>,
    weather: &Weather,
    driver: &mut dyn Driver,
    camera: Option<Camera>,
    report: &dyn Fn(&[Underway<'_>]),
) -> Result<EpisodeRecord, RunError> {
    let mut run = Running::start(spec, suite, town)?;
    let end = run.drive(weather, driver, camera, None, report)?;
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

    /// An episode's time budget: its suite's timeout for the length of its
    /// route, where the judge ends it (a town of `spec` must be loaded).
    pub fn timeout_s(&self, spec: &EpisodeSpec, suite: &Suite) -> Result<f64, RunError> {
        let town = &self.towns[&spec.town];
        let route = sim::route::plan_spawns(town, spec.start, spec.goal).map_err(|e| {
            RunError::Setup(format!("{} {}→{}: {e}", town.name(), spec.start, spec.goal))
        })?;
        Ok(suite.benchmark.timeout.seconds(route.length()))
    }

    /// Every town scene `specs` need on `renderer`, each with its ground
    /// already baked under every sun they meet in that town. A worker
    /// that prepared a town at its first episode there, and baked a sun
    /// at its first frame under it, took memory in steps, hours into a
    /// long run (a whole NoCrash repetition grew 5–10 % when the new town
    /// started); prepared here, before the first episode, its memory is
    /// all taken during the warm-up.
    pub fn scenes(
        &self,
        renderer: &Renderer,
        specs: &[&EpisodeSpec],
    ) -> Result<BTreeMap<String, TownScene>, RunError> {
        let mut scenes = BTreeMap::new();
        for s in specs {
            if !scenes.contains_key(&s.town) {
                scenes.insert(s.town.clone(), renderer.prepare(&self.towns[&s.town])?);
            }
            renderer.bake(&scenes[&s.town], &self.weathers[&s.key.weather])?;
        }
        Ok(scenes)
    }
}
