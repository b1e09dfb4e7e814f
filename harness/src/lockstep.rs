//! Episodes in lockstep, driven by one batched call per frame.
//!
//! A network driving one episode at a time spends most of a frame on a
//! batch-1 forward pass; asked for a whole batch of frames at once it
//! costs a fraction of that per frame. So `--batch N` episodes run side by
//! side in N slots: worker threads step their worlds, judge them and render
//! their cameras (each worker owns a renderer and a fixed share of the
//! slots), then the driver gets every slot's observation in one
//! [`BatchDriver::act_batch`] call (libtorch spreads it over all cores), and
//! so on. An episode that ends frees its slot for the next one in the
//! queue.
//!
//! Everything that decides a result is fixed by the plan, never by thread
//! timing: episodes enter slots in queue order (longest timeout first),
//! lowest free slot first,
//! records are appended in slot order, and a slot keeps its row in the
//! batch, so the same command writes the same `episodes.jsonl`, line for
//! line.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use sim::Command;
use sim::driver::{BatchDriver, EpisodeInfo, Observation};
use sim::driver::{Intentions, Waypoints};
use sim::render::{CameraImage, Renderer, TownScene};
use sim::world::Control;

use crate::episode::{Assets, RunError, Running};
use crate::record::{EpisodeRecord, EpisodeSpec, Results};
use crate::runner::{Run, Underway};
use crate::suite::Suite;
use crate::tape::Tape;
use crate::video::Videos;

/// Where the lockstep run's time went, summed over all frames (worker
/// times over all workers).
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    /// Frames stepped (one per live slot per round).
    pub frames: u64,
    /// Lockstep rounds (driver calls).
    pub rounds: u64,
    /// Stepping worlds (physics, traffic, episode bookkeeping).
    pub world: Duration,
    /// Judging frames.
    pub judge: Duration,
    /// Rendering cameras.
    pub camera: Duration,
    /// Waypoints, intentions and commands for the observations.
    pub observe: Duration,
    /// Building worlds for new episodes, and writing videos.
    pub setup: Duration,
    /// The driver's batched calls.
    pub driver: Duration,
    /// The whole run, wall clock.
    pub wall: Duration,
}

impl Timings {
    fn add(&mut self, o: &Timings) {
        self.world += o.world;
        self.judge += o.judge;
        self.camera += o.camera;
        self.observe += o.observe;
        self.setup += o.setup;
        self.frames += o.frames;
    }

    /// Closed-loop frames per second of wall time.
    pub fn frames_per_s(&self) -> f64 {
        self.frames as f64 / self.wall.as_secs_f64().max(1e-9)
    }

    /// Milliseconds per frame of each part (worker parts are CPU time of
    /// one worker; the driver's is wall time of its call), for the report.
    pub fn per_frame_ms(&self) -> [(&'static str, f64); 6] {
        let n = self.frames.max(1) as f64;
        let ms = |d: Duration| d.as_secs_f64() * 1e3 / n;
        [
            ("world", ms(self.world)),
            ("judge", ms(self.judge)),
            ("camera", ms(self.camera)),
            ("observe", ms(self.observe)),
            ("setup", ms(self.setup)),
            ("driver", ms(self.driver)),
        ]
    }
}

/// What a driver needs of one slot's frame, computed on its worker.
struct Seen {
    speed: f64,
    intentions: Intentions,
    waypoints: Waypoints,
    command: Command,
}

/// One place in the batch.
struct Slot {
    /// Its row in the driver's batch.
    id: usize,
    /// The episode to start at the next round (index into the queue).
    next: Option<usize>,
    run: Option<Running>,
    tape: Option<Tape>,
    cam: Option<CameraImage>,
    seen: Option<Seen>,
    control: Option<Control>,
    /// The record of an episode that ended in the last round.
    done: Option<EpisodeRecord>,
}

/// What every worker reads.
struct Shared<'a> {
    queue: &'a [&'a EpisodeSpec],
    suite: &'a Suite,
    assets: &'a Assets,
    /// Whether episodes render their cameras: for a driver that looks, or
    /// for videos.
    renders: bool,
    videos: Videos,
    video_dir: &'a Path,
}

/// A worker thread's share: its slots and its renderer.
struct Worker {
    slots: Vec<Slot>,
    renderer: Option<Renderer>,
    scenes: BTreeMap<String, TownScene>,
}

impl Worker {
    /// One round for every slot: step with the control it was given,
    /// judge, end; start a queued episode; render and observe.
    fn round(&mut self, sh: &Shared) -> Result<Timings, RunError> {
        let mut t = Timings::default();
        for k in 0..self.slots.len() {
            self.step(k, sh, &mut t)?;
            self.start(k, sh, &mut t)?;
            self.observe(k, sh, &mut t)?;
        }
        Ok(t)
    }

