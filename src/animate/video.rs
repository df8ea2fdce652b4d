//! Encoding the frames of a retroanimation as a video with ffmpeg (when it is on `PATH`): the
//! PNG frames go to ffmpeg's standard input (an argument list, no shell), ffmpeg writes a
//! temporary file beside the target, and relic renames it into place once ffmpeg succeeded.

use super::AnimateError;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The video formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoFormat {
    /// H.264 in MP4 (yuv420p, so that common players open it).
    Mp4,
    /// An animated GIF with a palette made from the frames.
    Gif,
}

impl VideoFormat {
    /// The format of a file name ending in `.mp4` or `.gif` (any case).
    pub fn from_path(p: &Path) -> Option<VideoFormat> {
        match p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("mp4") => Some(VideoFormat::Mp4),
            Some("gif") => Some(VideoFormat::Gif),
            _ => None,
        }
    }
}

/// ffmpeg on `PATH`, if it is there.
pub fn ffmpeg() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("ffmpeg")).find(|p| p.is_file())
}

/// Encodes `frames` (PNG bytes, in order) at `fps` frames per second into `out` with `ffmpeg`.
pub fn encode(
    ffmpeg: &Path,
    frames: &[Vec<u8>],
    fps: f64,
    format: VideoFormat,
    out: &Path,
) -> Result<(), AnimateError> {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = out.with_file_name(format!(".{name}.relic-tmp"));
    let mut args: Vec<String> = ["-hide_banner", "-loglevel", "error", "-nostdin", "-y", "-f", "image2pipe"]
        .map(String::from)
        .to_vec();
    args.extend([
        "-framerate".into(),
        format!("{fps}"),
        "-c:v".into(),
        "png".into(),
        "-i".into(),
        "pipe:0".into(),
    ]);
    match format {
        VideoFormat::Mp4 => args.extend(
            [
                "-c:v",
                "libx264",
                "-pix_fmt",
                "yuv420p",
                "-vf",
                "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                "-movflags",
                "+faststart",
                "-f",
                "mp4",
            ]
            .map(String::from),
        ),
        VideoFormat::Gif => args.extend(
            ["-vf", "split[a][b];[a]palettegen[p];[b][p]paletteuse", "-loop", "0", "-f", "gif"]
                .map(String::from),
        ),
    }
    let fail = |m: String| {
        let _ = std::fs::remove_file(&tmp);
        AnimateError::Encoder(m)
    };
    let mut child = Command::new(ffmpeg)
        .args(&args)
        .arg(&tmp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| AnimateError::Encoder(format!("cannot run {}: {e}", ffmpeg.display())))?;
    let mut stderr = child.stderr.take();
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = stderr.as_mut() {
            let _ = std::io::Read::read_to_string(e, &mut s);
        }
        s
    });
    let mut written = Ok(());
    if let Some(mut stdin) = child.stdin.take() {
        for f in frames {
            if let Err(e) = stdin.write_all(f) {
                written = Err(e);
                break;
            }
        }
    }
    let status = child.wait().map_err(|e| fail(format!("ffmpeg: {e}")))?;
    let messages = errors.join().unwrap_or_default();
    if !status.success() || written.is_err() {
        return Err(fail(format!("ffmpeg failed ({status}): {}", messages.trim())));
    }
    let f = std::fs::File::open(&tmp).map_err(|e| fail(format!("{}: {e}", tmp.display())))?;
    f.sync_all().map_err(|e| fail(format!("{}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, out).map_err(|e| fail(format!("{}: {e}", out.display())))?;
    Ok(())
}
