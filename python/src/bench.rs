//! `samdrive._native.run_suite`: a benchmark suite driven by a Python
//! policy, through the same lockstep runner, judge, results files and
//! tables as the `bench` binary (`harness`).
//!
//! Worlds step and cameras render on worker threads without the GIL; once
//! per frame the runner hands every slot's observation to the Python
//! adapter (`samdrive.bench`) in one call, as flat bytes and lists that the
//! adapter turns into numpy arrays. A policy that raises (or a Ctrl-C)
//! stops the run after that frame, with every finished episode kept in
//! `episodes.jsonl`, so that running it again resumes.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

use clap::ValueEnum;
use harness::folder::{self, FolderError};
use harness::identity::IdentityError;
use harness::lockstep;
use harness::machine::Machine;
use harness::progress::Progress;
use harness::record::EpisodeRecord;
use harness::report;
use harness::runner::{self, Filter, Run, Underway};
use harness::shard::{self, Shard};
use harness::suite::Suite;
use harness::video::Videos;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use sim::Command;
use sim::driver::{BatchDriver, Driver, EpisodeInfo, Observation};
use sim::expert::Expert;
use sim::world::Control;

/// Pixels of a camera frame (88 rows × 200 columns, the benchmarks'
/// camera): an empty slot's rows are zeros of this size.
const PIXELS: usize = 88 * 200;

/// The Python adapter as a [`BatchDriver`]: `adapter.act(batch)` once per
/// frame, `adapter.reset(slot, episode)` when a slot starts an episode.
struct PyDriver {
    adapter: Py<PyAny>,
    camera: bool,
    /// The expert per slot, when the policy may see its action
    /// (`privileged`).
    experts: Option<Vec<Expert>>,
    /// What the policy raised, once it raised: re-raised as it was when
    /// the run stops.
    error: Option<PyErr>,
}

impl PyDriver {
    /// The frame's batch as a dict of flat bytes and lists (row `k` is
    /// slot `k`; an empty slot has zeros and `live` False).
    fn batch<'py>(
        &mut self,
        py: Python<'py>,
        frames: &[Option<(Observation, Command)>],
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = frames.len();
        let (mut rgb, mut seg) = (Vec::new(), Vec::new());
        let (mut speed, mut command, mut live) = (vec![0.0; n], vec![2u8; n], vec![false; n]);
        let mut intentions = vec![(1.0, 1.0, 1.0); n];
        let mut expert = vec![(0.0, 0.0, 1.0); n];
        for (k, f) in frames.iter().enumerate() {
            let Some((obs, cmd)) = f else {
                if self.camera {
                    rgb.resize(rgb.len() + 3 * PIXELS, 0);
                    seg.resize(seg.len() + PIXELS, 0);
                }
                continue;
            };
            if self.camera {
                let cam = obs.camera.ok_or_else(|| {
                    PyRuntimeError::new_err(
                        "the runner gave no camera frame to a policy that looks",
                    )
                })?;
                rgb.extend_from_slice(&cam.rgb);
                seg.extend_from_slice(&cam.seg);
            }
            speed[k] = obs.speed;
            command[k] = cmd.code();
            live[k] = true;
            let i = obs.intentions;
            intentions[k] = (i.traffic_light, i.vehicle, i.pedestrian);
            if let Some(ex) = self.experts.as_mut() {
                let c = ex[k].act(obs, *cmd);
                expert[k] = (c.steer, c.throttle, c.brake);
            }
        }
        let d = PyDict::new(py);
        if self.camera {
            d.set_item("rgb", PyBytes::new(py, &rgb))?;
            d.set_item("segmentation", PyBytes::new(py, &seg))?;
        }
        d.set_item("speed", speed)?;
        d.set_item("command", command)?;
        d.set_item("intentions", intentions)?;
        d.set_item("live", live)?;
        if self.experts.is_some() {
            d.set_item("expert", expert)?;
        }
        Ok(d)
    }

    /// One frame through the adapter: its controls, or why not.
    fn call(&mut self, frames: &[Option<(Observation, Command)>]) -> PyResult<Vec<Control>> {
        Python::attach(|py| {
            py.check_signals()?;
            let batch = self.batch(py, frames)?;
            let out = self.adapter.bind(py).call_method1("act", (batch,))?;
            let controls: Vec<(f64, f64, f64)> = out.extract()?;
            Ok(controls
                .into_iter()
                .map(|(steer, throttle, brake)| {
                    Control {
                        steer,
                        throttle,
                        brake,
                    }
                    .clamped()
                })
                .collect())
        })
    }
}

