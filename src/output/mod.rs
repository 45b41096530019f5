//! Output files: JSON figures and PNG plots, written atomically (to a temporary file in the same
//! folder, then renamed), so an interrupted run never leaves a half-written output.
//!
//! Plots use plotters' bitmap backend with the DejaVu Sans font embedded from the `dejavu`
//! crate: no system font is needed.

mod plots;

use std::io::Write;
use std::path::{Path, PathBuf};

pub use plots::{plot_links, plot_moving, plot_paths, plot_robot, plot_static, RobotSeries};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// Writing a file failed. Check that the output folder is writable.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Drawing a plot failed.
    #[error("cannot draw {path}: {message}")]
    Plot {
        /// The file.
        path: PathBuf,
        /// What plotters said.
        message: String,
    },
}

fn tmp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Keep the extension last: plotters picks the image format from it.
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp{ext}", std::process::id()))
}

/// Writes `bytes` to `path` atomically.
///
/// # Errors
/// [`OutputError::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = tmp_path(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Serialises `value` as pretty JSON to `path`, atomically.
///
/// # Errors
/// [`OutputError::Io`].
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), OutputError> {
    let mut text = serde_json::to_vec_pretty(value).map_err(|e| OutputError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push(b'\n');
    write_atomic(path, &text)
}

/// Renders with `draw` into a PNG at a temporary path and renames it to `path`.
pub(crate) fn png_atomic(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), OutputError> {
    plots::register_fonts();
    let tmp = tmp_path(path);
    match draw(&tmp) {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        }),
        Err(message) => {
            let _ = std::fs::remove_file(&tmp);
            Err(OutputError::Plot {
                path: path.to_path_buf(),
                message,
            })
        }
    }
}
