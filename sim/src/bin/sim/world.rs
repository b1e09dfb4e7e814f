//! Commands that step a world with traffic and report on it, with no
//! camera: traffic health (`run`), the stepping rate (`bench-step`) and the
//! rule-based expert's driving (`expert`). They are grouped because each
//! builds a world from the shared traffic flags and drives it frame by frame.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use meter::Meter;
use sim::expert::runs::ExpertRun;
use sim::fsutil;
use sim::map::{Canvas, MapOptions};
use sim::town::Town;
use sim::world::{Control, FRAME_DT, Monitor, WINDOW_S, World};

use crate::common::{TrafficArgs, emit, load_town};

/// `sim run`: run the world and report traffic health; optionally a GIF.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    traffic: TrafficArgs,
    /// Simulated seconds.
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// Scenario seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Put an idle (braking) ego at this spawn point.
    #[arg(long)]
    ego: Option<usize>,
    /// Write a bird's-eye animated GIF here (and its last frame as PNG beside it).
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Simulated seconds between GIF frames.
    #[arg(long, default_value_t = 1.0)]
    gif_every: f64,
    /// GIF pixels per metre.
    #[arg(long, default_value_t = 2.0)]
    gif_scale: f64,
}

/// `sim bench-step`: frames per second of physics + traffic.
#[derive(clap::Args)]
pub struct BenchStepArgs {
    #[command(flatten)]
    traffic: TrafficArgs,
    /// Frames to time.
    #[arg(long, default_value_t = 3000)]
    frames: u64,
    /// Ego spawn point (an ego driving straight at 30% throttle); none with --no-ego.
    #[arg(long, default_value_t = 10)]
    ego: usize,
    /// Run without an ego.
    #[arg(long)]
    no_ego: bool,
}

/// `sim expert`: drive the expert on random routes.
#[derive(clap::Args)]
pub struct ExpertArgs {
    #[command(flatten)]
    traffic: TrafficArgs,
    /// Number of random routes.
    #[arg(long, default_value_t = 100)]
    routes: usize,
    /// Seed of the first route (route k uses seed + k).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Drive only shard I of N of the routes (routes I, I+N, …; `env`:
    /// from Slurm's or Kubernetes' environment); merge the shards' records
    /// with `--merge`.
    #[arg(long, value_parser = sim::shard::Shard::parse)]
    shard: Option<sim::shard::Shard>,
    /// Also write the route outcomes to DIR/expert.ron (a shard's to
    /// DIR/expert.shard-I-of-N.ron).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the report of these records files (the shards of one run)
    /// instead of driving.
    #[arg(long, num_args = 1.., conflicts_with_all = ["shard", "out"])]
    merge: Vec<PathBuf>,
}

/// `sim run`: steps the world with an idle (braking) ego or none, watches
/// the traffic, prints the health table and writes the GIF if asked.
pub fn run_world(args: RunArgs) -> Result<()> {
    let RunArgs {
        traffic,
        seconds,
        seed,
        ego,
        gif,
        gif_every,
        gif_scale,
    } = args;
    let TrafficArgs {
        vehicles,
        pedestrians,
        ..
    } = traffic;
    let (t, mut world) = traffic.world(seed, ego)?;
    let frames = (seconds / FRAME_DT).round() as u64;
    let every = ((gif_every / FRAME_DT).round() as u64).max(1);
    let base = gif.as_ref().map(|_| {
        Canvas::new(
            &t,
            &MapOptions {
                scale: gif_scale,
                spawn_points: false,
                spawn_labels: false,
                legend_lines: 0,
                route: None,
            },
        )
    });
    let caption = |time: f64| {
        format!("t = {time:5.1} s  {vehicles} vehicles  {pedestrians} pedestrians  seed {seed}")
    };
    let started = std::time::Instant::now();
    let (monitor, gif_frames) =
        step_and_watch(&t, &mut world, frames, every, base.as_ref(), &caption);
    let wall = started.elapsed().as_secs_f64();
    let mut text = String::new();
    writeln!(
        text,
        "| {} {vehicles} vehicles / {pedestrians} pedestrians, seed {seed} | |\n|---|---:|",
        t.name()
    )?;
    health_report(&mut text, &t, &monitor, wall, gif.is_some())?;
    if let (Some(path), Some(last)) = (&gif, gif_frames.last()) {
        fsutil::write_gif(path, &gif_frames, 100, 100)
            .with_context(|| format!("writing {}", path.display()))?;
        let png = path.with_extension("png");
        fsutil::write_png(&png, last)?;
        writeln!(
            text,
            "\nwrote {} ({} frames) and {}",
            path.display(),
            gif_frames.len(),
            png.display()
        )?;
    }
    emit(&text)
}

