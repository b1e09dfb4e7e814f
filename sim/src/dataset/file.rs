//! Writing and reading episode files (layout in [`super::format`]).

use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::format::{
    EpisodeMeta, FOOTER, Frame, FrameError, MAGIC, TRAILER, VERSION, decode, encode_with,
};

/// The largest image side an episode file may declare (the camera writes
/// 200 × 88; the paper's CARLA camera was 800 × 600).
pub const MAX_SIDE: u32 = 4096;

/// What is wrong with an episode file.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file's structure is damaged.
    #[error("{path}: {what}")]
    Corrupt {
        /// File.
        path: PathBuf,
        /// What and where.
        what: String,
    },
    /// A frame's payload is damaged.
    #[error("{path}: frame {index} at byte {offset}: {source}")]
    Frame {
        /// File.
        path: PathBuf,
        /// Frame number.
        index: usize,
        /// Byte offset of its record.
        offset: u64,
        /// Cause.
        source: FrameError,
    },
}

/// Maps an I/O error to a [`FileError`] naming `path`.
pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes one episode to `<path>.partial`, renamed to `path` by
/// [`EpisodeWriter::finish`]. Dropped unfinished (a discarded episode, a
/// write that failed on a full disk) it deletes the partial file, so the
/// space is free again; killed, it leaves the partial file, which a
/// resumed collection deletes. Either way no unfinished episode ever takes
/// an episode's name.
pub struct EpisodeWriter {
    path: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
    offsets: Vec<u64>,
    at: u64,
    meta: EpisodeMeta,
    scratch: Vec<u8>,
    zstd: zstd::bulk::Compressor<'static>,
    finished: bool,
}

impl Drop for EpisodeWriter {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

impl EpisodeWriter {
    /// Starts the file for the episode described by `meta`.
    pub fn create(path: &Path, meta: EpisodeMeta) -> Result<Self, FileError> {
        let partial = partial_path(path);
        let file = File::create(&partial).map_err(io(&partial))?;
        let mut w = Self {
            path: path.to_path_buf(),
            partial,
            out: BufWriter::with_capacity(1 << 20, file),
            offsets: Vec::new(),
            at: 0,
            meta,
            scratch: Vec::new(),
            zstd: zstd::bulk::Compressor::new(super::format::ZSTD_LEVEL).map_err(io(path))?,
            finished: false,
        };
        let mut head = Vec::with_capacity(12);
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&VERSION.to_le_bytes());
        w.write(&head)?;
        Ok(w)
    }

    /// Replaces the metadata (written with the footer), for facts known
    /// only at the end such as the goals driven to.
    pub fn set_meta(&mut self, meta: EpisodeMeta) {
        self.meta = meta;
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), FileError> {
        self.out.write_all(bytes).map_err(io(&self.partial))?;
        self.at += bytes.len() as u64;
        Ok(())
    }

    /// Appends one frame; returns its encoded size in bytes.
    pub fn push(&mut self, frame: &Frame) -> Result<usize, FileError> {
        let mut payload = std::mem::take(&mut self.scratch);
        encode_with(&mut self.zstd, frame, &mut payload);
        self.offsets.push(self.at);
        let mut head = [0u8; 8];
        head[..4].copy_from_slice(&(payload.len() as u32).to_le_bytes());
        head[4..].copy_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        self.write(&head)?;
        self.write(&payload)?;
        let n = payload.len() + 8;
        self.scratch = payload;
        Ok(n)
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.offsets.len()
    }

