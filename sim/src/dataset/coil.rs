//! Export to the layout coiltraine and SAM's PyTorch code read: one
//! `episode_XXXXX/` per episode with `metadata.json`, and per frame
//! `CentralRGB_XXXXX.png`, `SemanticSeg_XXXXX.png` (single channel, CARLA
//! 0.8.4 label ids, which SAM's loader remaps to its six classes) and
//! `measurements_XXXXX.json` with the original key names.
//!
//! Coordinates and signs are converted to CARLA's: its frame is
//! left-handed (y south) and its steering is positive to the right.

use std::path::Path;

use rayon::prelude::*;
use serde_json::json;

use super::file::io;
use super::{EpisodeReader, FileError, episodes};
use crate::fsutil::write_atomic;

/// CARLA 0.8.4 label id written for each of our classes: other → None (0),
/// pedestrian → 4, road line + sidewalk → Sidewalks (8), road → 7,
/// vehicle → 10, traffic sign / light → 12.
pub const CARLA_LABEL: [u8; 6] = [0, 4, 8, 7, 10, 12];

/// The measurements of one frame under coiltraine's key names.
pub fn measurements_json(f: &super::Frame) -> serde_json::Value {
    json!({
        "playerMeasurements": {
            "transform": {
                "location": {"x": f.pos[0], "y": -f.pos[1], "z": 0.0},
                "rotation": {"pitch": 0.0, "roll": 0.0, "yaw": -f.yaw.to_degrees()},
                "orientation": {"x": f.yaw.cos(), "y": -f.yaw.sin(), "z": 0.0},
            },
            "forwardSpeed": f.speed,
            "acceleration": {"x": f.accel * f.yaw.cos(), "y": -f.accel * f.yaw.sin(), "z": 0.0},
        },
        "gameTimestamp": (f.time * 1000.0).round(),
        "steer": -f.expert.steer,
        "throttle": f.expert.throttle,
        "brake": f.expert.brake,
        "hand_brake": false,
        "reverse": false,
        "steer_noise": -f.applied.steer,
        "throttle_noise": f.applied.throttle,
        "brake_noise": f.applied.brake,
        "directions": f.command.code() as f64,
        "stop_traffic_lights": f.intentions.traffic_light,
        "stop_vehicle": f.intentions.vehicle,
        "stop_pedestrian": f.intentions.pedestrian,
    })
}

/// Exports every episode of `dir` into `out`; `progress` gets each
/// episode's frame count. Returns (episodes, frames).
pub fn export(
    dir: &Path,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(usize, usize), FileError> {
    let files = episodes(dir).map_err(io(dir))?;
    let counts: Vec<Result<usize, FileError>> = files
        .par_iter()
        .map(|(index, path)| {
            let mut r = EpisodeReader::open(path)?;
            let ep = out.join(format!("episode_{index:05}"));
            std::fs::create_dir_all(&ep).map_err(io(&ep))?;
            let m = &r.meta;
            let meta = json!({
                "town": m.town,
                "weather": m.weather,
                "number_of_vehicles": m.vehicles,
                "number_of_pedestrians": m.pedestrians,
                "seeds_vehicles": m.seed,
                "seeds_pedestrians": m.seed,
                "start": m.start,
                "goals": m.goals,
                "lateral_noise": m.lateral_noise,
                "longitudinal_noise": m.longitudinal_noise,
            });
            let p = ep.join("metadata.json");
            write_atomic(&p, serde_json::to_string_pretty(&meta).unwrap().as_bytes())
                .map_err(io(&p))?;
            let (w, h) = (r.meta.width, r.meta.height);
            for i in 0..r.len() {
                let f = r.frame(i)?;
                let rgb =
                    image::RgbImage::from_raw(w, h, f.rgb.clone()).expect("decoded size checked");
                let labels: Vec<u8> = f
                    .seg
                    .iter()
                    .map(|&c| CARLA_LABEL[(c as usize).min(5)])
                    .collect();
                let seg = image::GrayImage::from_raw(w, h, labels).expect("decoded size checked");
                let png = |p: &Path, img: &dyn Fn(&Path) -> image::ImageResult<()>| {
                    img(p).map_err(|e| FileError::Corrupt {
                        path: p.to_path_buf(),
                        what: format!("writing PNG: {e}"),
                    })
                };
                png(&ep.join(format!("CentralRGB_{i:05}.png")), &|p| rgb.save(p))?;
                png(&ep.join(format!("SemanticSeg_{i:05}.png")), &|p| {
                    seg.save(p)
                })?;
                let p = ep.join(format!("measurements_{i:05}.json"));
                std::fs::write(&p, serde_json::to_vec(&measurements_json(&f)).unwrap())
                    .map_err(io(&p))?;
            }
            progress(r.len());
            Ok(r.len())
        })
        .collect();
    let mut frames = 0;
    for c in counts {
        frames += c?;
    }
    Ok((files.len(), frames))
}
