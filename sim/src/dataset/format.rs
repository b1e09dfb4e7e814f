//! The on-disk episode file: one file per episode, written to a temporary
//! name and renamed when complete, so a dataset directory only ever holds
//! whole episodes.
//!
//! ```text
//! header:  "SAMDRIVE" | version u32
//! frame*:  len u32 | crc32(payload) u32 | payload
//! footer:  "SAMFOOT\0" | meta_len u32 | meta (JSON) | frames u32 | offset u64 × frames | crc32 u32
//! trailer: footer offset u64 | "SAMEND\0\0"
//! ```
//!
//! A frame's payload is its scalars (little-endian, fixed layout) followed
//! by the segmentation and the RGB, each zstd-compressed; the RGB is first
//! turned into left-neighbour differences per channel (PNG's "Sub" filter),
//! which halves its compressed size. Everything is checksummed with CRC-32.

use serde::{Deserialize, Serialize};

use crate::driver::Intentions;
use crate::route::Command;
use crate::world::Control;

/// File magic.
pub const MAGIC: &[u8; 8] = b"SAMDRIVE";
/// Footer magic.
pub const FOOTER: &[u8; 8] = b"SAMFOOT\0";
/// Trailer magic (the file's last 8 bytes).
pub const TRAILER: &[u8; 8] = b"SAMEND\0\0";
/// Format version.
pub const VERSION: u32 = 1;
/// Extension of episode files.
pub const EXTENSION: &str = "sam";
/// zstd level: level 1 compresses these images within a few per cent of
/// level 3 at twice the speed.
pub const ZSTD_LEVEL: i32 = 1;
/// Bytes of a frame's fixed scalar part.
pub const SCALARS_LEN: usize = 4 * 16 + 1;

/// What an episode file says about its episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    /// Episode number in its dataset.
    pub index: u64,
    /// Town.
    pub town: String,
    /// CARLA weather id.
    pub weather: u8,
    /// NPC vehicles.
    pub vehicles: usize,
    /// Pedestrians.
    pub pedestrians: usize,
    /// Scenario seed.
    pub seed: u64,
    /// Start spawn point.
    pub start: usize,
    /// Goal spawn points in the order they were driven to.
    pub goals: Vec<usize>,
    /// Whether the episode had lateral (steering) noise.
    pub lateral_noise: bool,
    /// Whether it had longitudinal (throttle/brake) noise.
    pub longitudinal_noise: bool,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

/// One recorded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Frame number within the episode.
    pub frame: u32,
    /// Simulated time, s.
    pub time: f64,
    /// Forward speed, m/s.
    pub speed: f64,
    /// The expert's control: the training label (steer positive left).
    pub expert: Control,
    /// The control sent to the car (the expert's plus injected noise).
    pub applied: Control,
    /// The route's command.
    pub command: Command,
    /// Stop intentions, `[traffic light, vehicle, pedestrian]`.
    pub intentions: Intentions,
    /// Ego position, m.
    pub pos: [f64; 2],
    /// Ego heading, rad.
    pub yaw: f64,
    /// Forward acceleration, m/s².
    pub accel: f64,
    /// RGB, height × width × 3.
    pub rgb: Vec<u8>,
    /// Segmentation classes, height × width.
    pub seg: Vec<u8>,
}

/// Why bytes are not a valid frame.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// Shorter than its fixed part or its blobs.
    #[error("frame payload is {0} bytes, too short for what it declares")]
    Short(usize),
    /// zstd failed.
    #[error("frame image does not decompress: {0}")]
    Zstd(String),
    /// An image of the wrong size.
    #[error("frame {what} has {got} bytes, expected {want}")]
    Size {
        /// Which image.
        what: &'static str,
        /// Bytes found.
        got: usize,
        /// Bytes expected.
        want: usize,
    },
    /// A command code that is not CARLA's.
    #[error("frame has command code {0}, not one of CARLA's 0, 2, 3, 4, 5")]
    Command(u8),
}

fn put(out: &mut Vec<u8>, x: f64) {
    out.extend_from_slice(&(x as f32).to_le_bytes());
}

