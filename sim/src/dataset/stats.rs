//! What a dataset holds: hours, frames per command and weather, and the
//! distributions of the intentions and the expert's controls, as numbers
//! and as one picture.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;
use tiny_skia::{Color, Paint, Pixmap, Rect, Transform};

use super::{EpisodeReader, FileError, episodes, format::decode_scalars};
use crate::map::text;
use crate::route::Command;
use crate::world::FRAME_DT;

/// Bins of the [0, 1] histograms.
pub const BINS: usize = 10;

/// A dataset's statistics.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    /// Episode files.
    pub episodes: usize,
    /// Frames.
    pub frames: usize,
    /// Frames per CARLA command code.
    pub commands: BTreeMap<u8, usize>,
    /// Frames per weather id.
    pub weathers: BTreeMap<u8, usize>,
    /// Per intention `[traffic light, vehicle, pedestrian]`: frames in each
    /// tenth of [0, 1), then frames at exactly 1 (no reason to stop).
    pub intentions: [[usize; BINS + 1]; 3],
    /// Expert steering in twenty bins over [−1, 1].
    pub steer: [usize; 20],
    /// Expert throttle in tenths.
    pub throttle: [usize; BINS],
    /// Expert brake in tenths.
    pub brake: [usize; BINS],
    /// Frames whose applied control differs from the expert's (noise).
    pub noisy: usize,
    /// Sum of speeds, m/s (mean = speed_sum / frames).
    pub speed_sum: f64,
}

impl Stats {
    /// Hours of driving.
    pub fn hours(&self) -> f64 {
        self.frames as f64 * FRAME_DT / 3600.0
    }

    fn add(&mut self, o: &Stats) {
        self.episodes += o.episodes;
        self.frames += o.frames;
        for (k, v) in &o.commands {
            *self.commands.entry(*k).or_default() += v;
        }
        for (k, v) in &o.weathers {
            *self.weathers.entry(*k).or_default() += v;
        }
        for (a, b) in self.intentions.iter_mut().zip(&o.intentions) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
        self.steer
            .iter_mut()
            .zip(&o.steer)
            .for_each(|(x, y)| *x += y);
        self.throttle
            .iter_mut()
            .zip(&o.throttle)
            .for_each(|(x, y)| *x += y);
        self.brake
            .iter_mut()
            .zip(&o.brake)
            .for_each(|(x, y)| *x += y);
        self.noisy += o.noisy;
        self.speed_sum += o.speed_sum;
    }
}

fn tenth(x: f64) -> usize {
    ((x.clamp(0.0, 1.0) * BINS as f64) as usize).min(BINS - 1)
}

/// Reads the scalars of every frame in `dir`.
pub fn gather(dir: &Path) -> Result<Stats, FileError> {
    let files = episodes(dir).map_err(super::file::io(dir))?;
    let parts: Vec<Result<Stats, FileError>> = files
        .par_iter()
        .map(|(_, path)| {
            let mut r = EpisodeReader::open(path)?;
            let mut s = Stats {
                episodes: 1,
                ..Stats::default()
            };
            for i in 0..r.len() {
                let f = decode_scalars(r.payload(i)?).map_err(|source| FileError::Frame {
                    path: path.clone(),
                    index: i,
                    offset: r.offset(i),
                    source,
                })?;
                s.frames += 1;
                *s.commands.entry(f.command.code()).or_default() += 1;
                *s.weathers.entry(r.meta.weather).or_default() += 1;
                for (k, v) in f.intentions.to_array().into_iter().enumerate() {
                    let bin = if v >= 1.0 { BINS } else { tenth(v) };
                    s.intentions[k][bin] += 1;
                }
                s.steer[(((f.expert.steer.clamp(-1.0, 1.0) + 1.0) * 10.0) as usize).min(19)] += 1;
                s.throttle[tenth(f.expert.throttle)] += 1;
                s.brake[tenth(f.expert.brake)] += 1;
                if f.applied != f.expert {
                    s.noisy += 1;
                }
                s.speed_sum += f.speed;
            }
            Ok(s)
        })
        .collect();
    let mut total = Stats::default();
    for p in parts {
        total.add(&p?);
    }
    Ok(total)
}

/// The statistics as a text report.
pub fn report(s: &Stats) -> String {
    let mut out = format!(
        "{} episodes, {} frames, {:.2} hours, mean speed {:.1} km/h, {:.1} % of frames with noise\n",
        s.episodes,
        s.frames,
        s.hours(),
        3.6 * s.speed_sum / s.frames.max(1) as f64,
        100.0 * s.noisy as f64 / s.frames.max(1) as f64
    );
    let pct = |n: usize| 100.0 * n as f64 / s.frames.max(1) as f64;
    out += "commands:";
    for (code, n) in &s.commands {
        let name = Command::from_code(*code).map_or("?", |c| c.name());
        out += &format!(" {name} ({code}) {n} ({:.1} %);", pct(*n));
    }
    out += "\nweathers:";
    for (w, n) in &s.weathers {
        out += &format!(" {w}: {n} ({:.1} %);", pct(*n));
    }
    for (k, name) in ["traffic light", "vehicle", "pedestrian"]
        .iter()
        .enumerate()
    {
        let h = &s.intentions[k];
        out += &format!(
            "\n{name} intention: {:.1} % of frames below 1, {:.1} % at 0–0.1",
            100.0 - pct(h[BINS]),
            pct(h[0])
        );
    }
    out.push('\n');
    out
}

