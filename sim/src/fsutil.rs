//! File writing that never leaves a half-written file behind: long jobs can
//! be killed at any moment.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path`, syncs it, then renames
/// it over `path`. On failure (a full disk, say) the temporary file is
/// removed and `path` is as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        // A full disk must not keep the space the failed copy took.
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Writes `frames` as a looping GIF to `path` (atomically, as
/// [`write_atomic`]): each frame shown `frame_ms`, the last `last_ms` (a
/// video's ending can hold while the rest plays at its own pace).
pub fn write_gif(
    path: &Path,
    frames: &[image::RgbaImage],
    frame_ms: u32,
    last_ms: u32,
) -> std::io::Result<()> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 20);
        enc.set_repeat(Repeat::Infinite)
            .map_err(std::io::Error::other)?;
        for (k, f) in frames.iter().enumerate() {
            let ms = if k + 1 == frames.len() {
                last_ms
            } else {
                frame_ms
            };
            enc.encode_frame(image::Frame::from_parts(
                f.clone(),
                0,
                0,
                image::Delay::from_numer_denom_ms(ms, 1),
            ))
            .map_err(std::io::Error::other)?;
        }
    }
    write_atomic(path, &bytes)
}

/// Writes `img` as a PNG to `path` (atomically, as [`write_atomic`]).
pub fn write_png<P>(
    path: &Path,
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
) -> std::io::Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(std::io::Error::other)?;
    write_atomic(path, &bytes)
}