/// Encodes `frame`'s payload (scalars and compressed images) with `z`,
/// whose context is reused across frames (a new one per call costs as much
/// as compressing the segmentation).
pub fn encode_with(z: &mut zstd::bulk::Compressor<'static>, frame: &Frame, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&frame.frame.to_le_bytes());
    for x in [
        frame.time,
        frame.speed,
        frame.expert.steer,
        frame.expert.throttle,
        frame.expert.brake,
        frame.applied.steer,
        frame.applied.throttle,
        frame.applied.brake,
        frame.intentions.traffic_light,
        frame.intentions.vehicle,
        frame.intentions.pedestrian,
        frame.pos[0],
        frame.pos[1],
        frame.yaw,
        frame.accel,
    ] {
        put(out, x);
    }
    out.push(frame.command.code());
    debug_assert_eq!(out.len(), SCALARS_LEN);
    let mut blob = |out: &mut Vec<u8>, raw: &[u8]| {
        let c = z.compress(raw).expect("zstd compresses any input");
        out.extend_from_slice(&(c.len() as u32).to_le_bytes());
        out.extend_from_slice(&c);
    };
    blob(out, &frame.seg);
    blob(out, &sub_filter(&frame.rgb));
}

/// Decodes a payload for images of `width` × `height`.
pub fn decode(payload: &[u8], width: u32, height: u32) -> Result<Frame, FrameError> {
    let n = width as usize * height as usize;
    let mut frame = decode_scalars(payload)?;
    let mut at = SCALARS_LEN;
    let mut blob = |what: &'static str, want: usize| -> Result<Vec<u8>, FrameError> {
        let len = payload
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize)
            .ok_or(FrameError::Short(payload.len()))?;
        let z = payload
            .get(at + 4..at + 4 + len)
            .ok_or(FrameError::Short(payload.len()))?;
        at += 4 + len;
        let raw = zstd::bulk::decompress(z, want).map_err(|e| FrameError::Zstd(e.to_string()))?;
        if raw.len() != want {
            return Err(FrameError::Size {
                what,
                got: raw.len(),
                want,
            });
        }
        Ok(raw)
    };
    frame.seg = blob("segmentation", n)?;
    frame.rgb = blob("RGB", 3 * n)?;
    sub_unfilter(&mut frame.rgb);
    Ok(frame)
}

/// Decodes only a payload's scalars (the images are left empty): what
/// statistics need, without decompressing anything.
pub fn decode_scalars(payload: &[u8]) -> Result<Frame, FrameError> {
    if payload.len() < SCALARS_LEN + 8 {
        return Err(FrameError::Short(payload.len()));
    }
    let f = |i: usize| {
        let o = 4 + 4 * i;
        f32::from_le_bytes(payload[o..o + 4].try_into().unwrap()) as f64
    };
    let code = payload[SCALARS_LEN - 1];
    let command = Command::from_code(code).ok_or(FrameError::Command(code))?;
    Ok(Frame {
        frame: u32::from_le_bytes(payload[0..4].try_into().unwrap()),
        time: f(0),
        speed: f(1),
        expert: Control {
            steer: f(2),
            throttle: f(3),
            brake: f(4),
        },
        applied: Control {
            steer: f(5),
            throttle: f(6),
            brake: f(7),
        },
        intentions: Intentions {
            traffic_light: f(8),
            vehicle: f(9),
            pedestrian: f(10),
        },
        pos: [f(11), f(12)],
        yaw: f(13),
        accel: f(14),
        command,
        rgb: Vec::new(),
        seg: Vec::new(),
    })
}

/// Differences from the previous pixel, per channel, wrapping bytes, run
/// across the whole buffer (row ends included: as reversible, and it
/// compresses the same as restarting each row).
fn sub_filter(rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.len());
    out.extend_from_slice(&rgb[..rgb.len().min(3)]);
    for i in 3..rgb.len() {
        out.push(rgb[i].wrapping_sub(rgb[i - 3]));
    }
    out
}

fn sub_unfilter(buf: &mut [u8]) {
    // Three running sums, one per channel: independent chains the CPU can
    // overlap, where a byte-by-byte loop waits on each previous byte.
    let (mut r, mut g, mut b) = (0u8, 0u8, 0u8);
    for px in buf.chunks_exact_mut(3) {
        r = r.wrapping_add(px[0]);
        g = g.wrapping_add(px[1]);
        b = b.wrapping_add(px[2]);
        px[0] = r;
        px[1] = g;
        px[2] = b;
    }
}
