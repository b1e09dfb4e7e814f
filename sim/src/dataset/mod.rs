//! The training set on disk: one file per episode (see [`format`]), plus
//! the collection's settings. Checks (`verify`), statistics (`stats`) and
//! the export to coiltraine's layout (`coil`) work on a directory of them.

pub mod coil;
pub mod file;
pub mod format;
pub mod stats;

use std::path::{Path, PathBuf};

pub use file::{EpisodeReader, EpisodeWriter, FileError};
pub use format::{EpisodeMeta, Frame};

/// Where episode `index` lives in `dir`.
pub fn episode_path(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("episode_{index:05}.{}", format::EXTENSION))
}

/// The episode number a file name stands for, if it is an episode file.
pub fn episode_index(path: &Path) -> Option<u64> {
    let name = path.file_name()?.to_str()?;
    let stem = name
        .strip_prefix("episode_")?
        .strip_suffix(&format!(".{}", format::EXTENSION))?;
    stem.parse().ok()
}

/// The episode files of `dir`, by episode number.
pub fn episodes(dir: &Path) -> std::io::Result<Vec<(u64, PathBuf)>> {
    let mut out: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter_map(|p| episode_index(&p).map(|i| (i, p)))
        .collect();
    out.sort();
    Ok(out)
}

/// What `verify` found.
#[derive(Clone, Debug, Default)]
pub struct VerifyReport {
    /// Episode files checked.
    pub episodes: usize,
    /// Frames decoded.
    pub frames: usize,
    /// Each problem, naming the file and where.
    pub problems: Vec<String>,
}

/// Checks every episode file of `dir`: structure, checksums, and that every
/// frame decodes to images of the declared size. `progress` is called with
/// each file's frame count.
pub fn verify(dir: &Path, progress: &(dyn Fn(usize) + Sync)) -> std::io::Result<VerifyReport> {
    use rayon::prelude::*;
    let files = episodes(dir)?;
    let results: Vec<Result<usize, String>> = files
        .par_iter()
        .map(|(_, path)| {
            let mut r = EpisodeReader::open(path).map_err(|e| e.to_string())?;
            for i in 0..r.len() {
                let f = r.frame(i).map_err(|e| e.to_string())?;
                if f.frame as usize != i {
                    return Err(format!(
                        "{}: frame {i} is numbered {}",
                        path.display(),
                        f.frame
                    ));
                }
            }
            progress(r.len());
            Ok(r.len())
        })
        .collect();
    let mut report = VerifyReport {
        episodes: files.len(),
        ..VerifyReport::default()
    };
    for r in results {
        match r {
            Ok(n) => report.frames += n,
            Err(e) => report.problems.push(e),
        }
    }
    if files.is_empty() {
        report
            .problems
            .push(format!("{}: no episode files", dir.display()));
    }
    Ok(report)
}