    fn step(&mut self, k: usize, sh: &Shared, t: &mut Timings) -> Result<(), RunError> {
        let slot = &mut self.slots[k];
        let (Some(run), Some(control)) = (slot.run.as_mut(), slot.control.take()) else {
            return Ok(());
        };
        let t0 = Instant::now();
        run.judged.ep.step(control);
        let t1 = Instant::now();
        let end = run.judge_frame();
        t.world += t1 - t0;
        t.judge += t1.elapsed();
        t.frames += 1;
        if let Some(tape) = slot.tape.as_mut() {
            tape.frame(run.ep(), slot.cam.as_ref());
        }
        let Some(end) = end else { return Ok(()) };
        let rec = run.record(end);
        if sh.videos.wants(&rec)
            && let Some(tape) = slot.tape.take()
        {
            let t0 = Instant::now();
            tape.write(&rec, run.ep(), sh.video_dir)?;
            t.setup += t0.elapsed();
        }
        slot.run = None;
        slot.tape = None;
        slot.seen = None;
        slot.done = Some(rec);
        Ok(())
    }

    fn start(&mut self, k: usize, sh: &Shared, t: &mut Timings) -> Result<(), RunError> {
        let Some(i) = self.slots[k].next.take() else {
            return Ok(());
        };
        let t0 = Instant::now();
        let spec = sh.queue[i];
        let town = sh.assets.towns[&spec.town].clone();
        if sh.renders && self.renderer.is_none() {
            let renderer = Renderer::new()?;
            self.scenes = sh.assets.scenes(&renderer, sh.queue)?;
            self.renderer = Some(renderer);
        }
        let slot = &mut self.slots[k];
        slot.run = Some(Running::start(spec, sh.suite, Arc::clone(&town))?);
        slot.tape = (sh.videos != Videos::None).then(Tape::default);
        t.setup += t0.elapsed();
        Ok(())
    }

    fn observe(&mut self, k: usize, sh: &Shared, t: &mut Timings) -> Result<(), RunError> {
        let slot = &mut self.slots[k];
        let Some(run) = slot.run.as_ref() else {
            return Ok(());
        };
        let t0 = Instant::now();
        // A renderer exists only when the run renders (see `start`).
        slot.cam = match self.renderer.as_mut() {
            Some(r) => {
                let weather = &sh.assets.weathers[&run.spec.key.weather];
                Some(r.render(&self.scenes[&run.spec.town], run.ep().world(), weather)?)
            }
            None => None,
        };
        let t1 = Instant::now();
        let obs = run.ep().observe(None);
        slot.seen = Some(Seen {
            speed: obs.speed,
            intentions: obs.intentions,
            waypoints: obs.waypoints,
            command: run.ep().command(),
        });
        t.camera += t1 - t0;
        t.observe += t1.elapsed();
        Ok(())
    }
}

/// Runs the episodes of `run` not yet recorded in lockstep batches of
/// `batch` slots spread over its workers, `driver` deciding for all of
/// them at once. Episodes its `videos` wants get their GIFs, from what was
/// recorded as they ran.
pub fn run(run: &Run, batch: usize, driver: &mut dyn BatchDriver) -> Result<Timings, RunError> {
    let Run {
        specs,
        suite,
        results,
        workers,
        videos,
        video_dir,
        on_done,
        on_underway,
    } = *run;
    let mut queue = run.pending();
    let mut total = Timings::default();
    if queue.is_empty() {
        return Ok(total);
    }
    let wall = Instant::now();
    let assets = Assets::load(specs)?;
    longest_first(&mut queue, suite, &assets)?;
    let batch = batch.clamp(1, queue.len());
    let workers = workers.clamp(1, batch);
    let sh = Shared {
        queue: &queue,
        suite,
        assets: &assets,
        renders: driver.needs_camera() || videos != Videos::None,
        videos,
        video_dir,
    };
    // Slot s lives on worker s % workers.
    let mut pool: Vec<Worker> = (0..workers)
        .map(|w| Worker {
            slots: (w..batch)
                .step_by(workers)
                .map(|id| Slot {
                    id,
                    next: None,
                    run: None,
                    tape: None,
                    cam: None,
                    seen: None,
                    control: None,
                    done: None,
                })
                .collect(),
            renderer: None,
            scenes: BTreeMap::new(),
        })
        .collect();
    let mut next = 0;
    assign(&mut pool, &queue, &mut next, driver);
    loop {
        let parts = round(&mut pool, &sh)?;
        let stepped: u64 = parts.iter().map(|p| p.frames).sum();
        for p in &parts {
            total.add(p);
        }
        if stepped > 0 {
            on_underway(&underway(&pool));
        }
        total.rounds += 1;
        collect(&mut pool, results, on_done)?;
        assign(&mut pool, &queue, &mut next, driver);
        if pool
            .iter()
            .flat_map(|w| &w.slots)
            .all(|s| s.run.is_none() && s.next.is_none())
        {
            break;
        }
        let t0 = Instant::now();
        let controls = {
            let frames = frames(&pool, batch);
            driver.act_batch(&frames)
        };
        total.driver += t0.elapsed();
        if let Some(why) = driver.failure() {
            return Err(RunError::Driver(why));
        }
        if controls.len() != batch {
            let why = format!("{} controls for a batch of {batch}", controls.len());
            return Err(RunError::Driver(why));
        }
        for s in pool.iter_mut().flat_map(|w| &mut w.slots) {
            if s.seen.is_some() {
                s.control = Some(controls[s.id]);
            }
        }
    }
    total.wall = wall.elapsed();
    Ok(total)
}

