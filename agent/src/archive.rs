//! Tensor archives (`.ot`: checkpoints, embedding caches, backbone
//! weights) read without trusting them. libtorch's reader believes the
//! sizes and offsets inside a file: a damaged one can make it allocate what
//! a length field says or abort the process. So the archive is first walked
//! in Rust — a whole zip, every member read to its end and its CRC-32
//! checked, no member marked as a directory (a bit no CRC covers, which
//! makes libtorch read a member as empty) — and only a file that passes
//! goes to libtorch. What libtorch then reads is what a writer wrote.

use std::io::BufReader;
use std::path::Path;

use tch::Tensor;

/// Why an archive was refused (said in words; the caller names the file).
pub type Refusal = String;

/// Checks that `path` is a whole, undamaged zip archive (what libtorch's
/// `save_multi` and `torch.save` write), returning a reason when it is not.
pub fn verify(path: &Path) -> Result<(), Refusal> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let len = file
        .metadata()
        .map_err(|e| format!("cannot stat: {e}"))?
        .len();
    let mut zip = zip::ZipArchive::new(BufReader::new(file))
        .map_err(|e| format!("not a whole tensor archive ({e})"))?;
    let mut raw = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    for i in 0..zip.len() {
        let mut member = zip
            .by_index(i)
            .map_err(|e| format!("member {i} of the archive: {e}"))?;
        let name = member.name().to_string();
        // libtorch's zip reader (miniz) takes a member whose directory bit
        // is set for a directory and reads nothing from it, without an
        // error: the tensor behind it would then hold garbage. No CRC
        // covers these attributes, so they are checked here.
        let attrs = external_attributes(&mut raw, member.central_header_start())
            .map_err(|e| format!("member '{name}': {e}"))?;
        if name.ends_with('/') || attrs & DIRECTORY != 0 || (attrs >> 16) & 0o170000 == 0o040000 {
            return Err(format!("member '{name}' is marked as a directory"));
        }
        if member.size() > len || member.compressed_size() > len {
            return Err(format!(
                "member '{name}' claims {} bytes in a {len}-byte file",
                member.size()
            ));
        }
        std::io::copy(&mut member, &mut std::io::sink())
            .map_err(|e| format!("member '{name}' is damaged ({e})"))?;
    }
    Ok(())
}

/// The MS-DOS directory bit of a zip member's external attributes.
const DIRECTORY: u32 = 0x10;

/// The external attributes of the member whose central directory header
/// starts at `at` (bytes 38..42 of the header).
fn external_attributes(raw: &mut std::fs::File, at: u64) -> std::io::Result<u32> {
    use std::io::{Read, Seek, SeekFrom};
    let mut b = [0u8; 4];
    raw.seek(SeekFrom::Start(at + 38))?;
    raw.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

/// Reads the named tensors of `path` after [`verify`]ing it. A
/// `.safetensors` file is read by tch's own (Rust) parser, which checks its
/// header against the file's length.
pub fn load(path: &Path) -> Result<Vec<(String, Tensor)>, Refusal> {
    let safetensors = path.extension().is_some_and(|e| e == "safetensors");
    if !safetensors {
        verify(path)?;
    }
    Tensor::load_multi(path).map_err(|e| format!("cannot read ({e})"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn saved(dir: &Path) -> std::path::PathBuf {
        let p = dir.join("t.ot");
        let t = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]);
        Tensor::save_multi(&[("a", &t)], &p).unwrap();
        p
    }

    #[test]
    fn a_written_archive_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = saved(dir.path());
        let named = load(&p).unwrap();
        assert_eq!(named.len(), 1);
        assert_eq!(named[0].0, "a");
    }

    #[test]
    fn a_flipped_byte_is_refused_or_harmless_and_every_cut_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = saved(dir.path());
        let good = std::fs::read(&p).unwrap();
        let bad = dir.path().join("bad.ot");
        let want = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]);
        let mut refused = 0;
        for at in 0..good.len() {
            let mut b = good.clone();
            b[at] ^= 0x5a;
            std::fs::write(&bad, &b).unwrap();
            if verify(&bad).is_err() {
                refused += 1;
            } else if let Ok(named) = Tensor::load_multi(&bad) {
                // Bytes no checksum covers (padding, timestamps, the
                // archive's own name) may change; the values may not.
                assert!(named.iter().all(|(_, t)| t.equal(&want)), "byte {at}");
            }
        }
        assert!(refused > 0);
        for cut in [0, 1, good.len() / 2, good.len() - 1] {
            std::fs::write(&bad, &good[..cut]).unwrap();
            assert!(verify(&bad).is_err(), "cut at {cut}");
        }
    }
}
