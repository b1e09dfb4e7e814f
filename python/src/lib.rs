//! `samdrive._native`: the simulator and the dataset for Python.
//!
//! Two classes, kept small so that the Python layer (`samdrive/`) owns the
//! Gymnasium conventions and this one only the Rust objects:
//!
//! - [`Simulator`]: a town's world, route, camera, expert and judge, one
//!   episode at a time (`reset`, `step`, `observe`), judged by the same
//!   rules as the `bench` binary (`sim::judge`).
//! - [`EpisodeFile`]: one of the collector's episode files, frame by frame
//!   (`sim::dataset::EpisodeReader`).
//! - [`step_many`]: several simulators stepped at once on threads, for the
//!   vectorised environment.
//! - [`bench::run_suite`]: a benchmark suite driven by a Python policy,
//!   through `bench`'s own runner, judge, results files and tables.
//! - [`compare::compare`]: two results folders episode by episode
//!   (`bench compare`).
//!
//! Images cross as `bytes` (row-major, 88 × 200 × 3 and 88 × 200); the
//! Python layer makes numpy arrays of them without a copy. Every failure
//! is a Python exception naming what was wrong, never a crash.

mod bench;
mod compare;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use pyo3::exceptions::{PyIOError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use sim::Town;
use sim::dataset::EpisodeReader;
use sim::driver::Driver;
use sim::expert::Expert;
use sim::judge::{End, Rules};
use sim::judged::Judged;
use sim::render::{CameraImage, Renderer, TownScene};
use sim::suite::Suite;
use sim::weather::Weather;
use sim::world::{Control, Scenario};

/// A message as a Python `ValueError`.
fn bad(msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(msg.to_string())
}

/// One episode under way: its world, route and judge (the benchmarks'
/// [`Judged`]), and the expert beside it.
struct Live {
    run: Judged,
    town: Arc<Town>,
    /// The name or path the town was asked by: the key of both the town
    /// and the prepared-scene caches (two files may share a town name).
    key: String,
    weather: u8,
    end: Option<End>,
    expert: Expert,
    camera: Option<CameraImage>,
}

/// The simulator: towns, weathers and the camera loaded once, one episode
/// at a time.
#[pyclass(unsendable, module = "samdrive._native")]
struct Simulator {
    towns: BTreeMap<String, Arc<Town>>,
    weathers: BTreeMap<u8, Weather>,
    renderer: Option<Renderer>,
    scenes: BTreeMap<String, TownScene>,
    camera: bool,
    nocrash: Option<Suite>,
    live: Option<Live>,
}

impl Simulator {
    /// One frame of [`Simulator::step`], with plain errors, so that
    /// [`step_many`] can run it on another thread.
    fn step_frame(
        &mut self,
        (steer, throttle, brake): (f64, f64, f64),
    ) -> Result<Option<String>, String> {
        let live = self.live.as_mut().ok_or("no episode: call reset() first")?;
        if live.end.is_some() {
            return Err("the episode has ended: call reset() for the next one".into());
        }
        let control = Control {
            steer,
            throttle,
            brake,
        }
        .clamped();
        live.end = live.run.step(control);
        let end = live.end.map(end_name);
        self.render().map_err(|e| e.to_string())?;
        Ok(end)
    }

    fn town(&mut self, name: &str) -> PyResult<Arc<Town>> {
        if let Some(t) = self.towns.get(name) {
            return Ok(t.clone());
        }
        let t = Arc::new(Town::load(sim::assets::town_path(name)).map_err(bad)?);
        self.towns.insert(name.to_string(), t.clone());
        Ok(t)
    }

    fn weather(&mut self, id: u8) -> PyResult<()> {
        if let std::collections::btree_map::Entry::Vacant(slot) = self.weathers.entry(id) {
            let dir = sim::assets::data_root().join("weathers");
            slot.insert(Weather::load_id(&dir, id).map_err(bad)?);
        }
        Ok(())
    }

    /// The NoCrash suite, read once: the rules episodes are judged by.
    fn nocrash(&mut self) -> PyResult<&Suite> {
        if self.nocrash.is_none() {
            self.nocrash = Some(Suite::named("nocrash").map_err(bad)?);
        }
        Ok(self.nocrash.as_ref().expect("just read"))
    }

    fn live(&self) -> PyResult<&Live> {
        self.live
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("no episode: call reset() first"))
    }

