//! Faults of checkpoint writing, found by the fault campaigns
//! (`scripts/faults/`): libtorch's archive writer, failing mid-file on a
//! full disk, threw from a destructor and aborted the process (`terminate
//! called after throwing an instance of 'c10::Error' … unexpected pos`),
//! leaving its temporary file behind; and the same weights gave files of
//! different bytes (the variable store's hash order).

use std::process::Command;

use agent::checkpoint::{self, Progress};
use tch::{Device, Kind, Tensor};

mod common;

/// A small full file system: a 256 KiB tmpfs mounted on a temporary
/// directory (needs root; `None`, and the test says it was skipped,
/// where mounting is not allowed).
struct SmallDisk(tempfile::TempDir);

impl SmallDisk {
    fn mount() -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=256k", "tmpfs"])
            .arg(dir.path())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self(dir))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.0.path()).status();
    }
}

#[test]
fn a_checkpoint_that_cannot_be_written_is_an_error_naming_the_file_not_an_abort() {
    let Some(disk) = SmallDisk::mount() else {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    };
    let path = disk.0.path().join("last.ckpt");
    // 1 MiB of weights on a 256 KiB disk.
    let t = Tensor::ones([256, 1024], (Kind::Float, Device::Cpu));
    let e = checkpoint::save_tensors(&path, &[("w", &t)])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("last.ckpt") && e.contains("No space left on device"),
        "{e}"
    );
    let left: Vec<_> = std::fs::read_dir(disk.0.path()).unwrap().collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
    // With room again, the same call writes a whole file.
    let small = Tensor::ones([16], (Kind::Float, Device::Cpu));
    checkpoint::save_tensors(&path, &[("w", &small)]).unwrap();
    assert_eq!(agent::archive::load(&path).unwrap().len(), 1);
}

#[test]
fn the_same_weights_give_the_same_checkpoint_bytes() {
    common::one_thread();
    let dir = tempfile::tempdir().unwrap();
    let bytes = |name: &str| {
        let model = agent::model::Model::new(
            common::tiny_model(agent::model::Arch::Squeeze),
            Device::Cpu,
            3,
        );
        let p = dir.path().join(name);
        checkpoint::save(&p, &model, None, &Progress::default(), &[]).unwrap();
        std::fs::read(&p).unwrap()
    };
    assert!(
        bytes("a.ckpt") == bytes("b.ckpt"),
        "checkpoint bytes differ"
    );
}
