//! A background thread that decodes the next batches while the network
//! trains on the current one.
//!
//! Batch `s` is drawn from a generator seeded by (seed, s) alone, so a run
//! resumed at step `s` sees exactly the batches the uninterrupted run would
//! have seen.

use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::dataset::EpisodeReader;

use super::{Batch, Dataset, Needs};
use crate::{DataError, Error};

/// Uniform sampling with replacement, as the original's `RandomSampler`.
#[derive(Debug)]
pub struct Loader {
    rx: Receiver<Result<Batch, Error>>,
    handle: Option<JoinHandle<()>>,
}

/// The frames of training step `step`: `batch` global indices, uniform
/// with replacement.
pub fn sample(len: usize, batch: usize, seed: u64, step: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step);
    (0..batch).map(|_| rng.random_range(0..len)).collect()
}

/// Decodes the frames `indices` of `ds` into one batch.
pub fn read_batch(
    ds: &Dataset,
    readers: &mut [EpisodeReader],
    indices: &[usize],
    needs: Needs,
) -> Result<Batch, Error> {
    let mut b = Batch::with_capacity(indices.len(), ds.shape, needs);
    for &g in indices {
        let (f, i) = ds.frames[g];
        let frame = readers[f as usize].frame(i as usize)?;
        b.push(&frame, g, needs);
    }
    Ok(b)
}

impl Loader {
    /// Starts decoding the batches of steps `start, start + 1, …`, keeping
    /// up to `prefetch` ready.
    pub fn random(
        ds: &Dataset,
        batch: usize,
        needs: Needs,
        seed: u64,
        start: u64,
        prefetch: usize,
    ) -> Result<Self, Error> {
        let mut readers = ds.readers()?;
        let ds = ds.clone();
        let (tx, rx) = sync_channel(prefetch.max(1));
        let handle = std::thread::Builder::new()
            .name("loader".into())
            .spawn(move || {
                for step in start.. {
                    let idx = sample(ds.len(), batch, seed, step);
                    let b = read_batch(&ds, &mut readers, &idx, needs);
                    let failed = b.is_err();
                    if tx.send(b).is_err() || failed {
                        return;
                    }
                }
            })
            .map_err(|e| Error::Io {
                path: "loader thread".into(),
                source: e,
            })?;
        Ok(Self {
            rx,
            handle: Some(handle),
        })
    }

    /// The next batch; an error when a frame could not be read.
    pub fn next_batch(&self) -> Result<Batch, Error> {
        self.rx
            .recv()
            .unwrap_or_else(|_| Err(DataError::LoaderStopped.into()))
    }
}

impl Drop for Loader {
    fn drop(&mut self) {
        // Unblock the sender, then let the thread see the closed channel.
        let (_, dead) = sync_channel(1);
        let rx = std::mem::replace(&mut self.rx, dead);
        drop(rx);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