    /// Renders the live episode's camera (when the simulator has one).
    fn render(&mut self) -> PyResult<()> {
        let Some(live) = self.live.as_mut() else {
            return Ok(());
        };
        if !self.camera {
            return Ok(());
        }
        let name = live.key.clone();
        if !self.scenes.contains_key(&name) {
            if self.renderer.is_none() {
                self.renderer =
                    Some(Renderer::new().map_err(|e| PyRuntimeError::new_err(e.to_string()))?);
            }
            let scene = self
                .renderer
                .as_ref()
                .expect("just made")
                .prepare(&live.town);
            let scene = scene.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            self.scenes.insert(name.clone(), scene);
        }
        let renderer = self.renderer.as_mut().expect("made with the scene");
        let weather = &self.weathers[&live.weather];
        let cam = renderer
            .render(&self.scenes[&name], live.run.ep.world(), weather)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        live.camera = Some(cam);
        Ok(())
    }
}

#[pymethods]
impl Simulator {
    /// A simulator; `camera=False` skips rendering (observations without
    /// images, several times faster).
    #[new]
    #[pyo3(signature = (camera = true))]
    fn new(camera: bool) -> Self {
        Self {
            towns: BTreeMap::new(),
            weathers: BTreeMap::new(),
            renderer: None,
            scenes: BTreeMap::new(),
            camera,
            nocrash: None,
            live: None,
        }
    }

    /// Starts an episode in `town` under CARLA weather `weather` from
    /// spawn point `start` to spawn point `goal`, with that much traffic,
    /// seeded by `seed`, judged by the NoCrash suite's rules
    /// (`suites/nocrash.ron`: its timeout for the route's length, its
    /// arrival distance, collisions end the episode) unless `timeout_s`,
    /// `success_m` or `collisions_end` say otherwise.
    #[pyo3(signature = (town, weather, start, goal, vehicles = 0, pedestrians = 0, seed = 0,
        timeout_s = None, success_m = None, collisions_end = None))]
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        town: &str,
        weather: u8,
        start: usize,
        goal: usize,
        vehicles: usize,
        pedestrians: usize,
        seed: u64,
        timeout_s: Option<f64>,
        success_m: Option<f64>,
        collisions_end: Option<bool>,
    ) -> PyResult<()> {
        let t = self.town(town)?;
        self.weather(weather)?;
        let spawns = t.spawn_points();
        for (what, i) in [("start", start), ("goal", goal)] {
            if i >= spawns.len() {
                return Err(bad(format!(
                    "{what} {i}: {} has spawn points 0..{}",
                    t.name(),
                    spawns.len()
                )));
            }
        }
        let scenario = Scenario {
            town: t.clone(),
            weather,
            vehicles,
            pedestrians,
            seed,
            ego: Some(start),
        };
        for (what, v) in [("timeout_s", timeout_s), ("success_m", success_m)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(bad(format!("{what} {v}: must be positive")));
            }
        }
        let benchmark = &self.nocrash()?.benchmark;
        let run = Judged::start(scenario, goal, |route_m| {
            let rules = Rules::of(benchmark, route_m);
            Rules {
                timeout_s: timeout_s.unwrap_or(rules.timeout_s),
                success_m: success_m.unwrap_or(rules.success_m),
                collisions_end: collisions_end.unwrap_or(rules.collisions_end),
            }
        })
        .map_err(|e| bad(format!("{town} {start}→{goal}: {e}")))?;
        let mut expert = Expert::default();
        expert.reset(run.ep.info());
        self.live = Some(Live {
            run,
            town: t,
            key: town.to_string(),
            weather,
            end: None,
            expert,
            camera: None,
        });
        self.render()
    }

    /// Steps one 0.1 s frame with the control (clamped to its ranges) and
    /// judges it: the episode's end ("success", "timeout",
    /// "collision_vehicle", "collision_pedestrian", "collision_other"), or
    /// None while it goes on.
    fn step(&mut self, steer: f64, throttle: f64, brake: f64) -> PyResult<Option<String>> {
        self.step_frame((steer, throttle, brake))
            .map_err(PyRuntimeError::new_err)
    }

    /// What a driver sees now: `rgb` and `segmentation` (bytes, or None
    /// without a camera), `speed` (m/s), `command` (CARLA's code: 2 follow,
    /// 3 left, 4 right, 5 straight, 0 goal), `intentions` (traffic light,
    /// vehicle, pedestrian; 1 = free, 0 = stop), and where the episode
    /// stands: `time_s`, `progress_m`, `route_m`, `timeout_s`, the judge's
    /// `counts` (JSON) and the ego's `x`, `y`, `yaw` (privileged).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let live = self.live()?;
        let obs = live.run.ep.observe(live.camera.as_ref());
        let d = PyDict::new(py);
        match &live.camera {
            Some(c) => {
                d.set_item("rgb", PyBytes::new(py, &c.rgb))?;
                d.set_item("segmentation", PyBytes::new(py, &c.seg))?;
            }
            None => {
                d.set_item("rgb", py.None())?;
                d.set_item("segmentation", py.None())?;
            }
        }
        d.set_item("speed", obs.speed)?;
        d.set_item("command", live.run.ep.command().code())?;
        let i = obs.intentions;
        d.set_item("intentions", (i.traffic_light, i.vehicle, i.pedestrian))?;
        d.set_item("time_s", live.run.ep.world().time())?;
        d.set_item("progress_m", live.run.ep.progress())?;
        d.set_item("route_m", live.run.route_m())?;
        d.set_item("timeout_s", live.run.rules().timeout_s)?;
        let counts = serde_json::to_string(&live.run.judge().counts())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("counts", counts)?;
        d.set_item("driven_m", live.run.judge().driven_m())?;
        let (x, y, yaw) = live
            .run
            .ep
            .world()
            .measurements()
            .ego
            .map_or((0.0, 0.0, 0.0), |e| (e.pos.x, e.pos.y, e.yaw));
        d.set_item("x", x)?;
        d.set_item("y", y)?;
        d.set_item("yaw", yaw)?;
        Ok(d)
    }

    /// The rule-based expert's (steer, throttle, brake) for the frame now
    /// (privileged: it sees the whole world).
    fn expert(&mut self) -> PyResult<(f64, f64, f64)> {
        let live = self
            .live
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("no episode: call reset() first"))?;
        let obs = live.run.ep.observe(live.camera.as_ref());
        let command = live.run.ep.command();
        let c = live.expert.act(&obs, command);
        Ok((c.steer, c.throttle, c.brake))
    }

    /// Spawn points of `town`: how many there are.
    fn spawn_points(&mut self, town: &str) -> PyResult<usize> {
        Ok(self.town(town)?.spawn_points().len())
    }
}