/// Steps `frames` frames with the ego braking, monitoring the traffic, and
/// draws every `every`-th frame on a copy of `base` (if any) for the GIF.
fn step_and_watch(
    t: &Town,
    world: &mut World,
    frames: u64,
    every: u64,
    base: Option<&Canvas>,
    caption: &dyn Fn(f64) -> String,
) -> (Monitor, Vec<image::RgbaImage>) {
    let mut gif_frames = Vec::new();
    let mut monitor = Monitor::default();
    let bar = Meter::new("run", frames, "frames");
    for _ in 0..frames {
        let m = world.step(Control {
            brake: 1.0,
            ..Control::default()
        });
        if let Some(base) = base
            && m.frame.is_multiple_of(every)
        {
            let mut c = base.clone();
            c.draw_world(t, m);
            c.caption(&caption(m.time));
            gif_frames.push(c.to_image());
        }
        monitor.observe(world);
        bar.inc(1);
    }
    bar.finish();
    (monitor, gif_frames)
}

/// The traffic-health rows of `sim run`'s table and its collision sites.
fn health_report(
    text: &mut String,
    t: &Town,
    monitor: &Monitor,
    wall: f64,
    gif: bool,
) -> Result<()> {
    let r = monitor.report();
    writeln!(
        text,
        "| simulated | {:.0} s ({:.0}× real time incl. monitoring{}) |",
        r.seconds,
        r.seconds / wall,
        if gif { " and GIF" } else { "" }
    )?;
    writeln!(
        text,
        "| vehicle-hours / NPC km | {:.2} h / {:.1} km |",
        r.vehicle_hours, r.npc_km
    )?;
    writeln!(
        text,
        "| NPC–NPC collisions | {} ({:.2} per 10 vehicle-hours) |",
        r.npc_collisions,
        r.npc_collisions as f64 / r.vehicle_hours.max(1e-9) * 10.0
    )?;
    writeln!(
        text,
        "| lowest share of vehicles moving per {WINDOW_S:.0} s window | {:.1} % |",
        r.min_moved_share * 100.0
    )?;
    writeln!(text, "| stuck vehicles respawned | {} |", r.respawns)?;
    writeln!(
        text,
        "| pedestrian-frames inside buildings | {} |",
        r.pedestrians_in_buildings
    )?;
    for (time, at) in &r.collision_sites {
        let place = match t.surface_at(*at) {
            sim::town::Surface::Junction(j) => format!("in junction {j}"),
            sim::town::Surface::Lane { lane, .. } => format!("on lane {lane}"),
            other => format!("{other:?}"),
        };
        writeln!(
            text,
            "NPC–NPC contact at t = {time:.1} s, ({:.1}, {:.1}) {place}",
            at.x, at.y
        )?;
    }
    Ok(())
}

/// `sim bench-step`.
pub fn run_bench_step(args: BenchStepArgs) -> Result<()> {
    let BenchStepArgs {
        traffic,
        frames,
        ego,
        no_ego,
    } = args;
    let TrafficArgs {
        vehicles,
        pedestrians,
        ..
    } = traffic;
    let ego = (!no_ego).then_some(ego);
    let (t, mut world) = traffic.world(1, ego)?;
    for _ in 0..50 {
        world.step(Control {
            throttle: 0.3,
            ..Control::default()
        });
    }
    let started = std::time::Instant::now();
    for _ in 0..frames {
        world.step(Control {
            throttle: 0.3,
            ..Control::default()
        });
    }
    let wall = started.elapsed().as_secs_f64();
    let mut text = String::new();
    writeln!(
        text,
        "{} with {vehicles} vehicles, {pedestrians} pedestrians, {}: {:.0} frames/s ({:.3} ms per frame, {:.0}× real time), one core",
        t.name(),
        if ego.is_some() {
            "ego driving"
        } else {
            "no ego"
        },
        frames as f64 / wall,
        wall / frames as f64 * 1000.0,
        frames as f64 * FRAME_DT / wall
    )?;
    emit(&text)
}

/// `sim expert`: drives the routes (of its shard), prints the report and
/// writes the records when asked; or merges records and prints theirs.
pub fn run_expert(args: ExpertArgs) -> Result<()> {
    let ExpertArgs {
        traffic,
        routes,
        seed,
        shard,
        out,
        merge,
    } = args;
    if !merge.is_empty() {
        let parts = merge
            .iter()
            .map(|p| ExpertRun::read(p))
            .collect::<Result<Vec<_>, _>>()?;
        return emit(&ExpertRun::merge(parts)?.report());
    }
    let town = Arc::new(load_town(&traffic.town)?);
    let indices = ExpertRun::indices(routes, shard);
    let bar = Meter::new("expert", indices.len() as u64, "routes");
    let outcomes = sim::expert::eval::evaluate(
        &town,
        traffic.vehicles,
        traffic.pedestrians,
        &indices,
        seed,
        &|_| bar.inc(1),
    )?;
    bar.finish();
    let run = ExpertRun {
        town: town.name().to_string(),
        vehicles: traffic.vehicles,
        pedestrians: traffic.pedestrians,
        routes,
        seed,
        shards: shard.map(|s| (s.index, s.count)).into_iter().collect(),
        outcomes,
    };
    if let Some(dir) = out {
        std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
        let path = dir.join(ExpertRun::file_name(shard));
        fsutil::write_atomic(&path, run.to_ron().as_bytes())
            .with_context(|| path.display().to_string())?;
    }
    emit(&run.report())
}
