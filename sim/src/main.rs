//! `sim`: the simulator's command line.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use meter::Meter;
use sim::carla::{ImportOptions, PlannerGraph, RouteShape};
use sim::map::{Canvas, MapOptions};
use sim::render::Renderer;
use sim::route::{corl2017_timeout_s, nocrash_timeout_s, plan_spawns};
use sim::suite::PoseLists;
use sim::town::{Style, Town};
use sim::weather::{self, Weather};
use sim::world::{Control, FRAME_DT, Monitor, Scenario, WINDOW_S, World};
use sim::{assets, fsutil};
use std::sync::Arc;

#[derive(Parser)]
#[command(name = "sim", about = "samdrive's town driving simulator", version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print a town's statistics.
    Info {
        /// Town name (towns/NAME.ron) or path.
        #[arg(long, default_value = "Town01")]
        town: String,
        /// Grid step for the area figures, metres.
        #[arg(long, default_value_t = 0.1)]
        step: f64,
    },
    /// Draw a bird's-eye map of a town, optionally with a route.
    Map {
        /// Town name (towns/NAME.ron) or path.
        #[arg(long, default_value = "Town01")]
        town: String,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
        /// Route to draw, as START:GOAL spawn-point numbers (e.g. 105:29).
        #[arg(long)]
        route: Option<String>,
        /// Pixels per metre.
        #[arg(long, default_value_t = 3.0)]
        scale: f64,
        /// Leave spawn-point numbers out.
        #[arg(long)]
        no_labels: bool,
    },
    /// List the routes of a benchmark suite's pose pairs in a town.
    Routes {
        /// Suite name (suites/NAME.ron) or path: nocrash, corl2017.
        #[arg(long, default_value = "nocrash")]
        suite: String,
        /// Town name (towns/NAME.ron) or path.
        #[arg(long, default_value = "Town01")]
        town: String,
    },
    /// Run the world (idle ego or none) and report traffic health; optionally a GIF.
    Run {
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
    },
    /// Frames per second of physics + traffic, without rendering.
    BenchStep {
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
    },
    /// Render the ego camera (RGB beside the colourised segmentation).
    Render {
        /// Town name (towns/NAME.ron) or path.
        #[arg(long, default_value = "Town01")]
        town: String,
        /// Weather id (1..14).
        #[arg(long, default_value_t = 1)]
        weather: u8,
        /// Ego spawn point.
        #[arg(long, default_value_t = 10)]
        spawn: usize,
        /// NPC vehicles and pedestrians around it.
        #[arg(long, default_value_t = 20)]
        vehicles: usize,
        /// Pedestrians.
        #[arg(long, default_value_t = 50)]
        pedestrians: usize,
        /// Seconds of traffic to simulate before the picture.
        #[arg(long, default_value_t = 5.0)]
        after: f64,
        /// All 14 weathers in one picture.
        #[arg(long)]
        contact_sheet: bool,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
    },
    /// Frames per second of camera rendering (RGB + segmentation + read-back).
    BenchRender {
        #[command(flatten)]
        traffic: TrafficArgs,
        /// Frames to time (per world).
        #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..))]
        frames: u64,
        /// Worlds rendering at once, each with its own renderer (threads).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        workers: u64,
        /// Weather preset (CARLA id).
        #[arg(long, default_value_t = 1)]
        weather: u8,
        /// Spawn point of the first world's ego (world k uses the next k-th).
        #[arg(long, default_value_t = 10)]
        spawn: usize,
    },
    /// List the weather presets (weathers/*.ron) with their parameters.
    Weathers,
    /// Collect the training set: the expert drives with noise, every frame is recorded.
    Collect {
        /// Which set: train (10 h by default) or val (1 h, other seeds).
        #[arg(long, value_enum, default_value = "train")]
        split: SplitArg,
        /// Hours of 10 Hz frames (default: 10 for train, 1 for val).
        #[arg(long)]
        hours: Option<f64>,
        /// Town.
        #[arg(long, default_value = "Town01")]
        town: String,
        /// Weather ids.
        #[arg(long, value_delimiter = ',', default_values_t = weather::TRAIN)]
        weathers: Vec<u8>,
        /// NPC vehicles per episode, MIN..MAX.
        #[arg(long, default_value = "30..60", value_parser = parse_range::<usize>)]
        vehicles: (usize, usize),
        /// Pedestrians per episode, MIN..MAX.
        #[arg(long, default_value = "50..100", value_parser = parse_range::<usize>)]
        pedestrians: (usize, usize),
        /// Episode length in seconds, MIN..MAX.
        #[arg(long, default_value = "60..300", value_parser = parse_range::<f64>)]
        episode_seconds: (f64, f64),
        /// Collection seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (default: data/<split>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads, each with a world and a renderer (default: one per core).
        #[arg(long)]
        workers: Option<usize>,
    },
    /// Check, summarise or export a collected dataset.
    Dataset {
        #[command(subcommand)]
        command: DatasetCmd,
    },
    /// Drive the rule-based expert on random routes and report how clean it drives.
    Expert {
        #[command(flatten)]
        traffic: TrafficArgs,
        /// Number of random routes.
        #[arg(long, default_value_t = 100)]
        routes: usize,
        /// Seed of the first route (route k uses seed + k).
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Town files: import from CARLA.
    Town {
        #[command(subcommand)]
        command: TownCmd,
    },
}