/// The Python name of an episode's end.
fn end_name(end: End) -> String {
    match end {
        End::Success => "success".into(),
        End::Timeout => "timeout".into(),
        End::Collision(c) => format!("collision_{c:?}").to_lowercase(),
    }
}

/// One episode file of a collection, frame by frame.
#[pyclass(unsendable, module = "samdrive._native")]
struct EpisodeFile {
    reader: EpisodeReader,
    path: PathBuf,
}

#[pymethods]
impl EpisodeFile {
    /// Opens (and checks the header of) the episode file at `path`.
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let reader = EpisodeReader::open(&path)
            .map_err(|e| PyIOError::new_err(format!("{}: {e}", path.display())))?;
        Ok(Self { reader, path })
    }

    /// Frames in the file.
    fn __len__(&self) -> usize {
        self.reader.len()
    }

    /// The episode's settings (town, weather, traffic, seed, start, goals)
    /// as JSON.
    fn meta(&self) -> PyResult<String> {
        serde_json::to_string(&self.reader.meta).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Frame `i`: `rgb`, `segmentation` (bytes), `speed`, `command`,
    /// `intentions`, the expert's label `steer`/`throttle`/`brake`, and the
    /// control that was applied (with the collector's noise).
    fn frame<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        if i >= self.reader.len() {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "{}: frame {i} of {}",
                self.path.display(),
                self.reader.len()
            )));
        }
        let f = self
            .reader
            .frame(i)
            .map_err(|e| PyIOError::new_err(format!("{}: frame {i}: {e}", self.path.display())))?;
        let d = PyDict::new(py);
        d.set_item("rgb", PyBytes::new(py, &f.rgb))?;
        d.set_item("segmentation", PyBytes::new(py, &f.seg))?;
        d.set_item("speed", f.speed)?;
        d.set_item("command", f.command.code())?;
        let n = f.intentions;
        d.set_item("intentions", (n.traffic_light, n.vehicle, n.pedestrian))?;
        d.set_item("steer", f.expert.steer)?;
        d.set_item("throttle", f.expert.throttle)?;
        d.set_item("brake", f.expert.brake)?;
        let a = f.applied;
        d.set_item("applied", (a.steer, a.throttle, a.brake))?;
        Ok(d)
    }
}

