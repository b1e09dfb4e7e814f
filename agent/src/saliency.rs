//! Where a network looks: Grad-CAM over its input image.
//!
//! A control error tells that a network decided wrongly, not what it
//! decided from. Grad-CAM (Selvaraju et al., 2017) answers the second
//! question per frame: the feature maps `A` of one backbone layer, weighted
//! per channel by the mean gradient of one control output over that
//! channel, summed and rectified — `relu(Σ_c mean(∂y/∂A_c) · A_c)` — and
//! scaled up to the image. The paper's supplementary figure shows such maps
//! for SAM and the multi-task network in the new town; here any trained
//! network can be shown, on frames picked by the probe's situations (for
//! instance every frame in which the light has just turned green, where
//! SAM fails), beside the camera image and its segmentation.

use image::RgbaImage;
use sim::map::text;
use sim::render::CameraImage;
use tch::{Device, Kind, Tensor};
use tiny_skia::{Color, Pixmap};

use crate::Error;
use crate::data::loader::read_batch;
use crate::data::{Dataset, Needs};
use crate::model::Model;
use crate::probe::Situation;

/// Which control output the map explains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Steering.
    Steer,
    /// Throttle: what makes the car go.
    Throttle,
    /// Brake: what makes it stop.
    Brake,
}

impl Target {
    /// Its column in a branch's (steer, throttle, brake).
    fn column(self) -> i64 {
        self as i64
    }
}

/// One network's map over one frame, for one of its backbones.
#[derive(Debug, Clone)]
pub struct Map {
    /// The network's name.
    pub net: String,
    /// The backbone ("seg" for the squeeze network; "perception" and
    /// "intentions" for the mimic architecture).
    pub branch: &'static str,
    /// H × W values in [0, 1], row-major.
    pub values: Vec<f32>,
    /// The network's (steer, throttle, brake) on this frame, from the
    /// frame's command branch, before post-processing.
    pub control: [f32; 3],
}

/// One frame and every map over it.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Its index in the dataset.
    pub index: usize,
    /// Its situation (the probe's sorting).
    pub situation: Situation,
    /// The branch its command selects (−1: REACH_GOAL, read as follow).
    pub branch: i64,
    /// Speed, m/s.
    pub speed: f32,
    /// The expert's (steer, throttle, brake).
    pub expert: [f32; 3],
    /// The camera image and its segmentation.
    pub camera: CameraImage,
    /// The maps, network by network, backbone by backbone.
    pub maps: Vec<Map>,
}

/// Grad-CAM of `output` (N) with respect to each of `features` (each
/// (N, C, h, w), part of the graph that computed `output`): (N, h, w) maps,
/// each row scaled so that its largest value is 1 (a map that is zero
/// everywhere stays zero). An error when `output` does not depend on them
/// through the graph.
pub fn grad_cams(features: &[Tensor], output: &Tensor) -> Result<Vec<Tensor>, tch::TchError> {
    let grads = Tensor::f_run_backward(&[output.sum(Kind::Float)], features, false, false)?;
    Ok(features
        .iter()
        .zip(grads)
        .map(|(a, g)| {
            let weights = g.mean_dim([2, 3].as_slice(), true, Kind::Float);
            let cam = (a.detach().to_kind(Kind::Float) * weights)
                .sum_dim_intlist([1].as_slice(), false, Kind::Float)
                .relu();
            let peak = cam.amax([1, 2].as_slice(), true).clamp_min(1e-12);
            cam / peak
        })
        .collect())
}

/// Frames of `situations` to show: `n` of those in situation `want` (all
/// frames when `None`), evenly spread over them in dataset order.
pub fn pick(situations: &[Situation], want: Option<Situation>, n: usize) -> Vec<usize> {
    let matching: Vec<usize> = (0..situations.len())
        .filter(|&i| want.is_none_or(|w| situations[i] == w))
        .collect();
    if matching.len() <= n {
        return matching;
    }
    (0..n)
        .map(|k| matching[(2 * k + 1) * matching.len() / (2 * n)])
        .collect()
}

