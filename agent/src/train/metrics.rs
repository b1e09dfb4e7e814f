//! Training metrics: one JSON object per line (`metrics.jsonl`), and the
//! loss curves drawn from them (`loss.png`).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sim::map::text;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::Error;

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Record {
    /// Mean training losses over the last logging interval.
    Train {
        /// Step at the end of the interval.
        step: u64,
        /// Total loss.
        loss: f64,
        /// Control part.
        control: f64,
        /// Speed part.
        speed: f64,
        /// Mimic part.
        mimic: f64,
        /// Learning rate.
        lr: f64,
        /// Training steps per second over the interval.
        steps_per_s: f64,
    },
    /// A validation round.
    Val {
        /// Step.
        step: u64,
        /// The validation score, as the original computes it: mean
        /// unweighted control L1 (plus, for the mimic network, 0.067 ·
        /// the mean equal-weighted mimic term).
        loss: f64,
        /// Its control part.
        control: f64,
        /// The control L1 per command branch (follow, left, right,
        /// straight; `null` for a branch without frames).
        #[serde(default)]
        per_command: Vec<Option<f64>>,
    },
}

impl Record {
    /// The step of the record.
    pub fn step(&self) -> u64 {
        match self {
            Record::Train { step, .. } | Record::Val { step, .. } => *step,
        }
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    }
}

/// Reads `metrics.jsonl` (missing file: none); a line that does not parse,
/// such as one cut by a kill, ends the list.
pub fn read(path: &Path) -> Result<Vec<Record>, Error> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(path)(e)),
    };
    Ok(text
        .lines()
        .map_while(|l| serde_json::from_str(l).ok())
        .collect())
}

/// Keeps only the records up to `step` (a resumed run rewrites what came
/// after its checkpoint).
pub fn truncate(path: &Path, step: u64) -> Result<(), Error> {
    let kept: Vec<Record> = read(path)?
        .into_iter()
        .filter(|r| r.step() <= step)
        .collect();
    let mut bytes = Vec::new();
    for r in &kept {
        serde_json::to_writer(&mut bytes, r).expect("records serialise");
        bytes.push(b'\n');
    }
    sim::fsutil::write_atomic(path, &bytes).map_err(io(path))
}

/// Appends one record.
pub fn append(path: &Path, r: &Record) -> Result<(), Error> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io(path))?;
    let mut line = serde_json::to_vec(r).expect("records serialise");
    line.push(b'\n');
    f.write_all(&line).map_err(io(path))
}

/// The plot area's edges in pixels, as (left, right, top, bottom): every
/// drawing helper places itself by them.
type Area = (f32, f32, f32, f32);

/// Draws training and validation loss against step, log-scaled.
pub fn plot(records: &[Record], title: &str) -> image::RgbaImage {
    let (w, h) = (900u32, 480u32);
    let mut pm = Pixmap::new(w, h).expect("fixed size");
    pm.fill(Color::WHITE);
    let (l, r, t, b) = (70.0f32, 880.0f32, 40.0f32, 440.0f32);
    let black = Color::from_rgba8(30, 30, 30, 255);
    text::draw(&mut pm, title, l, 10.0, 2.0, black, false);
    let [train, control, mimic, val] = loss_series(records);
    let all: Vec<&(f64, f64)> = train.iter().chain(&val).chain(&mimic).collect();
    let mut paint = Paint::default();
    draw_frame(&mut pm, &mut paint, black, (l, r, t, b));
    if all.is_empty() {
        text::draw(
            &mut pm,
            "no records yet",
            l + 20.0,
            t + 20.0,
            2.0,
            black,
            false,
        );
        return image::RgbaImage::from_raw(w, h, pm.take()).expect("sizes match");
    }
    let (x_max, lo, hi) = scale(&all);
    let px = |s: f64| l + (s / x_max) as f32 * (r - l);
    let py = |v: f64| b - ((v.log10() - lo) / (hi - lo)) as f32 * (b - t);
    draw_labels(&mut pm, black, (l, r, t, b), x_max, (lo, hi), &py);
    let curves: [Curve; 4] = [
        (train.as_slice(), [60, 100, 180], "train"),
        (control.as_slice(), [150, 170, 210], "control"),
        (mimic.as_slice(), [60, 150, 80], "mimic"),
        (val.as_slice(), [220, 120, 40], "validation"),
    ]
    .map(|(pts, [r, g, b], name)| (pts, Color::from_rgba8(r, g, b, 255), name));
    draw_curves(&mut pm, &mut paint, curves, (l, r, t, b), &px, &py);
    image::RgbaImage::from_raw(w, h, pm.take()).expect("sizes match")
}

