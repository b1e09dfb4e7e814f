//! Fuzzing sim's loaders of user-facing files (towns, town styles,
//! weathers, suites' pose lists, `collection.ron`, episode files): every
//! mutated input ends in `Ok` or in an error naming the file — never a
//! panic, a hang, or gigabytes asked of the heap (capped below). The
//! mutations are in the `fuzz` crate; `SAMDRIVE_FUZZ_CASES=100000 cargo
//! test --release -p sim --test fuzz` is the long run.

use std::path::{Path, PathBuf};

use fuzz::{Mutation, byte_mutations, config, judge, mutate, mutations};
use proptest::prelude::*;
use sim::collect::{CollectConfig, Split};
use sim::dataset::{EpisodeMeta, EpisodeReader, EpisodeWriter, Frame};
use sim::driver::Intentions;
use sim::route::Command;
use sim::suite::PoseLists;
use sim::town::Style;
use sim::weather::Weather;
use sim::world::Control;
use sim::{Town, assets};

#[global_allocator]
static HEAP: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, fuzz::HEAP_CAP);

/// Writes `bytes` under a fresh temporary directory as `name`.
fn on_disk(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

/// Mutates `src`, writes it as `name`, and judges `load` on it.
fn fuzz_file<E: std::fmt::Display + Send + 'static>(
    name: &str,
    src: &[u8],
    muts: &[Mutation],
    load: fn(&Path) -> Result<(), E>,
) -> Result<(), String> {
    let (dir, path) = on_disk(name, &mutate(src, muts));
    let r = judge(name, move || load(&path));
    drop(dir);
    r
}