/// The maps of every network in `nets` over the frames `frames` of `ds`
/// (their situations in `situations`), for the control `target` of each
/// frame's command branch, at the output of backbone layer `layer` (1–4;
/// 4 is the usual Grad-CAM layer, 3 gives twice the resolution). Frames go
/// through the networks in chunks of [`CHUNK`], which bounds the memory
/// the backward passes hold.
pub fn saliency(
    nets: &[(&str, &Model)],
    ds: &Dataset,
    frames: &[usize],
    situations: &[Situation],
    target: Target,
    layer: usize,
) -> Result<Vec<Frame>, Error> {
    let mut readers = ds.readers()?;
    let mut out = Vec::with_capacity(frames.len());
    for chunk in frames.chunks(CHUNK) {
        let ask = Ask {
            situations,
            target,
            layer,
        };
        out.extend(chunk_maps(nets, ds, &mut readers, chunk, &ask)?);
    }
    Ok(out)
}

/// Frames per pass in [`saliency`].
const CHUNK: usize = 32;

/// What every chunk of [`saliency`] is asked.
struct Ask<'a> {
    situations: &'a [Situation],
    target: Target,
    layer: usize,
}

/// [`saliency`] over one chunk of frames.
fn chunk_maps(
    nets: &[(&str, &Model)],
    ds: &Dataset,
    readers: &mut [sim::dataset::EpisodeReader],
    frames: &[usize],
    ask: &Ask,
) -> Result<Vec<Frame>, Error> {
    let (situations, target, layer) = (ask.situations, ask.target, ask.layer);
    let needs = Needs {
        seg: true,
        rgb: true,
    };
    let b = read_batch(ds, readers, frames, needs)?;
    let (h, w) = b.shape;
    let mut out: Vec<Frame> = (0..b.n)
        .map(|k| Frame {
            index: frames[k],
            situation: situations[frames[k]],
            branch: b.branch[k],
            speed: b.speed[k],
            expert: [0, 1, 2].map(|c| b.controls[k * 3 + c]),
            camera: CameraImage {
                width: w as u32,
                height: h as u32,
                rgb: b.rgb[k * (h * w * 3) as usize..][..(h * w * 3) as usize].to_vec(),
                seg: b.seg[k * (h * w) as usize..][..(h * w) as usize].to_vec(),
            },
            maps: Vec::new(),
        })
        .collect();
    for &(name, model) in nets {
        let device = model.vs.device();
        let (input, _) = b.to_device(device);
        let (output, features) = model.net.forward_capture(&input, layer);
        let n = b.n as i64;
        let column =
            Tensor::from_slice(&b.branch).clamp_min(0).to_device(device) * 3 + target.column();
        let y = output
            .branches
            .view([n, 12])
            .gather(1, &column.unsqueeze(1), false)
            .squeeze_dim(1);
        let controls = output.controls(&b.branch);
        let branches: Vec<&'static str> = features.iter().map(|(name, _)| *name).collect();
        let tensors: Vec<Tensor> = features.into_iter().map(|(_, t)| t).collect();
        let cams = grad_cams(&tensors, &y)?;
        for (branch, cam) in branches.iter().zip(cams) {
            let up = cam
                .unsqueeze(1)
                .upsample_bilinear2d([h, w], false, None, None)
                .clamp(0.0, 1.0)
                .to_device(Device::Cpu)
                .contiguous();
            let values = Vec::<f32>::try_from(up.view([-1])).expect("floats");
            for (k, frame) in out.iter_mut().enumerate() {
                frame.maps.push(Map {
                    net: name.to_string(),
                    branch,
                    values: values[k * (h * w) as usize..][..(h * w) as usize].to_vec(),
                    control: controls[k].map(|x| x as f32),
                });
            }
        }
    }
    Ok(out)
}

