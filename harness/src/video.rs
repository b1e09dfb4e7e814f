//! Episode videos: a bird's-eye GIF (the whole town with the route,
//! traffic and lights, beside an ego-centred window that turns with the car
//! and shows the route ahead, the command and the speed) and a camera GIF
//! (RGB beside the segmentation) of an episode's last 30 s, the ending
//! written on the last frame. Made by replaying the episode — runs
//! are deterministic, so the replay is the episode — and only for the
//! episodes asked for (`--videos failures` by default).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::RgbaImage;
use sim::Town;
use sim::driver::Driver;
use sim::map::{Canvas, MapOptions};
use sim::render::{CameraImage, Renderer, TownScene};
use sim::weather::Weather;
use tiny_skia::Pixmap;

use crate::episode::{Camera, RunError, Running};
use crate::judge::End;
use crate::record::EpisodeRecord;
use crate::record::EpisodeSpec;
use crate::suite::Suite;
use crate::tape::Tape;

/// Which episodes get videos.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Videos {
    /// None.
    None,
    /// Failed episodes.
    Failures,
    /// Every episode.
    All,
}

impl Videos {
    /// Whether `r` gets a video.
    pub fn wants(self, r: &EpisodeRecord) -> bool {
        match self {
            Videos::None => false,
            Videos::Failures => !r.success,
            Videos::All => true,
        }
    }
}

fn ending(r: &EpisodeRecord) -> String {
    let what = match r.end {
        End::Success => "ARRIVED".to_string(),
        End::Timeout => format!(
            "TIMEOUT after {:.0} s, {:.0} m from the goal",
            r.time_s, r.final_distance_m
        ),
        End::Collision(c) => {
            format!("COLLISION with {c:?} at t = {:.1} s", r.time_s).to_uppercase()
        }
    };
    let c = &r.counts;
    format!(
        "{what}   red lights {}  opposite lane {}  off road {}",
        c.red_lights, c.otherlane, c.offroad
    )
}

fn camera_frame(cam: &CameraImage) -> RgbaImage {
    let (w, h) = (cam.width, cam.height);
    let seg = cam.seg_colors();
    let mut img = RgbaImage::new(2 * w, h);
    for y in 0..h {
        for x in 0..w {
            let i = ((y * w + x) * 3) as usize;
            img.put_pixel(
                x,
                y,
                image::Rgba([cam.rgb[i], cam.rgb[i + 1], cam.rgb[i + 2], 255]),
            );
            img.put_pixel(w + x, y, image::Rgba([seg[i], seg[i + 1], seg[i + 2], 255]));
        }
    }
    image::imageops::resize(&img, 4 * w, 2 * h, image::imageops::FilterType::Nearest)
}

/// Detail of the ego-centred window's map, px per m.
const EGO_PX_PER_M: f64 = 4.0;
/// The window: this many pixels square …
const EGO_PX: u32 = 280;
/// … covering this many metres across.
const EGO_M: f64 = 70.0;

/// The ego-centred window of frame `m`, captioned with `lines`.
fn ego_window(
    near: &Canvas,
    town: &Town,
    m: &sim::world::Measurements,
    lines: &[String],
) -> Pixmap {
    let (pos, yaw) = m
        .ego
        .as_ref()
        .map_or((glam::DVec2::ZERO, 0.0), |e| (e.pos, e.yaw));
    let mut c = near.around(pos, sim::map::ego::reach(EGO_M));
    c.draw_world(town, m);
    let mut pm = c.ego_view(pos, yaw, EGO_PX, EGO_M);
    sim::map::ego::caption(&mut pm, lines);
    pm
}

/// `map` with the window `ego` to its right, top-aligned on white.
fn beside(map: RgbaImage, ego: &Pixmap) -> RgbaImage {
    let (w, h) = (
        map.width() + 8 + ego.width(),
        map.height().max(ego.height()),
    );
    let mut out = RgbaImage::from_pixel(w, h, image::Rgba([255, 255, 255, 255]));
    image::imageops::replace(&mut out, &map, 0, 0);
    let win = sim::map::image_of(ego);
    image::imageops::replace(&mut out, &win, i64::from(map.width() + 8), 0);
    out
}

/// File stem of an episode's videos.
pub fn stem(r: &EpisodeRecord) -> String {
    let clean = |s: &str| {
        s.chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect::<String>()
    };
    format!(
        "{}_{}_w{:02}_p{:02}_r{}",
        clean(&r.spec.key.condition),
        clean(&r.spec.key.task),
        r.spec.key.weather,
        r.spec.key.pose,
        r.spec.key.rep
    )
}

impl Tape {
    /// Draws and writes `<stem>_map.gif` and `<stem>_camera.gif` into
    /// `dir`; `ep` is the episode as it ended.
    pub fn write(
        self,
        rec: &EpisodeRecord,
        ep: &sim::episode::Episode,
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let town = ep.world().scenario().town.clone();
        let map_opts = |scale| MapOptions {
            scale,
            spawn_points: false,
            spawn_labels: false,
            legend_lines: 0,
            route: Some((
                ep.route().clone(),
                format!("{} → {}", rec.spec.start, rec.spec.goal),
            )),
        };
        let base = Canvas::new(&town, &map_opts(1.0));
        let near = Canvas::new(&town, &map_opts(EGO_PX_PER_M));
        let mut maps: Vec<RgbaImage> = self
            .frames
            .iter()
            .map(|(m, command)| {
                let mut c = base.clone();
                c.draw_world(&town, m);
                let speed = m.ego.map_or(0.0, |e| e.speed * 3.6);
                c.caption(&format!(
                    "t = {:5.1} s  {}  {speed:.0} km/h",
                    m.time,
                    command.name(),
                ));
                let lines = [command.name().to_string(), format!("{speed:.0} km/h")];
                beside(c.to_image(), &ego_window(&near, &town, m, &lines))
            })
            .collect();
        // The ending, on a last frame of its own.
        let m = ep.world().measurements();
        let mut c = base;
        c.draw_world(&town, m);
        c.caption(&ending(rec));
        let lines = [format!("{:?}", rec.end).to_uppercase()];
        maps.push(beside(c.to_image(), &ego_window(&near, &town, m, &lines)));
        let cams: Vec<RgbaImage> = self.cams.iter().map(camera_frame).collect();
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::Setup(format!("{}: {e}", dir.display())))?;
        let s = stem(rec);
        let mut out = Vec::new();
        for (name, frames) in [("map", maps), ("camera", cams)] {
            if frames.is_empty() {
                continue;
            }
            let p = dir.join(format!("{s}_{name}.gif"));
            // Half a second per frame; the ending holds for 3 s.
            sim::fsutil::write_gif(&p, &frames, 500, 3000)
                .map_err(|e| RunError::Setup(format!("{}: {e}", p.display())))?;
            out.push(p);
        }
        Ok(out)
    }
}

/// Replays `spec` with `driver` and writes `<stem>_map.gif` and
/// `<stem>_camera.gif` into `dir`.
#[allow(clippy::too_many_arguments)]
pub fn record(
    spec: &EpisodeSpec,
    suite: &Suite,
    town: Arc<Town>,
    weather: &Weather,
    driver: &mut dyn Driver,
    renderer: &mut Renderer,
    scene: &TownScene,
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let mut run = Running::start(spec, suite, town)?;
    let mut tape = Tape::default();
    let camera = Camera { renderer, scene };
    // A replay is not counted by any meter: its run was, already.
    let end = run.drive(weather, driver, Some(camera), Some(&mut tape), &|_| {})?;
    tape.write(&run.record(end), run.ep(), dir)
}