/// Draws the plot of `records` and writes it to `path` as a PNG, through
/// the temporary file and rename of [`sim::fsutil::write_png`]: a run
/// killed mid-write must not leave a half-written picture.
pub fn save_plot(path: &Path, records: &[Record], title: &str) -> Result<(), Error> {
    sim::fsutil::write_png(path, &plot(records, title)).map_err(|e| Error::Plot {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The total, control and mimic training losses and the validation loss,
/// in that order, as (step, value) points: only positive values, as the
/// y axis is logarithmic.
fn loss_series(records: &[Record]) -> [Vec<(f64, f64)>; 4] {
    let series = |f: &dyn Fn(&Record) -> Option<f64>| -> Vec<(f64, f64)> {
        records
            .iter()
            .filter_map(|r| f(r).filter(|v| *v > 0.0).map(|v| (r.step() as f64, v)))
            .collect()
    };
    let train = series(&|r| match r {
        Record::Train { loss, .. } => Some(*loss),
        _ => None,
    });
    let control = series(&|r| match r {
        Record::Train { control, .. } => Some(*control),
        _ => None,
    });
    let mimic = series(&|r| match r {
        Record::Train { mimic, .. } => Some(*mimic),
        _ => None,
    });
    let val = series(&|r| match r {
        Record::Val { loss, .. } => Some(*loss),
        _ => None,
    });
    [train, control, mimic, val]
}

/// Outlines the plot area in `black`, leaving `paint` black: drawn before
/// anything else, even for a plot without records.
fn draw_frame(pm: &mut Pixmap, paint: &mut Paint, black: Color, area: Area) {
    let (l, r, t, b) = area;
    let mut frame = PathBuilder::new();
    frame.push_rect(Rect::from_ltrb(l, t, r, b).expect("valid"));
    paint.set_color(black);
    let thin = Stroke {
        width: 1.0,
        ..Default::default()
    };
    pm.stroke_path(
        &frame.finish().expect("rect"),
        paint,
        &thin,
        Transform::identity(),
        None,
    );
}

/// The axes' extent: the last step (at least 1), and the whole decades
/// that span the values (at least one decade), as (x_max, lo, hi).
fn scale(all: &[&(f64, f64)]) -> (f64, f64, f64) {
    let x_max = all.iter().map(|p| p.0).fold(1.0, f64::max);
    let lo = all
        .iter()
        .map(|p| p.1.log10())
        .fold(f64::INFINITY, f64::min)
        .floor();
    let hi = all
        .iter()
        .map(|p| p.1.log10())
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .max(lo + 1.0);
    (x_max, lo, hi)
}

/// Labels each decade from `lo` to `hi` on the y axis at `py`, and the
/// last step `x_max` under the x axis's end.
fn draw_labels(
    pm: &mut Pixmap,
    black: Color,
    area: Area,
    x_max: f64,
    (lo, hi): (f64, f64),
    py: &dyn Fn(f64) -> f32,
) {
    let (_, r, _, b) = area;
    let mut e = lo;
    while e <= hi {
        text::draw(
            pm,
            &format!("1e{e}"),
            8.0,
            py(10f64.powf(e)) - 6.0,
            1.5,
            black,
            false,
        );
        e += 1.0;
    }
    text::draw(
        pm,
        &format!("step {x_max:.0}"),
        r - 120.0,
        b + 12.0,
        1.5,
        black,
        false,
    );
}

/// One curve of the plot: its (step, value) points, colour and name.
type Curve<'a> = (&'a [(f64, f64)], Color, &'a str);

/// Strokes each non-empty curve at (`px`, `py`) in its colour (a single
/// point as a short dash, so that it shows), and names it in a key along
/// the top of the plot area.
fn draw_curves(
    pm: &mut Pixmap,
    paint: &mut Paint,
    curves: [Curve; 4],
    area: Area,
    px: &dyn Fn(f64) -> f32,
    py: &dyn Fn(f64) -> f32,
) {
    let (l, _, t, _) = area;
    let mut key_x = l + 10.0;
    for (pts, color, name) in curves {
        if pts.is_empty() {
            continue;
        }
        let mut pb = PathBuilder::new();
        for (k, (s, v)) in pts.iter().enumerate() {
            if k == 0 {
                pb.move_to(px(*s), py(*v));
            } else {
                pb.line_to(px(*s), py(*v));
            }
        }
        if pts.len() == 1 {
            pb.line_to(px(pts[0].0) + 2.0, py(pts[0].1));
        }
        paint.set_color(color);
        let stroke = Stroke {
            width: 2.0,
            ..Default::default()
        };
        if let Some(path) = pb.finish() {
            pm.stroke_path(&path, paint, &stroke, Transform::identity(), None);
        }
        text::draw(pm, name, key_x, t + 8.0, 1.5, color, false);
        key_x += text::width(name, 1.5) + 20.0;
    }
}