/// Segmentation classes, in label order (`sim::render::class`).
pub const CLASSES: [&str; 6] = [
    "other",
    "pedestrian",
    "road line / sidewalk",
    "road",
    "vehicle",
    "traffic sign / light",
];

/// Where the maps' weight lies, by segmentation class: for each network
/// backbone (in the frames' map order), the share of its map's total on
/// pixels of each class, averaged over the frames whose map is not zero —
/// and, last, the share of the image each class covers, averaged over all
/// frames (a map that ignored the classes would match that row).
pub fn class_shares(frames: &[Frame]) -> Vec<(String, [f64; 6])> {
    let Some(first) = frames.first() else {
        return Vec::new();
    };
    let mut rows: Vec<(String, [f64; 6], usize)> = first
        .maps
        .iter()
        .map(|m| (format!("{} {}", m.net, m.branch), [0.0; 6], 0))
        .collect();
    let mut image = [0.0; 6];
    for f in frames {
        let seg = &f.camera.seg;
        for (c, v) in image.iter_mut().enumerate() {
            *v += seg.iter().filter(|&&x| x as usize == c).count() as f64 / seg.len() as f64;
        }
        for (row, map) in rows.iter_mut().zip(&f.maps) {
            let mut by = [0.0f64; 6];
            for (&c, &v) in seg.iter().zip(&map.values) {
                by[(c as usize).min(5)] += v as f64;
            }
            let total: f64 = by.iter().sum();
            if total > 0.0 {
                for (acc, b) in row.1.iter_mut().zip(by) {
                    *acc += b / total;
                }
                row.2 += 1;
            }
        }
    }
    let mut out: Vec<(String, [f64; 6])> = rows
        .into_iter()
        .map(|(name, sum, n)| (name, sum.map(|v| v / n.max(1) as f64)))
        .collect();
    out.push((
        "(share of the image)".into(),
        image.map(|v| v / frames.len() as f64),
    ));
    out
}

/// [`class_shares`] as a Markdown table, in per cent.
pub fn shares_markdown(rows: &[(String, [f64; 6])]) -> String {
    let mut s = format!(
        "| map | {} |\n|---|{}\n",
        CLASSES.join(" | "),
        "---:|".repeat(6)
    );
    for (name, v) in rows {
        let cells: Vec<String> = v.iter().map(|x| format!("{:.1}", 100.0 * x)).collect();
        s.push_str(&format!("| {name} | {} |\n", cells.join(" | ")));
    }
    s
}

/// Scale of every panel: the 200 × 88 images at twice their size.
const ZOOM: u32 = 2;
/// Height of a row's caption, pixels.
const CAPTION: u32 = 34;
/// Height of the column titles, pixels.
const HEADER: u32 = 22;

/// The figure: a row per frame — its camera image, its segmentation, then
/// each map laid over the image (blue: not looked at, red: looked at) —
/// under column titles, each row captioned with the situation, the command,
/// the speed, and the expert's and each network's throttle / brake.
pub fn figure(frames: &[Frame], title: &str) -> RgbaImage {
    let Some(first) = frames.first() else {
        return RgbaImage::new(1, 1);
    };
    let (fw, fh) = (first.camera.width * ZOOM, first.camera.height * ZOOM);
    let cols = 2 + first.maps.len() as u32;
    let (w, h) = (cols * fw, HEADER * 2 + frames.len() as u32 * (fh + CAPTION));
    let mut pm = Pixmap::new(w, h).expect("figure size");
    pm.fill(Color::WHITE);
    let black = Color::BLACK;
    text::draw(&mut pm, title, 6.0, 4.0, 1.5, black, false);
    let mut names = vec!["camera".to_string(), "segmentation".to_string()];
    names.extend(first.maps.iter().map(|m| format!("{} {}", m.net, m.branch)));
    for (c, name) in names.iter().enumerate() {
        text::draw(
            &mut pm,
            name,
            (c as u32 * fw) as f32 + 6.0,
            (HEADER + 4) as f32,
            1.5,
            black,
            false,
        );
    }
    let mut img = RgbaImage::from_raw(w, h, pm.take()).expect("sizes match");
    for (r, frame) in frames.iter().enumerate() {
        let top = HEADER * 2 + r as u32 * (fh + CAPTION);
        let cam = &frame.camera;
        let seg = cam.seg_colors();
        blit(&mut img, (0, top + CAPTION), cam, |i| {
            [cam.rgb[i * 3], cam.rgb[i * 3 + 1], cam.rgb[i * 3 + 2]]
        });
        blit(&mut img, (fw, top + CAPTION), cam, |i| {
            [seg[i * 3], seg[i * 3 + 1], seg[i * 3 + 2]]
        });
        for (m, map) in frame.maps.iter().enumerate() {
            blit(&mut img, ((2 + m as u32) * fw, top + CAPTION), cam, |i| {
                overlay(&cam.rgb[i * 3..i * 3 + 3], map.values[i])
            });
        }
        caption(&mut img, top, frame);
    }
    img
}