    /// Writes the footer, syncs and renames the file into place.
    pub fn finish(mut self) -> Result<PathBuf, FileError> {
        let start = self.at;
        let json = serde_json::to_vec(&self.meta).expect("metadata serialises");
        let mut footer = Vec::with_capacity(json.len() + 24 + 8 * self.offsets.len());
        footer.extend_from_slice(FOOTER);
        footer.extend_from_slice(&(json.len() as u32).to_le_bytes());
        footer.extend_from_slice(&json);
        footer.extend_from_slice(&(self.offsets.len() as u32).to_le_bytes());
        for o in &self.offsets {
            footer.extend_from_slice(&o.to_le_bytes());
        }
        let crc = crc32fast::hash(&footer);
        footer.extend_from_slice(&crc.to_le_bytes());
        footer.extend_from_slice(&start.to_le_bytes());
        footer.extend_from_slice(TRAILER);
        self.write(&footer)?;
        self.out.flush().map_err(io(&self.partial))?;
        self.out.get_ref().sync_all().map_err(io(&self.partial))?;
        std::fs::rename(&self.partial, &self.path).map_err(io(&self.path))?;
        self.finished = true;
        Ok(std::mem::take(&mut self.path))
    }
}

/// Where an unfinished episode is written.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}

/// An episode file opened for reading: metadata and frame offsets are read
/// at once, frames on demand.
pub struct EpisodeReader {
    path: PathBuf,
    file: File,
    /// The episode's metadata.
    pub meta: EpisodeMeta,
    offsets: Vec<u64>,
    footer_start: u64,
    buf: Vec<u8>,
}

