//! Tiny synthetic datasets for tests and benchmarks: episode files in the
//! collector's format whose controls are a simple function of the image,
//! so a network can learn them.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::Command;
use sim::dataset::{EpisodeMeta, EpisodeWriter, Frame};
use sim::driver::Intentions;
use sim::world::Control;

use crate::Error;

/// Writes `episodes` episodes of `frames` frames each into `dir`.
///
/// Each frame is road (class 3) with a vertical band of lane marking
/// (class 2) whose column sets the steer, and the traffic-light intention
/// sets the brake; the RGB is the segmentation's class colours with noise.
pub fn write(dir: &Path, episodes: usize, frames: usize, seed: u64) -> Result<(), Error> {
    let (w, h) = (200u32, 88u32);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    for e in 0..episodes {
        let meta = EpisodeMeta {
            index: e as u64,
            town: "Synthetic".into(),
            weather: 1,
            vehicles: 0,
            pedestrians: 0,
            seed,
            start: 0,
            goals: vec![],
            lateral_noise: false,
            longitudinal_noise: false,
            width: w,
            height: h,
        };
        let path = sim::dataset::episode_path(dir, e as u64);
        let mut wr = EpisodeWriter::create(&path, meta)?;
        for i in 0..frames {
            let col = rng.random_range(20..180u32);
            let stop = rng.random_range(0..4) == 0;
            let speed = rng.random_range(0.0..8.0f64);
            let mut seg = vec![3u8; (w * h) as usize];
            for y in 0..h {
                for x in col.saturating_sub(6)..(col + 6).min(w) {
                    seg[(y * w + x) as usize] = 2;
                }
            }
            let rgb = seg
                .iter()
                .flat_map(|&c| {
                    let base = if c == 2 {
                        [230u8, 230, 230]
                    } else {
                        [70, 70, 75]
                    };
                    let n = rng.random_range(0..16u8);
                    base.map(|v| v.saturating_add(n))
                })
                .collect();
            let steer = (col as f64 - 100.0) / 80.0;
            let expert = if stop {
                Control {
                    steer,
                    throttle: 0.0,
                    brake: 1.0,
                }
            } else {
                Control {
                    steer,
                    throttle: 0.5,
                    brake: 0.0,
                }
            };
            let command = [
                Command::LaneFollow,
                Command::Left,
                Command::Right,
                Command::Straight,
            ][i % 4];
            wr.push(&Frame {
                frame: i as u32,
                time: i as f64 * 0.1,
                speed,
                expert,
                applied: expert,
                command,
                intentions: Intentions::from_array([if stop { 0.0 } else { 1.0 }, 1.0, 1.0]),
                pos: [0.0, 0.0],
                yaw: 0.0,
                accel: 0.0,
                rgb,
                seg,
            })?;
        }
        wr.finish()?;
    }
    Ok(())
}