impl BatchDriver for PyDriver {
    fn reset(&mut self, slot: usize, episode: &EpisodeInfo) {
        if let Some(ex) = self.experts.as_mut() {
            ex[slot].reset(episode);
        }
        if self.error.is_some() {
            return;
        }
        let r = Python::attach(|py| -> PyResult<()> {
            let info = PyDict::new(py);
            info.set_item("town", &episode.town)?;
            info.set_item("weather", episode.weather)?;
            info.set_item("start", episode.start)?;
            info.set_item("goal", episode.goal)?;
            info.set_item("vehicles", episode.vehicles)?;
            info.set_item("pedestrians", episode.pedestrians)?;
            info.set_item("seed", episode.seed)?;
            self.adapter
                .bind(py)
                .call_method1("reset", (slot, info))
                .map(|_| ())
        });
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    fn act_batch(&mut self, frames: &[Option<(Observation, Command)>]) -> Vec<Control> {
        if self.error.is_none() {
            match self.call(frames) {
                Ok(c) => return c,
                Err(e) => self.error = Some(e),
            }
        }
        vec![Control::default(); frames.len()]
    }

    fn needs_camera(&self) -> bool {
        self.camera
    }

    fn failure(&mut self) -> Option<String> {
        self.error
            .as_ref()
            .map(|e| format!("the policy raised {e}"))
    }
}

/// What `run_suite` runs: the suite, the episodes and where they go.
struct Plan {
    suite: Suite,
    wanted: BTreeSet<harness::record::EpisodeKey>,
    specs: Vec<harness::record::EpisodeSpec>,
    dir: PathBuf,
}

/// The plan of a run, failing on a bad argument before anything runs.
#[allow(clippy::too_many_arguments)]
fn plan(
    suite: &str,
    command: &str,
    name: &str,
    dir: PathBuf,
    conditions: Vec<String>,
    traffic: Vec<String>,
    routes: Option<(usize, usize)>,
    reps: u32,
    seed: u64,
    part: Option<Shard>,
) -> PyResult<Plan> {
    let bad = |m: String| PyValueError::new_err(m);
    let suite = Suite::named(suite).map_err(|e| bad(e.to_string()))?;
    let traffic = report::tasks_for(command, traffic).map_err(bad)?;
    if let Some((a, b)) = routes
        && a >= b
    {
        return Err(bad(format!("routes ({a}, {b}): an empty range")));
    }
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(bad(format!("name {name:?}: a folder name, no path")));
    }
    let filter = Filter {
        conditions,
        tasks: traffic,
        routes: routes.map(|(a, b)| a..b),
        ..Default::default()
    };
    let runner::Part { wanted, specs } = runner::plan_part(&suite, &filter, reps, seed, part);
    if wanted.is_empty() {
        return Err(bad("no episode matches conditions/traffic/routes".into()));
    }
    Ok(Plan {
        suite,
        wanted,
        specs,
        dir,
    })
}

/// Runs suite `suite`'s episodes with the Python `adapter` (see
/// `samdrive.bench.run`), `batch` of them in lockstep on `workers`
/// threads, filing records in `results/<suite>/<name>/` and the tables of
/// `command` (`nocrash`, `traffic-light`, `traffic-school`, `corl2017`)
/// beside them; `identity` is what the folder records as its driver (a
/// folder another identity wrote is refused). Returns a dict: `episodes`
/// run now, `frames_per_s`, `dir`, `tables` (markdown).
#[pyfunction]
#[pyo3(signature = (adapter, suite, command, name, results, conditions, traffic, routes,
    reps, seed, workers, batch, camera, privileged, videos, shard, identity))]