/// Steps each simulator of `sims` one frame with its action, all at once
/// on as many threads, without the GIL: the native half of
/// `samdrive.VecDrivingEnv` (each simulator owns its world and camera, so
/// the results are those of stepping them one by one). One result per
/// simulator — `(end, None)` or `(None, error)` — so that a failure of one
/// does not hide what the others did.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn step_many(
    py: Python<'_>,
    mut sims: Vec<PyRefMut<'_, Simulator>>,
    actions: Vec<(f64, f64, f64)>,
) -> PyResult<Vec<(Option<String>, Option<String>)>> {
    if sims.len() != actions.len() {
        return Err(bad(format!(
            "{} simulators but {} actions",
            sims.len(),
            actions.len()
        )));
    }
    let mut refs: Vec<&mut Simulator> = sims.iter_mut().map(|s| &mut **s).collect();
    let results: Vec<Result<Option<String>, String>> = py.detach(|| {
        std::thread::scope(|scope| {
            let handles: Vec<_> = refs
                .iter_mut()
                .zip(&actions)
                .map(|(sim, &a)| scope.spawn(move || sim.step_frame(a)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err("a simulator thread panicked".into()))
                })
                .collect()
        })
    });
    Ok(results
        .into_iter()
        .map(|r| match r {
            Ok(end) => (end, None),
            Err(e) => (None, Some(e)),
        })
        .collect())
}

/// The episode files of the collection in `dir`, in episode order.
#[pyfunction]
fn episode_files(dir: PathBuf) -> PyResult<Vec<PathBuf>> {
    let list = sim::dataset::episodes(&dir)
        .map_err(|e| PyIOError::new_err(format!("{}: {e}", dir.display())))?;
    Ok(list.into_iter().map(|(_, p)| p).collect())
}

/// The folder holding `towns/`, `weathers/` and `suites/`.
#[pyfunction]
fn data_root() -> PathBuf {
    sim::assets::data_root()
}

/// The (start, goal) pairs of pose list `task` of `town` in suite `suite`
/// (`nocrash`, `corl2017` or a path).
#[pyfunction]
fn poses(suite: &str, town: &str, task: &str) -> PyResult<Vec<(usize, usize)>> {
    let lists = sim::suite::PoseLists::load(&sim::assets::suite_path(suite)).map_err(bad)?;
    let tasks = lists
        .poses
        .get(town)
        .ok_or_else(|| bad(format!("suite {suite}: no town {town}")))?;
    tasks.get(task).cloned().ok_or_else(|| {
        let names: Vec<&str> = tasks.keys().map(|s| s.as_str()).collect();
        bad(format!(
            "suite {suite}, {town}: no pose list {task} ({})",
            names.join(", ")
        ))
    })
}

/// The (vehicles, pedestrians) of task `task` (case aside: `empty`,
/// `regular`, `dense` for NoCrash) in `town`, as suite `suite` sets them.
#[pyfunction]
fn traffic(suite: &str, town: &str, task: &str) -> PyResult<(usize, usize)> {
    let s = Suite::named(suite).map_err(bad)?;
    let tasks = &s.benchmark.tasks;
    let t = tasks
        .iter()
        .find(|t| t.name.eq_ignore_ascii_case(task))
        .ok_or_else(|| {
            let names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
            bad(format!(
                "suite {suite}: no task {task} ({})",
                names.join(", ")
            ))
        })?;
    t.traffic.get(town).copied().ok_or_else(|| {
        bad(format!(
            "suite {suite}, task {}: no traffic for town {town}",
            t.name
        ))
    })
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulator>()?;
    m.add_class::<EpisodeFile>()?;
    m.add_function(wrap_pyfunction!(step_many, m)?)?;
    m.add_function(wrap_pyfunction!(episode_files, m)?)?;
    m.add_function(wrap_pyfunction!(data_root, m)?)?;
    m.add_function(wrap_pyfunction!(poses, m)?)?;
    m.add_function(wrap_pyfunction!(traffic, m)?)?;
    m.add_function(wrap_pyfunction!(bench::run_suite, m)?)?;
    m.add_function(wrap_pyfunction!(bench::report_all, m)?)?;
    m.add_function(wrap_pyfunction!(bench::records, m)?)?;
    m.add_function(wrap_pyfunction!(compare::compare, m)?)?;
    Ok(())
}