/// Orders the queue by timeout, longest first (ties in plan order): a
/// learned driver often drives until its timeout, and the run ends when
/// its last episode does, so long episodes should not start last, with
/// the batch nearly empty around them. The order depends on the plan only.
fn longest_first(
    queue: &mut [&EpisodeSpec],
    suite: &Suite,
    assets: &Assets,
) -> Result<(), RunError> {
    let mut timeout = BTreeMap::new();
    for s in queue.iter() {
        timeout.insert(&s.key, assets.timeout_s(s, suite)?);
    }
    queue.sort_by(|a, b| timeout[&b.key].total_cmp(&timeout[&a.key]));
    Ok(())
}

/// One round on every worker at once (the first on this thread).
fn round(pool: &mut [Worker], sh: &Shared) -> Result<Vec<Timings>, RunError> {
    let (first, rest) = pool.split_first_mut().expect("at least one worker");
    let (mine, others) = std::thread::scope(|scope| {
        let handles: Vec<_> = rest
            .iter_mut()
            .map(|w| scope.spawn(move || w.round(sh)))
            .collect();
        let mine = first.round(sh);
        let others: Vec<_> = handles
            .into_iter()
            .map(|h| h.join().expect("a lockstep worker panicked"))
            .collect();
        (mine, others)
    });
    std::iter::once(mine).chain(others).collect()
}

/// The episodes still under way, with how far each has driven.
fn underway(pool: &[Worker]) -> Vec<Underway<'_>> {
    pool.iter()
        .flat_map(|w| &w.slots)
        .filter_map(|s| s.run.as_ref())
        .map(Running::underway)
        .collect()
}

/// Appends the records of episodes that just ended, in slot order.
fn collect(
    pool: &mut [Worker],
    results: &Results,
    on_done: &(dyn Fn(&EpisodeRecord) + Sync),
) -> Result<(), RunError> {
    let mut done: Vec<(usize, EpisodeRecord)> = pool
        .iter_mut()
        .flat_map(|w| &mut w.slots)
        .filter_map(|s| s.done.take().map(|r| (s.id, r)))
        .collect();
    done.sort_by_key(|(id, _)| *id);
    for (_, rec) in &done {
        results.append(rec)?;
        on_done(rec);
    }
    Ok(())
}

/// Gives every free slot, lowest first, the next queued episode.
fn assign(
    pool: &mut [Worker],
    queue: &[&EpisodeSpec],
    next: &mut usize,
    driver: &mut dyn BatchDriver,
) {
    let mut free: Vec<&mut Slot> = pool
        .iter_mut()
        .flat_map(|w| &mut w.slots)
        .filter(|s| s.run.is_none() && s.next.is_none())
        .collect();
    free.sort_by_key(|s| s.id);
    for s in free {
        let Some(spec) = queue.get(*next) else { return };
        s.next = Some(*next);
        *next += 1;
        driver.reset(s.id, &info(spec));
    }
}

/// What a driver is told at an episode's start, from its spec alone.
fn info(spec: &EpisodeSpec) -> EpisodeInfo {
    EpisodeInfo {
        town: spec.town.clone(),
        weather: spec.key.weather,
        start: spec.start,
        goal: spec.goal,
        vehicles: spec.vehicles,
        pedestrians: spec.pedestrians,
        seed: spec.seed,
    }
}

/// The batch: slot `k`'s observation at row `k`.
fn frames(pool: &[Worker], batch: usize) -> Vec<Option<(Observation<'_>, Command)>> {
    let mut out: Vec<Option<(Observation, Command)>> = (0..batch).map(|_| None).collect();
    for s in pool.iter().flat_map(|w| &w.slots) {
        if let (Some(run), Some(seen)) = (s.run.as_ref(), s.seen.as_ref()) {
            out[s.id] = Some((
                Observation {
                    speed: seen.speed,
                    camera: s.cam.as_ref(),
                    intentions: seen.intentions,
                    waypoints: seen.waypoints,
                    world: run.ep().world(),
                },
                seen.command,
            ));
        }
    }
    out
}