fn asset(rel: &str) -> Vec<u8> {
    std::fs::read(assets::data_root().join(rel)).unwrap()
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn towns(muts in mutations(), big in any::<bool>()) {
        let name = if big { "Town01.ron" } else { "Town02.ron" };
        let src = asset(&format!("towns/{name}"));
        fuzz_file(name, &src, &muts, |p| Town::load(p).map(|_| ())).map_err(TestCaseError::fail)?;
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn town_styles(muts in mutations(), k in 1..=2u8) {
        let name = format!("Town0{k}.ron");
        let src = asset(&format!("towns/style/{name}"));
        fuzz_file(&name, &src, &muts, |p| Style::load(p).map(|_| ())).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn weathers(muts in mutations(), id in 1..=14u8) {
        let dir = assets::data_root().join("weathers");
        let file = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path())
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(&format!("{id:02}_")))
            .unwrap();
        let name = file.file_name().unwrap().to_string_lossy().into_owned();
        fuzz_file(&name, &std::fs::read(&file).unwrap(), &muts, |p| Weather::load(p).map(|_| ()))
            .map_err(TestCaseError::fail)?;
    }

    #[test]
    fn suite_pose_lists(muts in mutations(), corl in any::<bool>()) {
        let name = if corl { "corl2017.ron" } else { "nocrash.ron" };
        let src = asset(&format!("suites/{name}"));
        fuzz_file(name, &src, &muts, |p| PoseLists::load(p).map(|_| ())).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn collection_settings(muts in mutations(), val in any::<bool>()) {
        let cfg = CollectConfig::paper(if val { Split::Val } else { Split::Train });
        let src = ron::ser::to_string_pretty(&cfg, ron::ser::PrettyConfig::default()).unwrap();
        fuzz_file("collection.ron", src.as_bytes(), &muts, |p| {
            let text = std::fs::read(p).unwrap();
            CollectConfig::from_ron(&String::from_utf8_lossy(&text), p).map(|_| ())
        })
        .map_err(TestCaseError::fail)?;
    }
}

/// Image sides an episode header may claim: the real one, tiny, the
/// limit, past it, and absurd.
const SIDES: &[u32] = &[0, 1, 4, 8, 4096, 4097, 65_536, u32::MAX];

fn meta(width: u32, height: u32) -> EpisodeMeta {
    EpisodeMeta {
        index: 3,
        town: "Town01".into(),
        weather: 1,
        vehicles: 2,
        pedestrians: 3,
        seed: 5,
        start: 0,
        goals: vec![1],
        lateral_noise: false,
        longitudinal_noise: true,
        width,
        height,
    }
}

fn frame(i: u32, w: usize, h: usize, x: f64) -> Frame {
    Frame {
        frame: i,
        time: i as f64 * 0.1,
        speed: x,
        expert: Control {
            steer: x,
            throttle: 0.5,
            brake: 0.0,
        },
        applied: Control {
            steer: 0.0,
            throttle: x,
            brake: 0.0,
        },
        command: Command::LaneFollow,
        intentions: Intentions {
            traffic_light: x,
            vehicle: 0.0,
            pedestrian: 1.0,
        },
        pos: [x, 1.0],
        yaw: 0.0,
        accel: 0.0,
        rgb: (0..w * h * 3)
            .map(|k| (k * 31 + i as usize) as u8)
            .collect(),
        seg: (0..w * h).map(|k| (k % 6) as u8).collect(),
    }
}

/// Reads an episode file the way training does: open, then every frame.
fn read_episode(p: &Path) -> Result<(), sim::dataset::FileError> {
    let mut r = EpisodeReader::open(p)?;
    for i in 0..r.len() {
        r.frame(i)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(256))]

    /// A valid file, damaged byte by byte.
    #[test]
    fn episode_files_damaged(muts in byte_mutations(), n in 0..4u32) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episode_00003.sam");
        let mut w = EpisodeWriter::create(&path, meta(8, 4)).unwrap();
        for i in 0..n {
            w.push(&frame(i, 8, 4, 0.5)).unwrap();
        }
        w.finish().unwrap();
        let bytes = mutate(&std::fs::read(&path).unwrap(), &muts);
        std::fs::write(&path, bytes).unwrap();
        judge("episode_00003.sam", move || read_episode(&path)).map_err(TestCaseError::fail)?;
    }

    /// Whole files with their checksums right but what they say wrong:
    /// absurd image sizes, images of another size than the header's,
    /// non-finite numbers.
    #[test]
    fn episode_files_that_lie(
        w in prop::sample::select(SIDES), h in prop::sample::select(SIDES),
        fw in 0..10usize, fh in 0..6usize,
        x in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e300), Just(0.25)],
        n in 0..3u32,
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episode_00003.sam");
        let mut wr = EpisodeWriter::create(&path, meta(w, h)).unwrap();
        for i in 0..n {
            wr.push(&frame(i, fw, fh, x)).unwrap();
        }
        wr.finish().unwrap();
        judge("episode_00003.sam", move || read_episode(&path)).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn a_style_with_an_empty_palette_is_refused_at_its_line() {
    let src = String::from_utf8(asset("towns/style/Town01.ron")).unwrap();
    let start = src.find("roofs:").unwrap();
    let end = start + src[start..].find('\n').unwrap();
    let bad = format!("{}roofs: [],{}", &src[..start], &src[end..]);
    let e = Style::from_ron(&bad, "s.ron").unwrap_err().to_string();
    assert!(
        e.starts_with("s.ron:") && e.contains("roofs: needs 1..=256 colours"),
        "{e}"
    );
}

#[test]
fn a_collection_of_a_billion_billion_cars_is_refused_at_its_line() {
    let cfg = CollectConfig::paper(Split::Train);
    let src = ron::ser::to_string_pretty(&cfg, ron::ser::PrettyConfig::default()).unwrap();
    let bad = src.replacen("60)", "18446744073709551615)", 1);
    assert_ne!(bad, src);
    let e = CollectConfig::from_ron(&bad, Path::new("c/collection.ron"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("c/collection.ron:") && e.contains("vehicles"),
        "{e}"
    );
}

#[test]
fn an_episode_header_claiming_huge_images_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode_00003.sam");
    let mut w = EpisodeWriter::create(&path, meta(65_536, 65_536)).unwrap();
    w.push(&frame(0, 1, 1, 0.0)).unwrap();
    w.finish().unwrap();
    let Err(e) = EpisodeReader::open(&path) else {
        panic!("a header claiming 65536x65536 images was accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("episode_00003.sam") && e.contains("image size 65536x65536"),
        "{e}"
    );
}