/// A town and how much traffic to put in it.
#[derive(clap::Args)]
struct TrafficArgs {
    /// Town name (towns/NAME.ron) or path.
    #[arg(long, default_value = "Town01")]
    town: String,
    /// NPC vehicles.
    #[arg(long, default_value_t = 100)]
    vehicles: usize,
    /// Pedestrians.
    #[arg(long, default_value_t = 250)]
    pedestrians: usize,
}

/// `sim bench-render`: each worker steps its own world and records the
/// frames, then all render their recorded frames at once, so the rate is
/// the camera's alone (RGB + segmentation + read-back) on all workers.
fn bench_render(
    traffic: &TrafficArgs,
    frames: u64,
    workers: usize,
    weather: &Weather,
    spawn: usize,
) -> Result<String> {
    use sim::render::{Looks, RenderStats};
    let start = std::sync::Barrier::new(workers);
    type WorkerResult = (String, std::time::Duration, f64, RenderStats);
    let results: Vec<Result<WorkerResult>> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..workers)
            .map(|k| {
                let start = &start;
                sc.spawn(move || -> Result<WorkerResult> {
                    let (t, mut world) = traffic.world(1 + k as u64, Some(spawn + k))?;
                    let looks = Looks::of(&world);
                    let t0 = std::time::Instant::now();
                    let mut recorded = Vec::with_capacity(frames as usize);
                    for _ in 0..frames {
                        world.step(Control {
                            throttle: 0.3,
                            ..Control::default()
                        });
                        recorded.push(world.measurements().clone());
                    }
                    let step_s = t0.elapsed().as_secs_f64() / frames as f64;
                    let mut renderer = Renderer::new()?;
                    let scene = renderer.prepare(&t)?;
                    // Warm-up: shader compilation and the sun's ground bake.
                    for m in recorded.iter().take(10) {
                        renderer.render_frame(&scene, &t, m, &looks, weather)?;
                    }
                    let before = renderer.stats();
                    start.wait();
                    let t0 = std::time::Instant::now();
                    for m in &recorded {
                        renderer.render_frame(&scene, &t, m, &looks, weather)?;
                    }
                    let wall = t0.elapsed();
                    let s = renderer.stats().since(&before);
                    Ok((renderer.adapter().to_string(), wall, step_s, s))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("render worker panicked"))
            .collect()
    });
    let results = results.into_iter().collect::<Result<Vec<_>>>()?;
    let wall = results
        .iter()
        .map(|r| r.1)
        .max()
        .unwrap_or_default()
        .as_secs_f64();
    let n: u64 = results.iter().map(|r| r.3.frames).sum();
    let sum = |f: fn(&RenderStats) -> f64| results.iter().map(|r| f(&r.3)).sum::<f64>() / n as f64;
    let ms = |f: fn(&RenderStats) -> f64| sum(f) * 1000.0;
    let step_ms = results.iter().map(|r| r.2).sum::<f64>() / workers as f64 * 1000.0;
    let mut text = String::new();
    use std::fmt::Write as _;
    writeln!(
        text,
        "{} ({} vehicles, {} pedestrians), weather {}, {workers} world{} on {}:\n  camera {:.0} frames/s in all (RGB + segmentation + read-back)\n  per frame and world: prepare {:.3} ms, execute (vertex + raster) {:.3} ms, read-back {:.3} ms; {:.0} boxes and {:.0} shadow casters drawn\n  world step (not timed above): {:.2} ms per frame",
        traffic.town,
        traffic.vehicles,
        traffic.pedestrians,
        weather.id,
        if workers > 1 { "s" } else { "" },
        results[0].0,
        n as f64 / wall,
        ms(|s| s.prepare_s),
        ms(|s| s.execute_s),
        ms(|s| s.readback_s),
        sum(|s| s.boxes as f64),
        sum(|s| s.casters as f64),
        step_ms,
    )?;
    Ok(text)
}