/// Copies a camera-sized picture whose pixel `i` is `color(i)` into `img`
/// at `at`, scaled by [`ZOOM`].
fn blit(img: &mut RgbaImage, at: (u32, u32), cam: &CameraImage, color: impl Fn(usize) -> [u8; 3]) {
    for y in 0..cam.height * ZOOM {
        for x in 0..cam.width * ZOOM {
            let i = ((y / ZOOM) * cam.width + x / ZOOM) as usize;
            let [r, g, b] = color(i);
            img.put_pixel(at.0 + x, at.1 + y, image::Rgba([r, g, b, 255]));
        }
    }
}

/// A map value over an image pixel: the pixel in grey, half covered by a
/// blue (0) to red (1) ramp, so both the scene and the map stay readable.
fn overlay(rgb: &[u8], v: f32) -> [u8; 3] {
    let grey = (0.299 * rgb[0] as f32 + 0.587 * rgb[1] as f32 + 0.114 * rgb[2] as f32) * 0.5;
    let heat = jet(v);
    heat.map(|c| (grey + 0.5 * c as f32).round().clamp(0.0, 255.0) as u8)
}

/// The classic "jet" colour ramp: blue, cyan, yellow, red.
fn jet(v: f32) -> [u8; 3] {
    let v = v.clamp(0.0, 1.0);
    let ch = |centre: f32| ((1.5 - (4.0 * v - centre).abs()).clamp(0.0, 1.0) * 255.0) as u8;
    [ch(3.0), ch(2.0), ch(1.0)]
}

