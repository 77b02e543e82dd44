//! What every writer in `output` shares: its error type and the atomic write of a file drawn by a
//! library that wants a path (plotters), next to [`crate::output::results::write_atomic`] for bytes.

use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the output layer. Messages name the file.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot draw plot {path}: {message}")]
    Plot { path: String, message: String },
    /// The data to plot was rejected (e.g. a bad histogram bin width).
    #[error(transparent)]
    Ae(#[from] crate::ae::AeError),
    /// The MCAP logger met an error during the run; the file was not finished.
    #[error("writing {path} failed: {message}")]
    Mcap { path: String, message: String },
    #[error(transparent)]
    McapLog(#[from] crate::output::McapError),
    /// A ParaView file could not be encoded (`path` names it).
    #[error("cannot write {path}: {message}")]
    Vtk { path: String, message: String },
    #[error("cannot encode {what}: {message}")]
    Encode { what: &'static str, message: String },
    /// A file or folder a report reads is missing or malformed (`path` names it).
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
}

impl OutputError {
    pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
        move |source| OutputError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

/// [`crate::output::results::write_atomic`] with the error naming the file.
pub(crate) fn save(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    crate::output::results::write_atomic(path, bytes).map_err(OutputError::io(path))
}

/// The temporary file of `path`: same folder, `<stem>.tmp.<ext>`, so that a writer choosing its
/// format by extension (plotters' bitmap backend) writes the same format.
fn tmp_path(path: &Path) -> PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("out");
    let name = match path.extension().and_then(|e| e.to_str()) {
        Some(ext) => format!("{stem}.tmp.{ext}"),
        None => format!("{stem}.tmp"),
    };
    path.with_file_name(name)
}

/// Atomic write of a file that `draw` writes itself, given a path: `draw` writes a temporary file
/// in the same folder, which is then renamed to `path` (removed if `draw` fails). `draw`'s error
/// message becomes an [`OutputError::Plot`].
pub(crate) fn draw_atomic(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), OutputError> {
    let tmp = tmp_path(path);
    if let Err(message) = draw(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(OutputError::Plot {
            path: path.display().to_string(),
            message,
        });
    }
    std::fs::rename(&tmp, path).map_err(OutputError::io(path))
}