#[allow(clippy::too_many_arguments)]
pub fn run_suite<'py>(
    py: Python<'py>,
    adapter: Py<PyAny>,
    suite: &str,
    command: &str,
    name: &str,
    results: PathBuf,
    conditions: Vec<String>,
    traffic: Vec<String>,
    routes: Option<(usize, usize)>,
    reps: u32,
    seed: u64,
    workers: usize,
    batch: usize,
    camera: bool,
    privileged: bool,
    videos: &str,
    shard: Option<&str>,
    identity: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let bad = |m: String| PyValueError::new_err(m);
    let videos = Videos::from_str(videos, true)
        .map_err(|_| bad(format!("videos {videos:?}: none, failures or all")))?;
    let part = shard
        .map(Shard::parse)
        .transpose()
        .map_err(|e| bad(format!("shard: {e}")))?;
    if batch == 0 || workers == 0 {
        return Err(bad("batch and workers must be at least 1".into()));
    }
    let (scores, tasks) = report::scores_of(command);
    let dir = results.join(suite).join(name);
    let p = plan(
        suite, command, name, dir, conditions, traffic, routes, reps, seed, part,
    )?;
    // As `bench` opens it: another policy's folder under this name is
    // refused, and this machine is listed.
    let opened =
        folder::open(&p.dir, part, &p.specs, identity, &Machine::this()).map_err(|e| match e {
            FolderError::Identity(IdentityError::Other { .. }) => bad(e.to_string()),
            e => pyo3::exceptions::PyIOError::new_err(e.to_string()),
        })?;
    if let Some(note) = opened.adopted_note(&p.dir, identity) {
        eprintln!("{note}");
    }
    let (res, todo) = (opened.results, opened.todo);
    let io = |e: String| pyo3::exceptions::PyIOError::new_err(e);
    let mut driver = PyDriver {
        adapter,
        camera,
        experts: privileged.then(|| (0..batch).map(|_| Expert::default()).collect()),
        error: None,
    };
    let t0 = Instant::now();
    let run = py.detach(|| {
        let video_dir = p.dir.join("videos");
        let run = Run::new(&p.specs, &p.suite, &res, workers).videos(videos, &video_dir);
        let progress = Progress::new(&p.suite.name, &run)?;
        let on_done = |r: &EpisodeRecord| progress.done(r);
        let on_underway = |u: &[Underway<'_>]| progress.underway(u);
        let run = run.on_done(&on_done).on_underway(&on_underway);
        let timings = lockstep::run(&run, batch, &mut driver);
        progress.finish();
        timings
    });
    if let Some(e) = driver.error.take() {
        return Err(e);
    }
    let timings = run.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let recs = shard::read_planned(&p.dir, &p.wanted).map_err(|e| io(e.to_string()))?;
    let md = report::file_tables(&p.dir, command, &p.suite, name, &recs, scores, tasks)
        .map_err(|e| io(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("episodes", todo)?;
    d.set_item("recorded", recs.len())?;
    d.set_item("frames_per_s", timings.frames_per_s())?;
    d.set_item("seconds", t0.elapsed().as_secs_f64())?;
    d.set_item("dir", p.dir)?;
    d.set_item("tables", md)?;
    Ok(d)
}

/// The tables of every driver under a results directory, beside the
/// paper's numbers (what `bench report` prints), as markdown.
#[pyfunction]
#[pyo3(name = "report")]
pub fn report_all(results: PathBuf) -> PyResult<String> {
    report::report(&results).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The records of a driver's results directory (every shard's file), as
/// JSON lines, for `samdrive.bench.records`.
#[pyfunction]
pub fn records<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyList>> {
    let recs =
        shard::read_all(&dir).map_err(|e| pyo3::exceptions::PyIOError::new_err(e.to_string()))?;
    let lines: Vec<String> = recs
        .iter()
        .map(|r| serde_json::to_string(r).expect("records serialise"))
        .collect();
    PyList::new(py, lines)
}