/// Writes frame `frame`'s caption into the strip at `top`.
fn caption(img: &mut RgbaImage, top: u32, frame: &Frame) {
    let command = match frame.branch {
        0 => "follow",
        1 => "left",
        2 => "right",
        3 => "straight",
        _ => "goal",
    };
    let mut line = format!(
        "#{} {} | {command}, {:.1} km/h | expert th {:.2} br {:.2}",
        frame.index,
        frame.situation.label(),
        frame.speed * 3.6,
        frame.expert[1],
        frame.expert[2]
    );
    let mut seen = Vec::new();
    for m in &frame.maps {
        if !seen.contains(&m.net) {
            line.push_str(&format!(
                " | {} th {:.2} br {:.2}",
                m.net, m.control[1], m.control[2]
            ));
            seen.push(m.net.clone());
        }
    }
    let (w, _) = img.dimensions();
    let mut pm = Pixmap::new(w, CAPTION).expect("caption size");
    pm.fill(Color::WHITE);
    text::draw(&mut pm, &line, 6.0, 10.0, 1.5, Color::BLACK, false);
    let strip = RgbaImage::from_raw(w, CAPTION, pm.take()).expect("sizes match");
    image::imageops::replace(img, &strip, 0, top as i64);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A known case: the output reads channel 0 only, so the map follows
    /// channel 0's activation — high where it is high, zero where it is
    /// zero — and ignores channel 1 however bright it is.
    #[test]
    fn the_map_follows_the_channels_the_output_reads() {
        let a0 = Tensor::zeros([1, 1, 3, 5], (Kind::Float, Device::Cpu));
        let _ = a0.narrow(2, 1, 1).narrow(3, 2, 2).fill_(4.0);
        let a1 = Tensor::ones([1, 1, 3, 5], (Kind::Float, Device::Cpu)) * 9.0;
        let a = Tensor::cat(&[a0, a1], 1).set_requires_grad(true);
        let y = a
            .narrow(1, 0, 1)
            .sum_dim_intlist([1, 2, 3].as_slice(), false, Kind::Float)
            * 2.0;
        let cam = &grad_cams(std::slice::from_ref(&a), &y).unwrap()[0];
        assert_eq!(cam.size(), [1, 3, 5]);
        let v = Vec::<f32>::try_from(cam.view([-1])).unwrap();
        for (i, x) in v.iter().enumerate() {
            let (r, c) = (i / 5, i % 5);
            let hot = r == 1 && (c == 2 || c == 3);
            assert_eq!(*x, if hot { 1.0 } else { 0.0 }, "({r}, {c})");
        }
    }

    /// An output that falls where a channel is active gives no map there
    /// (Grad-CAM keeps only what raises the output).
    #[test]
    fn what_lowers_the_output_is_not_shown() {
        let a = Tensor::ones([2, 1, 2, 2], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let y = -a.sum_dim_intlist([1, 2, 3].as_slice(), false, Kind::Float);
        let cam = &grad_cams(std::slice::from_ref(&a), &y).unwrap()[0];
        assert_eq!(cam.abs().sum(Kind::Float).double_value(&[]), 0.0);
    }

    #[test]
    fn picks_spread_evenly_over_the_matching_frames() {
        use Situation::*;
        let s = [
            MovingFree,
            StartsAtLight,
            StartsAtLight,
            MovingFree,
            StartsAtLight,
            StartsAtLight,
        ];
        assert_eq!(pick(&s, Some(StartsAtLight), 2), vec![2, 5]);
        assert_eq!(pick(&s, Some(StartsAtLight), 9), vec![1, 2, 4, 5]);
        assert_eq!(pick(&s, None, 3), vec![1, 3, 5]);
        assert!(pick(&s, Some(WaitsAtLight), 3).is_empty());
    }

    #[test]
    fn class_shares_put_a_map_on_the_class_under_it() {
        let camera = CameraImage {
            width: 4,
            height: 1,
            rgb: vec![0; 12],
            seg: vec![5, 5, 3, 0],
        };
        let map = |values: Vec<f32>| Map {
            net: "n".into(),
            branch: "b",
            values,
            control: [0.0; 3],
        };
        let frame = Frame {
            index: 0,
            situation: Situation::MovingFree,
            branch: 0,
            speed: 0.0,
            expert: [0.0; 3],
            camera,
            maps: vec![map(vec![1.0, 0.5, 0.5, 0.0]), map(vec![0.0; 4])],
        };
        let rows = class_shares(&[frame]);
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].1, [0.0, 0.0, 0.0, 0.25, 0.0, 0.75]);
        assert_eq!(rows[1].1, [0.0; 6], "an empty map counts nowhere");
        assert_eq!(rows[2].1, [0.25, 0.0, 0.0, 0.25, 0.0, 0.5]);
        assert!(shares_markdown(&rows).contains("| n b | 0.0 | 0.0 | 0.0 | 25.0 | 0.0 | 75.0 |"));
    }

    #[test]
    fn the_ramp_runs_from_blue_to_red() {
        assert_eq!(jet(0.0), [0, 0, 127]);
        assert_eq!(jet(1.0), [127, 0, 0]);
        let mid = jet(0.5);
        assert!(mid[1] == 255 && mid[0] > 100 && mid[2] > 100, "{mid:?}");
    }
}
