//! What every writer in `output` shares: its error type and the atomic write of a file drawn by a
//! library that wants a path (plotters), next to [`crate::output::results::write_atomic`] for bytes.

use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the output layer. Messages name the file.
#[derive(Debug, Error)]
pub enum OutputError {
    /// The cause is in the message and not a `source()`: a chain printer (`{:#}` of anyhow, as
    /// the CLI prints errors) would print it twice.
    #[error("cannot write {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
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
        move |cause| OutputError::Io {
            path: path.display().to_string(),
            cause,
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

/// A CSV file's text written by `csv::Writer` from fields the caller formats: the number formats
/// are each file's own (`{:.6}`, `{:e}`, ...), so the files stay as they were. The crate would
/// quote a field holding a comma, a quote or a line break; none written today can (numbers, fixed
/// words, and sensor ids, which the array file refuses with any of `,;:"` or a line break). Rows
/// end in `\n`.
pub(crate) struct CsvText(csv::Writer<Vec<u8>>);

impl CsvText {
    /// A file that starts with `preamble` (written as it is: e.g. a `#` comment line ending in
    /// `\n`, or nothing) and then the header `header` (the column names, comma-separated).
    pub(crate) fn new(preamble: &str, header: &str) -> CsvText {
        let mut t = CsvText(csv::Writer::from_writer(preamble.as_bytes().to_vec()));
        t.row(header.split(','));
        t
    }

    /// One row.
    pub(crate) fn row<I, T>(&mut self, fields: I)
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        // writing into memory: the only error csv::Writer can meet is one of its writer's
        self.0
            .write_record(fields)
            .expect("a CSV row written into memory");
    }

    /// The text.
    pub(crate) fn finish(self) -> String {
        let bytes = self
            .0
            .into_inner()
            .unwrap_or_else(|_| unreachable!("flushing into memory cannot fail"));
        String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
    }
}

/// One CSV row (with its `\n`) as bytes, written by `csv::Writer` from the caller's fields, for a
/// file written row by row. A streamed file writes each row whole (`write_all` of these bytes into
/// its `BufWriter`, which never splits a write smaller than its buffer), so a run killed between
/// two flushes leaves whole rows; `csv::Writer` over the file would fill its buffer byte by byte
/// and flush half a row.
pub(crate) fn csv_line<I, T>(fields: I) -> Vec<u8>
where
    I: IntoIterator<Item = T>,
    T: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .buffer_capacity(256)
        .from_writer(Vec::with_capacity(256));
    w.write_record(fields)
        .expect("a CSV row written into memory");
    w.into_inner()
        .unwrap_or_else(|_| unreachable!("flushing into memory cannot fail"))
}
