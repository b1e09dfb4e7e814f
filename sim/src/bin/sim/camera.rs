//! Commands about the ego camera and what it sees: a rendered picture
//! (`render`), the rendering rate (`bench-render`) and the weather presets
//! that light it (`weathers`). They are grouped because each goes through
//! the renderer or its weathers; the world only stands still or is replayed.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Result;
use sim::render::{Looks, RenderStats, Renderer, TownScene};
use sim::weather::{self, Weather};
use sim::world::{Control, FRAME_DT, Scenario, World};
use sim::{assets, fsutil};

use crate::common::{TrafficArgs, emit, load_town};

/// `sim render`: render the ego camera.
#[derive(clap::Args)]
pub struct RenderArgs {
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
}

/// `sim bench-render`: frames per second of camera rendering.
#[derive(clap::Args)]
pub struct BenchRenderArgs {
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
}

/// `sim render`: lets the traffic move for `--after` seconds around a
/// braking ego, then draws its camera (RGB beside segmentation, both at
/// twice the size) in one weather or, on a contact sheet, in all of them.
pub fn run_render(args: RenderArgs) -> Result<()> {
    let RenderArgs {
        town,
        weather,
        spawn,
        vehicles,
        pedestrians,
        after,
        contact_sheet,
        out,
    } = args;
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
    let cols = if contact_sheet { 2 } else { 1 };
    let sheet = draw_sheet(&mut renderer, &scene, &world, &weathers, cols)?;
    fsutil::write_png(&out, &sheet)?;
    let mut text = String::new();
    writeln!(
        text,
        "wrote {} ({} weather{}, adapter {})",
        out.display(),
        weathers.len(),
        if weathers.len() > 1 { "s" } else { "" },
        renderer.adapter()
    )?;
    emit(&text)
}

/// Renders `world`'s camera in each of `weathers` and lays the pictures out
/// `cols` to a row, each RGB beside its segmentation under a caption.
fn draw_sheet(
    renderer: &mut Renderer,
    scene: &TownScene,
    world: &World,
    weathers: &[Weather],
    cols: usize,
) -> Result<image::RgbImage> {
    let (w, h) = (200u32, 88u32);
    let rows = weathers.len().div_ceil(cols) as u32;
    let (cw, ch) = (2 * w * 2 + 8, h * 2 + 22);
    let mut sheet =
        image::RgbImage::from_pixel(cw * cols as u32, ch * rows, image::Rgb([255, 255, 255]));
    for (k, wth) in weathers.iter().enumerate() {
        let img = renderer.render(scene, world, wth)?;
        let rgb = image::RgbImage::from_raw(w, h, img.rgb.clone()).expect("size");
        let seg = image::RgbImage::from_raw(w, h, img.seg_colors()).expect("size");
        let (x0, y0) = ((k % cols) as u32 * cw, (k / cols) as u32 * ch);
        for (i, part) in [rgb, seg].iter().enumerate() {
            let big =
                image::imageops::resize(part, w * 2, h * 2, image::imageops::FilterType::Nearest);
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
    Ok(sheet)
}

/// `sim bench-render`: each worker steps its own world and records the
/// frames, then all render their recorded frames at once, so the rate is
/// the camera's alone (RGB + segmentation + read-back) on all workers.
pub fn run_bench_render(args: BenchRenderArgs) -> Result<()> {
    let BenchRenderArgs {
        traffic,
        frames,
        workers,
        weather,
        spawn,
    } = args;
    let weather = Weather::load_id(&assets::data_root().join("weathers"), weather)?;
    let workers = workers as usize;
    let start = std::sync::Barrier::new(workers);
    let results: Vec<Result<WorkerResult>> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..workers)
            .map(|k| {
                let (start, traffic, weather) = (&start, &traffic, &weather);
                sc.spawn(move || bench_render_worker(traffic, k, frames, spawn, weather, start))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("render worker panicked"))
            .collect()
    });
    let results = results.into_iter().collect::<Result<Vec<_>>>()?;
    emit(&bench_render_report(&traffic, &weather, &results)?)
}

/// One bench-render worker's adapter, render wall time, world step time
/// per frame (seconds) and render statistics.
type WorkerResult = (String, Duration, f64, RenderStats);

/// Worker `k` of `sim bench-render`: records `frames` frames of its own
/// world, warms its renderer up, waits for the others at `start`, then
/// renders the recorded frames against the clock.
fn bench_render_worker(
    traffic: &TrafficArgs,
    k: usize,
    frames: u64,
    spawn: usize,
    weather: &Weather,
    start: &std::sync::Barrier,
) -> Result<WorkerResult> {
    // Every worker reaches the barrier, also one whose set-up failed (a
    // renderer refused, say): the others would otherwise wait forever.
    let ready = Prepared::new(traffic, k, frames, spawn, weather);
    start.wait();
    let Prepared {
        town,
        looks,
        recorded,
        step_s,
        mut renderer,
        scene,
        before,
    } = ready?;
    let t0 = std::time::Instant::now();
    for m in &recorded {
        renderer.render_frame(&scene, &town, m, &looks, weather)?;
    }
    let wall = t0.elapsed();
    let s = renderer.stats().since(&before);
    Ok((renderer.adapter().to_string(), wall, step_s, s))
}

/// What a bench-render worker prepares before the clock starts.
struct Prepared {
    /// Its town.
    town: Arc<sim::Town>,
    /// The looks of its world's agents.
    looks: Looks,
    /// Its world's frames, recorded before rendering.
    recorded: Vec<sim::world::Measurements>,
    /// World step time per frame, s.
    step_s: f64,
    /// A renderer, warmed up (shaders, the sun's ground bake).
    renderer: Renderer,
    /// The town's prepared scene.
    scene: TownScene,
    /// The renderer's statistics after the warm-up.
    before: RenderStats,
}

impl Prepared {
    /// Worker `k`'s world stepped and recorded for `frames` frames, and its
    /// renderer warmed up.
    fn new(
        traffic: &TrafficArgs,
        k: usize,
        frames: u64,
        spawn: usize,
        weather: &Weather,
    ) -> Result<Self> {
        let (town, mut world) = traffic.world(1 + k as u64, Some(spawn + k))?;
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
        let scene = renderer.prepare(&town)?;
        // Warm-up: shader compilation and the sun's ground bake.
        for m in recorded.iter().take(10) {
            renderer.render_frame(&scene, &town, m, &looks, weather)?;
        }
        let before = renderer.stats();
        Ok(Self {
            town,
            looks,
            recorded,
            step_s,
            renderer,
            scene,
            before,
        })
    }
}

/// `sim bench-render`'s report: the rate over all workers (the slowest
/// one's wall time) and the per-frame costs averaged over them.
fn bench_render_report(
    traffic: &TrafficArgs,
    weather: &Weather,
    results: &[WorkerResult],
) -> Result<String> {
    let workers = results.len();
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

/// `sim weathers`: the presets as a Markdown table, the training and test
/// weathers marked.
pub fn run_weathers() -> Result<()> {
    let mut text = String::new();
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
    emit(&text)
}