fn panel(pm: &mut Pixmap, x0: f32, y0: f32, title: &str, bars: &[(String, usize)], color: Color) {
    let (w, h) = (300.0f32, 170.0f32);
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(245, 245, 245, 255));
    if let Some(r) = Rect::from_xywh(x0, y0, w, h) {
        pm.fill_rect(r, &paint, Transform::identity(), None);
    }
    text::draw(pm, title, x0 + 6.0, y0 + 6.0, 1.0, Color::BLACK, false);
    let max = bars.iter().map(|b| b.1).max().unwrap_or(1).max(1) as f32;
    let n = bars.len().max(1) as f32;
    let bw = (w - 20.0) / n;
    paint.set_color(color);
    for (i, (label, v)) in bars.iter().enumerate() {
        let bh = (h - 50.0) * *v as f32 / max;
        let x = x0 + 10.0 + i as f32 * bw;
        if let Some(r) = Rect::from_xywh(
            x + 1.0,
            y0 + h - 22.0 - bh,
            (bw - 2.0).max(1.0),
            bh.max(0.5),
        ) {
            pm.fill_rect(r, &paint, Transform::identity(), None);
        }
        if !label.is_empty() {
            text::draw(
                pm,
                label,
                x,
                y0 + h - 16.0,
                1.0,
                Color::from_rgba8(60, 60, 60, 255),
                false,
            );
        }
    }
}

/// The statistics as a picture: one bar chart per distribution.
pub fn picture(s: &Stats) -> image::RgbaImage {
    let mut pm = Pixmap::new(940, 560).expect("fixed size");
    pm.fill(Color::WHITE);
    let blue = Color::from_rgba8(60, 100, 180, 255);
    let orange = Color::from_rgba8(220, 120, 40, 255);
    let green = Color::from_rgba8(60, 150, 80, 255);
    let commands: Vec<(String, usize)> = s
        .commands
        .iter()
        .map(|(c, n)| {
            (
                Command::from_code(*c).map_or("?".into(), |c| c.name().chars().take(6).collect()),
                *n,
            )
        })
        .collect();
    panel(
        &mut pm,
        10.0,
        10.0,
        &format!("commands ({:.2} h)", s.hours()),
        &commands,
        blue,
    );
    let weathers: Vec<(String, usize)> = s
        .weathers
        .iter()
        .map(|(w, n)| (w.to_string(), *n))
        .collect();
    panel(&mut pm, 320.0, 10.0, "frames per weather", &weathers, blue);
    let tenths = |h: &[usize]| -> Vec<(String, usize)> {
        h.iter()
            .enumerate()
            .map(|(i, n)| {
                (
                    if i % 5 == 0 {
                        format!("{:.1}", i as f64 / BINS as f64)
                    } else if i == BINS {
                        "1".into()
                    } else {
                        String::new()
                    },
                    *n,
                )
            })
            .collect()
    };
    for (k, name) in ["traffic light", "vehicle", "pedestrian"]
        .iter()
        .enumerate()
    {
        // The bar at 1 (no reason to stop) dwarfs the rest: leave it out and say how tall it is.
        let below = s.frames - s.intentions[k][BINS];
        panel(
            &mut pm,
            10.0 + 310.0 * k as f32,
            190.0,
            &format!(
                "{name} <1: {:.1}%",
                100.0 * below as f64 / s.frames.max(1) as f64
            ),
            &tenths(&s.intentions[k][..BINS]),
            orange,
        );
    }
    let steer: Vec<(String, usize)> = s
        .steer
        .iter()
        .enumerate()
        .map(|(i, n)| {
            (
                match i {
                    0 => "-1".into(),
                    10 => "0".into(),
                    19 => "1".into(),
                    _ => String::new(),
                },
                *n,
            )
        })
        .collect();
    panel(&mut pm, 10.0, 370.0, "expert steer", &steer, green);
    panel(
        &mut pm,
        320.0,
        370.0,
        "expert throttle",
        &tenths(&s.throttle),
        green,
    );
    panel(
        &mut pm,
        630.0,
        370.0,
        "expert brake",
        &tenths(&s.brake),
        green,
    );
    let data = pm.data().to_vec();
    image::RgbaImage::from_raw(pm.width(), pm.height(), data).expect("pixmap is RGBA")
}