impl EpisodeReader {
    /// Opens `path`, checking its header, footer and trailer.
    pub fn open(path: &Path) -> Result<Self, FileError> {
        let corrupt = |what: String| FileError::Corrupt {
            path: path.to_path_buf(),
            what,
        };
        let mut file = File::open(path).map_err(io(path))?;
        let len = file.metadata().map_err(io(path))?.len();
        if len < 12 + 16 {
            return Err(corrupt(format!(
                "{len} bytes, too short for an episode file"
            )));
        }
        let mut head = [0u8; 12];
        file.read_exact(&mut head).map_err(io(path))?;
        if &head[..8] != MAGIC {
            return Err(corrupt("not an episode file (bad magic)".into()));
        }
        let version = u32::from_le_bytes(head[8..12].try_into().unwrap());
        if version != VERSION {
            return Err(corrupt(format!(
                "format version {version}, this build reads {VERSION}"
            )));
        }
        let first = 12u64;
        // The trailer says where the footer is; without it the file was cut.
        let mut tail = [0u8; 16];
        file.seek(SeekFrom::Start(len - 16)).map_err(io(path))?;
        file.read_exact(&mut tail).map_err(io(path))?;
        if &tail[8..] != TRAILER {
            let at = scan_truncation(&mut file, first, len).map_err(io(path))?;
            return Err(corrupt(format!(
                "truncated: no end marker ({len} bytes); {at}"
            )));
        }
        let footer_start = u64::from_le_bytes(tail[..8].try_into().unwrap());
        if footer_start < first || footer_start + 20 > len - 16 {
            return Err(corrupt(format!(
                "footer offset {footer_start} outside the file"
            )));
        }
        let mut footer = vec![0u8; (len - 16 - footer_start) as usize];
        file.seek(SeekFrom::Start(footer_start)).map_err(io(path))?;
        file.read_exact(&mut footer).map_err(io(path))?;
        let body = footer.len() - 4;
        let crc = u32::from_le_bytes(footer[body..].try_into().unwrap());
        if &footer[..8] != FOOTER || crc32fast::hash(&footer[..body]) != crc {
            return Err(corrupt(format!(
                "footer at byte {footer_start} is damaged (checksum mismatch)"
            )));
        }
        let meta_len = u32::from_le_bytes(footer[8..12].try_into().unwrap()) as usize;
        if 12 + meta_len + 4 > body {
            return Err(corrupt(format!(
                "footer declares {meta_len} bytes of metadata, has {}",
                body - 12
            )));
        }
        let meta: EpisodeMeta = serde_json::from_slice(&footer[12..12 + meta_len])
            .map_err(|e| corrupt(format!("metadata: {e}")))?;
        // Decoding sizes its buffers by the image size: a damaged (or
        // hostile) header must not ask for gigabytes.
        if !(1..=MAX_SIDE).contains(&meta.width) || !(1..=MAX_SIDE).contains(&meta.height) {
            return Err(corrupt(format!(
                "metadata: image size {}x{} outside 1..={MAX_SIDE} pixels a side",
                meta.width, meta.height
            )));
        }
        let list = 12 + meta_len;
        let n = u32::from_le_bytes(footer[list..list + 4].try_into().unwrap()) as usize;
        if list + 4 + 8 * n != body {
            return Err(corrupt(format!(
                "footer lists {n} frames but has room for {}",
                (body - list - 4) / 8
            )));
        }
        let offsets: Vec<u64> = (0..n)
            .map(|i| {
                let o = list + 4 + 8 * i;
                u64::from_le_bytes(footer[o..o + 8].try_into().unwrap())
            })
            .collect();
        if offsets.windows(2).any(|w| w[1] <= w[0])
            || offsets.first().is_some_and(|&o| o != first)
            || offsets.last().is_some_and(|&o| o + 8 > footer_start)
        {
            return Err(corrupt("frame offsets out of order".into()));
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            meta,
            offsets,
            footer_start,
            buf: Vec::new(),
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Whether the episode has no frames.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// Byte offset of frame `i`'s record.
    pub fn offset(&self, i: usize) -> u64 {
        self.offsets[i]
    }

    /// The raw, checksum-verified payload of frame `i`.
    pub fn payload(&mut self, i: usize) -> Result<&[u8], FileError> {
        let start = self.offsets[i];
        let end = self
            .offsets
            .get(i + 1)
            .copied()
            .unwrap_or(self.footer_start);
        let corrupt = |what: String| FileError::Corrupt {
            path: self.path.clone(),
            what,
        };
        self.buf.resize((end - start) as usize, 0);
        self.file
            .seek(SeekFrom::Start(start))
            .map_err(io(&self.path))?;
        self.file
            .read_exact(&mut self.buf)
            .map_err(io(&self.path))?;
        let len = u32::from_le_bytes(self.buf[..4].try_into().unwrap()) as usize;
        let crc = u32::from_le_bytes(self.buf[4..8].try_into().unwrap());
        if len + 8 != self.buf.len() {
            return Err(corrupt(format!(
                "frame {i} at byte {start}: record says {len} bytes, the footer leaves {}",
                self.buf.len().saturating_sub(8)
            )));
        }
        if crc32fast::hash(&self.buf[8..]) != crc {
            return Err(corrupt(format!(
                "frame {i} at byte {start}: checksum mismatch"
            )));
        }
        Ok(&self.buf[8..])
    }

    /// Frame `i`, decoded.
    pub fn frame(&mut self, i: usize) -> Result<Frame, FileError> {
        let (w, h) = (self.meta.width, self.meta.height);
        let offset = self.offsets[i];
        let path = self.path.clone();
        let payload = self.payload(i)?;
        decode(payload, w, h).map_err(|source| FileError::Frame {
            path,
            index: i,
            offset,
            source,
        })
    }
}

/// Walks the records of a file without a footer and says where they stop.
fn scan_truncation(file: &mut File, first: u64, len: u64) -> std::io::Result<String> {
    let mut at = first;
    let mut i = 0usize;
    let mut head = [0u8; 8];
    loop {
        if at + 8 > len {
            return Ok(format!(
                "{i} whole frames, then {} stray bytes at byte {at}",
                len - at
            ));
        }
        file.seek(SeekFrom::Start(at))?;
        file.read_exact(&mut head)?;
        if head == FOOTER[..] {
            return Ok(format!("{i} whole frames, footer cut at byte {at}"));
        }
        let n = u32::from_le_bytes(head[..4].try_into().unwrap()) as u64;
        if at + 8 + n > len {
            return Ok(format!(
                "frame {i} at byte {at} declares {n} bytes, only {} remain",
                len - at - 8
            ));
        }
        at += 8 + n;
        i += 1;
    }
}
