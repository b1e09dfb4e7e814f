//! The episode file format: round trips, checksums, damage.

use sim::dataset::{EpisodeMeta, EpisodeReader, EpisodeWriter, Frame, file::partial_path};
use sim::driver::Intentions;
use sim::route::Command;
use sim::world::Control;

fn meta() -> EpisodeMeta {
    EpisodeMeta {
        index: 4,
        town: "Town01".into(),
        weather: 3,
        vehicles: 40,
        pedestrians: 70,
        seed: 99,
        start: 1,
        goals: vec![2, 9],
        lateral_noise: true,
        longitudinal_noise: false,
        width: 200,
        height: 88,
    }
}

fn frame(i: u32) -> Frame {
    let rgb: Vec<u8> = (0..200 * 88 * 3)
        .map(|k| ((k * 7 + i as usize * 13) % 251) as u8)
        .collect();
    let seg: Vec<u8> = (0..200 * 88)
        .map(|k| ((k / 200 + i as usize) % 6) as u8)
        .collect();
    Frame {
        frame: i,
        time: i as f64 * 0.5,
        speed: 7.25,
        expert: Control {
            steer: -0.125,
            throttle: 0.5,
            brake: 0.0,
        },
        applied: Control {
            steer: 0.25,
            throttle: 0.5,
            brake: 0.0,
        },
        command: Command::Left,
        intentions: Intentions {
            traffic_light: 0.5,
            vehicle: 1.0,
            pedestrian: 0.0,
        },
        pos: [12.5, -40.25],
        yaw: 1.5,
        accel: -0.5,
        rgb,
        seg,
    }
}

fn write(dir: &std::path::Path, n: u32) -> std::path::PathBuf {
    let path = dir.join("episode_00004.sam");
    let mut w = EpisodeWriter::create(&path, meta()).unwrap();
    for i in 0..n {
        w.push(&frame(i)).unwrap();
    }
    assert!(!path.exists(), "only the finished file takes the real name");
    assert!(partial_path(&path).exists());
    w.finish().unwrap();
    path
}

#[test]
fn frames_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), 5);
    let mut r = EpisodeReader::open(&path).unwrap();
    assert_eq!(r.meta, meta());
    assert_eq!(r.len(), 5);
    for i in [3, 0, 4] {
        // Exact: every scalar is representable in the stored f32.
        assert!(r.frame(i).unwrap() == frame(i as u32), "frame {i} differs");
    }
}

#[test]
fn a_flipped_byte_is_a_checksum_error_naming_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), 3);
    let mut bytes = std::fs::read(&path).unwrap();
    let mut r = EpisodeReader::open(&path).unwrap();
    let at = r.offset(1) as usize + 40;
    drop(r.frame(1).unwrap());
    bytes[at] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let mut r = EpisodeReader::open(&path).unwrap();
    assert!(r.frame(0).is_ok());
    let e = r.frame(1).unwrap_err().to_string();
    assert!(e.contains("frame 1") && e.contains("checksum"), "{e}");
}

#[test]
fn truncation_and_garbage_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), 3);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = EpisodeReader::open(&path).err().unwrap().to_string();
    assert!(
        e.contains("episode_00004.sam") && e.contains("truncated"),
        "{e}"
    );
    std::fs::write(&path, b"hello, this is not an episode file at all").unwrap();
    let e = EpisodeReader::open(&path).err().unwrap().to_string();
    assert!(e.contains("bad magic"), "{e}");
}

#[test]
fn a_writer_dropped_unfinished_frees_its_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode_00004.sam");
    let mut w = EpisodeWriter::create(&path, meta()).unwrap();
    w.push(&frame(0)).unwrap();
    drop(w);
    assert!(!partial_path(&path).exists() && !path.exists());
}