impl TrafficArgs {
    /// The town and a world with this traffic, the given seed and ego.
    fn world(&self, seed: u64, ego: Option<usize>) -> Result<(Arc<Town>, World)> {
        let town = Arc::new(load_town(&self.town)?);
        let scenario = Scenario {
            town: town.clone(),
            weather: 1,
            vehicles: self.vehicles,
            pedestrians: self.pedestrians,
            seed,
            ego,
        };
        Ok((town, World::new(scenario)?))
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SplitArg {
    Train,
    Val,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ExportFormat {
    /// coiltraine's episode folders of PNGs and JSON.
    Coil,
}

#[derive(Subcommand)]
enum DatasetCmd {
    /// Check every file and frame; exits non-zero on any damage.
    Verify {
        /// Dataset directory.
        dir: PathBuf,
    },
    /// Hours, frames per command and weather, intention and control histograms.
    Stats {
        /// Dataset directory.
        dir: PathBuf,
        /// Where to draw the histograms (default: DIR/stats.png).
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Write the dataset in another layout.
    Export {
        /// Target layout.
        #[arg(long, value_enum)]
        format: ExportFormat,
        /// Dataset directory.
        dir: PathBuf,
        /// Output directory.
        out: PathBuf,
    },
}

/// Parses `A..B` (inclusive) or a single value.
fn parse_range<T: std::str::FromStr + PartialOrd + Copy>(s: &str) -> Result<(T, T), String> {
    let parse = |x: &str| {
        x.trim()
            .parse::<T>()
            .map_err(|_| format!("{x:?} is not a number"))
    };
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (parse(a)?, parse(b.trim_start_matches('='))?),
        None => {
            let v = parse(s)?;
            (v, v)
        }
    };
    if a > b {
        return Err(format!("{s:?}: the minimum is above the maximum"));
    }
    Ok((a, b))
}

#[derive(Subcommand)]
enum TownCmd {
    /// Build a town file from a CARLA 0.8.4 planner graph (Town0x.txt).
    ImportCarla {
        /// The planner file.
        file: PathBuf,
        /// Output town file.
        #[arg(long)]
        out: PathBuf,
        /// Town name (default: the file's stem).
        #[arg(long)]
        name: Option<String>,
        /// CARLA traffic-light positions (`x y` per line).
        #[arg(long)]
        lights: Option<PathBuf>,
        /// Style file (RON) for the scenery.
        #[arg(long)]
        style: PathBuf,
        /// Number of spawn points.
        #[arg(long, default_value_t = 152)]
        spawn_points: usize,
        /// Seed for scenery placement and spawn numbering.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Number spawn points so this suite's `straight` pairs route with no
        /// turn and its `one_curve` pairs with one (e.g. suites/corl2017.ron).
        #[arg(long)]
        shape_suite: Option<PathBuf>,
    },
}

fn write_gif(path: &std::path::Path, frames: &[image::RgbaImage]) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = image::codecs::gif::GifEncoder::new_with_speed(&mut bytes, 20);
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)?;
        for f in frames {
            enc.encode_frame(image::Frame::from_parts(
                f.clone(),
                0,
                0,
                image::Delay::from_numer_denom_ms(100, 1),
            ))?;
        }
    }
    fsutil::write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

fn load_town(name: &str) -> Result<Town> {
    let path = assets::town_path(name);
    Ok(Town::load(&path)?)
}

fn parse_pair(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s
        .split_once(':')
        .context("a route is START:GOAL, e.g. 105:29")?;
    Ok((
        a.trim().parse().context("START is not a number")?,
        b.trim().parse().context("GOAL is not a number")?,
    ))
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let mut text = String::new();
    match Cli::parse().command {
        Cmd::Info { town, step } => {
            if step.is_nan() || step <= 0.0 {
                bail!("--step must be positive");
            }
            let t = load_town(&town)?;
            let s = t.stats(step);
            let rows: Vec<(&str, String)> = vec![
                ("T-junctions", s.t_junctions.to_string()),
                ("other junctions", s.other_junctions.to_string()),
                ("corners (90° bends)", s.corners.to_string()),
                ("roads (two-lane)", s.roads.to_string()),
                ("traffic lights", s.lights.to_string()),
                ("spawn points", s.spawn_points.to_string()),
                (
                    "road centre line",
                    format!("{:.3} km", s.centre_line_m / 1000.0),
                ),
                ("road lanes", format!("{:.3} km", s.road_lanes_m / 1000.0)),
                (
                    "junction connectors",
                    format!("{} ({:.3} km)", s.connectors, s.connectors_m / 1000.0),
                ),
                (
                    "road area (incl. junctions)",
                    format!("{:.0} m²", s.road_area_m2),
                ),
                ("junction area", format!("{:.0} m²", s.junction_area_m2)),
                ("sidewalk area", format!("{:.0} m²", s.sidewalk_area_m2)),
                (
                    "buildings / trees / poles / fences",
                    format!(
                        "{} / {} / {} / {}",
                        s.scenery[0], s.scenery[1], s.scenery[2], s.scenery[3]
                    ),
                ),
            ];
            writeln!(text, "| {} | |\n|---|---:|", t.name())?;
            for (k, v) in rows {
                writeln!(text, "| {k} | {v} |")?;
            }
        }
        Cmd::Map {
            town,
            out,
            route,
            scale,
            no_labels,
        } => {
            if !(0.0..=20.0).contains(&scale) || scale == 0.0 {
                bail!("--scale must be in (0, 20] pixels per metre");
            }
            let t = load_town(&town)?;
            let route = match route {
                Some(r) => {
                    let (a, b) = parse_pair(&r)?;
                    let rt = plan_spawns(&t, a, b)?;
                    let turns: Vec<String> =
                        rt.turns().iter().map(|c| c.name().to_string()).collect();
                    let caption = format!(
                        "{a} -> {b}: {:.0} m, timeout {:.0} s, {}",
                        rt.length(),
                        nocrash_timeout_s(rt.length()),
                        turns.join(" ")
                    );
                    Some((rt, caption))
                }
                None => None,
            };
            let img = sim::map::draw(
                &t,
                &MapOptions {
                    scale,
                    spawn_points: true,
                    spawn_labels: !no_labels,
                    route,
                },
            );
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )?;
            fsutil::write_atomic(&out, &bytes)
                .with_context(|| format!("writing {}", out.display()))?;
            writeln!(
                text,
                "wrote {} ({}×{} px)",
                out.display(),
                img.width(),
                img.height()
            )?;
        }
        Cmd::Run {
            traffic,
            seconds,
            seed,
            ego,
            gif,
            gif_every,
            gif_scale,
        } => {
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
                        route: None,
                    },
                )
            });
            let mut gif_frames = Vec::new();
            let mut monitor = Monitor::default();
            let bar = Meter::new("run", frames, "frames");
            let started = std::time::Instant::now();
            for _ in 0..frames {
                let m = world.step(Control {
                    brake: 1.0,
                    ..Control::default()
                });
                if let Some(base) = &base
                    && m.frame % every == 0
                {
                    let mut c = base.clone();
                    c.draw_world(&t, m);
                    c.caption(&format!(
                        "t = {:5.1} s  {vehicles} vehicles  {pedestrians} pedestrians  seed {seed}",
                        m.time
                    ));
                    gif_frames.push(c.to_image());
                }
                monitor.observe(&world);
                bar.inc(1);
            }
            bar.finish();
            let wall = started.elapsed().as_secs_f64();
            let r = monitor.report();
            writeln!(
                text,
                "| {} {vehicles} vehicles / {pedestrians} pedestrians, seed {seed} | |\n|---|---:|",
                t.name()
            )?;
            writeln!(
                text,
                "| simulated | {:.0} s ({:.0}× real time incl. monitoring{}) |",
                r.seconds,
                r.seconds / wall,
                if gif.is_some() { " and GIF" } else { "" }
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
            if let (Some(path), Some(last)) = (&gif, gif_frames.last()) {
                write_gif(path, &gif_frames)?;
                let png = path.with_extension("png");
                let mut bytes = Vec::new();
                last.write_to(
                    &mut std::io::Cursor::new(&mut bytes),
                    image::ImageFormat::Png,
                )?;
                fsutil::write_atomic(&png, &bytes)?;
                writeln!(
                    text,
                    "\nwrote {} ({} frames) and {}",
                    path.display(),
                    gif_frames.len(),
                    png.display()
                )?;
            }
        }
        Cmd::BenchStep {
            traffic,
            frames,
            ego,
            no_ego,
        } => {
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
        }
        Cmd::Render {
            town,
            weather,
            spawn,
            vehicles,
            pedestrians,
            after,
            contact_sheet,
            out,
        } => {
            let t = Arc::new(load_town(&town)?);
            let mut world = World::new(Scenario {
                town: t.clone(),
                weather,
                vehicles,
                pedestrians,
                seed: 1,
                ego: Some(spawn),
            })?;
            for _ in 0..(after / FRAME_DT).round() as u64 {
                world.step(Control {
                    brake: 1.0,
                    ..Control::default()
                });
            }
            let mut renderer = Renderer::new()?;
            let scene = renderer.prepare(&t)?;
            let weathers: Vec<Weather> = if contact_sheet {
                Weather::all()?
            } else {
                vec![Weather::load_id(
                    &assets::data_root().join("weathers"),
                    weather,
                )?]
            };
            let (w, h) = (200u32, 88u32);
            let cols = if contact_sheet { 2 } else { 1 };
            let rows = weathers.len().div_ceil(cols) as u32;
            let (cw, ch) = (2 * w * 2 + 8, h * 2 + 22);
            let mut sheet = image::RgbImage::from_pixel(
                cw * cols as u32,
                ch * rows,
                image::Rgb([255, 255, 255]),
            );
            for (k, wth) in weathers.iter().enumerate() {
                let img = renderer.render(&scene, &world, wth)?;
                let rgb = image::RgbImage::from_raw(w, h, img.rgb.clone()).expect("size");
                let seg = image::RgbImage::from_raw(w, h, img.seg_colors()).expect("size");
                let (x0, y0) = ((k % cols) as u32 * cw, (k / cols) as u32 * ch);
                for (i, part) in [rgb, seg].iter().enumerate() {
                    let big = image::imageops::resize(
                        part,
                        w * 2,
                        h * 2,
                        image::imageops::FilterType::Nearest,
                    );
                    image::imageops::overlay(
                        &mut sheet,
                        &big,
                        (x0 + i as u32 * (w * 2 + 4)) as i64,
                        (y0 + 20) as i64,
                    );
                }
                sim::map::label(
                    &mut sheet,
                    &format!("{} {}", wth.id, wth.name),
                    x0 + 2,
                    y0 + 4,
                );
            }
            let mut bytes = Vec::new();
            sheet.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )?;
            fsutil::write_atomic(&out, &bytes)?;
            writeln!(
                text,
                "wrote {} ({} weather{}, adapter {})",
                out.display(),
                weathers.len(),
                if weathers.len() > 1 { "s" } else { "" },
                renderer.adapter()
            )?;
        }
        Cmd::BenchRender {
            traffic,
            frames,
            workers,
            weather,
            spawn,
        } => {
            let weather = Weather::load_id(&assets::data_root().join("weathers"), weather)?;
            text.push_str(&bench_render(
                &traffic,
                frames,
                workers as usize,
                &weather,
                spawn,
            )?);
        }
        Cmd::Collect {
            split,
            hours,
            town,
            weathers,
            vehicles,
            pedestrians,
            episode_seconds,
            seed,
            out,
            workers,
        } => {
            let split = match split {
                SplitArg::Train => sim::collect::Split::Train,
                SplitArg::Val => sim::collect::Split::Val,
            };
            let mut cfg = sim::collect::CollectConfig::paper(split);
            if let Some(h) = hours {
                cfg.hours = h;
            }
            cfg.town = town;
            cfg.weathers = weathers;
            cfg.vehicles = vehicles;
            cfg.pedestrians = pedestrians;
            cfg.episode_seconds = episode_seconds;
            cfg.seed = seed;
            let out = out.unwrap_or_else(|| {
                PathBuf::from("data").join(match split {
                    sim::collect::Split::Train => "train",
                    sim::collect::Split::Val => "val",
                })
            });
            let workers = workers
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let bar = Meter::new("collect", cfg.target_frames(), "frames");
            let first = std::sync::atomic::AtomicBool::new(true);
            let report = sim::collect::collect(&cfg, &out, workers, &|pos, _| {
                bar.set_position(pos);
                bar.set_message(format!("{:.2} h", pos as f64 * FRAME_DT / 3600.0));
                if first.swap(false, std::sync::atomic::Ordering::Relaxed) {
                    bar.rebase();
                }
            })
            .with_context(|| format!("collecting into {}", out.display()))?;
            bar.finish();
            let t = report.timing;
            let busy = t.world + t.expert + t.render + t.write;
            writeln!(
                text,
                "{}: {} episodes, {} frames ({:.2} h), {:.1} KB per frame; {} episodes discarded{}",
                out.display(),
                report.episodes,
                report.frames,
                report.frames as f64 * FRAME_DT / 3600.0,
                report.bytes as f64 / report.frames.max(1) as f64 / 1000.0,
                report.discarded,
                if report.reasons.is_empty() {
                    String::new()
                } else {
                    format!(" ({:?} in this run)", report.reasons)
                }
            )?;
            if report.new_frames > 0 {
                writeln!(
                    text,
                    "this run: {} frames in {:.1} s = {:.0} frames/s with {workers} workers; time per frame: world {:.2} ms, expert {:.2} ms, camera {:.2} ms, encode + write {:.2} ms ({:.0} % camera)",
                    report.new_frames,
                    report.wall_s,
                    report.new_frames as f64 / report.wall_s,
                    1000.0 * t.world / report.new_frames as f64,
                    1000.0 * t.expert / report.new_frames as f64,
                    1000.0 * t.render / report.new_frames as f64,
                    1000.0 * t.write / report.new_frames as f64,
                    100.0 * t.render / busy.max(1e-9)
                )?;
            }
        }
        Cmd::Dataset { command } => match command {
            DatasetCmd::Verify { dir } => {
                let files = sim::dataset::episodes(&dir)
                    .with_context(|| format!("reading {}", dir.display()))?;
                let bar = Meter::new("verify", files.len() as u64, "episodes");
                let started = std::time::Instant::now();
                let r = sim::dataset::verify(&dir, &|_| bar.inc(1))?;
                bar.finish();
                let secs = started.elapsed().as_secs_f64();
                if !r.problems.is_empty() {
                    for p in &r.problems {
                        eprintln!("error: {p}");
                    }
                    bail!(
                        "{}: {} of {} episode files are damaged",
                        dir.display(),
                        r.problems.len(),
                        r.episodes
                    );
                }
                writeln!(
                    text,
                    "{}: {} episodes, {} frames ({:.2} h), all checksums and images good ({:.0} frames/s decoded)",
                    dir.display(),
                    r.episodes,
                    r.frames,
                    r.frames as f64 * FRAME_DT / 3600.0,
                    r.frames as f64 / secs
                )?;
            }
            DatasetCmd::Stats { dir, png } => {
                let s = sim::dataset::stats::gather(&dir)?;
                text.push_str(&sim::dataset::stats::report(&s));
                let png = png.unwrap_or_else(|| dir.join("stats.png"));
                let img = sim::dataset::stats::picture(&s);
                let mut bytes = Vec::new();
                img.write_to(
                    &mut std::io::Cursor::new(&mut bytes),
                    image::ImageFormat::Png,
                )?;
                fsutil::write_atomic(&png, &bytes)
                    .with_context(|| format!("writing {}", png.display()))?;
                writeln!(text, "wrote {}", png.display())?;
            }
            DatasetCmd::Export {
                format: ExportFormat::Coil,
                dir,
                out,
            } => {
                let files = sim::dataset::episodes(&dir)
                    .with_context(|| format!("reading {}", dir.display()))?;
                let bar = Meter::new("export", files.len() as u64, "episodes");
                let (eps, frames) = sim::dataset::coil::export(&dir, &out, &|_| bar.inc(1))?;
                bar.finish();
                writeln!(
                    text,
                    "wrote {eps} episodes, {frames} frames in coiltraine's layout to {}",
                    out.display()
                )?;
            }
        },
        Cmd::Expert {
            traffic,
            routes,
            seed,
        } => {
            let town = Arc::new(load_town(&traffic.town)?);
            let bar = Meter::new("expert", routes as u64, "routes");
            let out = sim::expert::eval::evaluate(
                &town,
                traffic.vehicles,
                traffic.pedestrians,
                routes,
                seed,
                &|_| bar.inc(1),
            )?;
            bar.finish();
            let ok = out.iter().filter(|o| o.success()).count();
            let km: f64 = out.iter().map(|o| o.length).sum::<f64>() / 1000.0;
            let hours: f64 = out.iter().map(|o| o.seconds).sum::<f64>() / 3600.0;
            writeln!(
                text,
                "{} with {} vehicles and {} pedestrians: {ok}/{} routes clean to the goal ({:.1} %), {km:.1} km in {:.2} simulated hours",
                town.name(),
                traffic.vehicles,
                traffic.pedestrians,
                out.len(),
                100.0 * ok as f64 / out.len().max(1) as f64,
                hours
            )?;
            let mut modes: std::collections::BTreeMap<&str, Vec<usize>> = Default::default();
            for o in &out {
                if let Some(f) = o.failure() {
                    modes.entry(f).or_default().push(o.index);
                }
            }
            for (mode, idx) in modes {
                writeln!(
                    text,
                    "  {mode}: {} (routes {})",
                    idx.len(),
                    idx.iter()
                        .map(|i| i.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )?;
            }
        }
        Cmd::Weathers => {
            writeln!(
                text,
                "| id | name | sun altitude | sun | clouds | rain | puddles | wet | visibility |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|"
            )?;
            for w in Weather::all()? {
                let mark = if weather::TRAIN.contains(&w.id) {
                    " (train)"
                } else if weather::TEST.contains(&w.id) {
                    " (test)"
                } else {
                    ""
                };
                writeln!(
                    text,
                    "| {} | {}{mark} | {:.1}° | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} m |",
                    w.id,
                    w.name,
                    w.sun_altitude_deg,
                    w.sun_intensity,
                    w.cloudiness,
                    w.rain,
                    w.puddles,
                    w.wetness,
                    w.visibility_m
                )?;
            }
        }
        Cmd::Routes { suite, town } => {
            let t = load_town(&town)?;
            let lists = PoseLists::load(&assets::suite_path(&suite))?;
            let Some(tasks) = lists.poses.get(t.name()) else {
                bail!("suite {} has no poses for {}", lists.name, t.name());
            };
            writeln!(
                text,
                "| {} {} | start | goal | length (m) | timeout (s) | turns |\n|---|---:|---:|---:|---:|---|",
                lists.name,
                t.name()
            )?;
            // Each suite's own timeout rule.
            let timeout = if lists.name.to_lowercase().starts_with("corl") {
                corl2017_timeout_s
            } else {
                nocrash_timeout_s
            };
            let mut total = 0usize;
            for (task, pairs) in tasks {
                for (i, (a, b)) in pairs.iter().enumerate() {
                    let r = plan_spawns(&t, *a, *b)
                        .with_context(|| format!("{task} pair {i} ({a}-{b})"))?;
                    let turns: Vec<&str> = r.turns().iter().map(|c| c.name()).collect();
                    writeln!(
                        text,
                        "| {task} #{i} | {a} | {b} | {:.1} | {:.1} | {} |",
                        r.length(),
                        timeout(r.length()),
                        turns.join(" ")
                    )?;
                    total += 1;
                }
            }
            writeln!(text, "\n{total} routes, all planned.")?;
        }
        Cmd::Town {
            command:
                TownCmd::ImportCarla {
                    file,
                    out,
                    name,
                    lights,
                    style,
                    spawn_points,
                    seed,
                    shape_suite,
                },
        } => {
            let graph = PlannerGraph::read(&file)?;
            let style_src = std::fs::read_to_string(&style)
                .with_context(|| format!("reading {}", style.display()))?;
            let style: Style = ron::Options::default().from_str(&style_src).map_err(|e| {
                anyhow::anyhow!("{}:{}: {}", style.display(), e.span.start.line, e.code)
            })?;
            let name = name.unwrap_or_else(|| {
                file.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            });
            let mut opts = ImportOptions::new(&name, style);
            opts.spawn_points = spawn_points;
            opts.seed = seed;
            if let Some(path) = &shape_suite {
                let lists = PoseLists::load(path)?;
                for (task, pairs) in lists.poses.get(&name).into_iter().flatten() {
                    let turns = match task.as_str() {
                        "straight" => 0,
                        "one_curve" => 1,
                        _ => continue,
                    };
                    opts.shapes
                        .extend(pairs.iter().map(|&(start, goal)| RouteShape {
                            start,
                            goal,
                            turns,
                        }));
                }
            }
            if let Some(l) = &lights {
                opts.lights = Some(sim::carla::read_lights(l)?);
            }
            let (town, report) = sim::carla::import(&graph, &opts)?;
            town.save(&out)
                .with_context(|| format!("writing {}", out.display()))?;
            writeln!(
                text,
                "wrote {}: {} junctions, {} roads, {} lanes, {} lights ({} at CARLA's positions, {} unmatched CARLA lights), {} spawn points every {:.1} m, {} of {} route shapes met",
                out.display(),
                town.junctions().len(),
                town.roads().len(),
                town.lanes().len(),
                town.lights().len(),
                report.lights_matched,
                report.lights_unused.len(),
                town.spawn_points().len(),
                report.spawn_spacing,
                report.shapes.0 - report.shapes.1,
                report.shapes.0
            )?;
        }
    }
    emit(&text)
}

/// Prints the command's output; a closed pipe (`sim routes | head`) is not an error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
