//! Streamed run files: `stress_strain.csv` and `cracks.csv` written row by row while a test runs
//! and flushed at least every [`FLUSH_EVERY_S`] seconds, so that a run killed outright (SIGKILL,
//! the out-of-memory killer) leaves readable CSV files up to the last flush (flushed to the
//! operating system, not synced to the disk: a power cut may lose what it had not written). The rows are those of the final
//! files ([`super::results::stress_strain_row`], [`super::results::crack_row`]); the final
//! writer replaces both files atomically at the end of the test, when the cracks' AE event ids
//! (empty while streaming) are known.

use super::files::OutputError;
use super::results::{crack_row, stress_strain_row, CRACKS_HEADER, STRESS_STRAIN_HEADER};
use crate::engine::Engine;
use crate::procedure::triaxial::{CrackRow, Record};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The longest time between two flushes of the streamed files \[s\].
pub const FLUSH_EVERY_S: f64 = 2.0;

/// Where the streamed files stood at a checkpoint: their lengths in bytes and the cracks written.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct StreamPosition {
    pub stress_strain_bytes: u64,
    pub cracks_bytes: u64,
    pub n_cracks: usize,
}

/// The two streamed files of one test.
pub struct StreamFiles {
    stress_strain: (PathBuf, BufWriter<File>),
    cracks: (PathBuf, BufWriter<File>),
    n_cracks: usize,
    last_flush: Instant,
    /// The first write error (the run reports it when the test ends).
    error: Option<OutputError>,
}

fn open(path: PathBuf, header: &str) -> Result<(PathBuf, BufWriter<File>), OutputError> {
    let f = File::create(&path).map_err(OutputError::io(&path))?;
    let mut w = BufWriter::new(f);
    w.write_all(header.as_bytes())
        .and_then(|_| w.flush())
        .map_err(OutputError::io(&path))?;
    Ok((path, w))
}

impl StreamFiles {
    /// Start both files in `dir` (their headers written and flushed).
    pub fn create(dir: &Path) -> Result<StreamFiles, OutputError> {
        Ok(StreamFiles {
            stress_strain: open(dir.join("stress_strain.csv"), STRESS_STRAIN_HEADER)?,
            cracks: open(dir.join("cracks.csv"), CRACKS_HEADER)?,
            n_cracks: 0,
            last_flush: Instant::now(),
            error: None,
        })
    }

    /// Go on with the files of a test resumed from a checkpoint: each cut back to its length at
    /// the checkpoint (what was streamed after it is streamed again) and appended to.
    pub fn resume(dir: &Path, at: &StreamPosition) -> Result<StreamFiles, OutputError> {
        let reopen = |name: &str, len: u64| -> Result<(PathBuf, BufWriter<File>), OutputError> {
            let path = dir.join(name);
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(OutputError::io(&path))?;
            let now = f.metadata().map_err(OutputError::io(&path))?.len();
            if now < len {
                return Err(OutputError::io(&path)(std::io::Error::other(format!(
                    "{now} bytes, shorter than the {len} it had at the checkpoint: changed since"
                ))));
            }
            f.set_len(len).map_err(OutputError::io(&path))?;
            let mut w = BufWriter::new(f);
            use std::io::Seek;
            w.seek(std::io::SeekFrom::End(0))
                .map_err(OutputError::io(&path))?;
            Ok((path, w))
        };
        Ok(StreamFiles {
            stress_strain: reopen("stress_strain.csv", at.stress_strain_bytes)?,
            cracks: reopen("cracks.csv", at.cracks_bytes)?,
            n_cracks: at.n_cracks,
            last_flush: Instant::now(),
            error: None,
        })
    }

    /// Flush both files and say where they stand (for a checkpoint).
    pub fn position(&mut self) -> Result<StreamPosition, OutputError> {
        self.flush();
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let len = |(path, w): &(PathBuf, BufWriter<File>)| -> Result<u64, OutputError> {
            Ok(w.get_ref().metadata().map_err(OutputError::io(path))?.len())
        };
        Ok(StreamPosition {
            stress_strain_bytes: len(&self.stress_strain)?,
            cracks_bytes: len(&self.cracks)?,
            n_cracks: self.n_cracks,
        })
    }

    fn write(&mut self, which: usize, line: &str) {
        if self.error.is_some() {
            return;
        }
        let (path, w) = if which == 0 {
            (&self.stress_strain.0, &mut self.stress_strain.1)
        } else {
            (&self.cracks.0, &mut self.cracks.1)
        };
        if let Err(e) = w.write_all(line.as_bytes()) {
            self.error = Some(OutputError::io(path)(e));
        }
    }

    /// The cracks of the step just taken (at axial strain `strain`).
    pub fn on_step(&mut self, e: &Engine, strain: f64) {
        for c in e.cracks() {
            let row = crack_row(
                self.n_cracks,
                &CrackRow {
                    crack: *c,
                    axial_strain: strain,
                },
                None,
            );
            self.write(1, &row);
            self.n_cracks += 1;
        }
        // cracks come in consolidation too, where there are no records
        if !e.cracks().is_empty() && self.last_flush.elapsed().as_secs_f64() >= FLUSH_EVERY_S {
            self.flush();
        }
    }

    /// One record of the loading stage; flushes both files when the last flush is older than
    /// [`FLUSH_EVERY_S`].
    pub fn on_record(&mut self, r: &Record) {
        self.write(0, &stress_strain_row(r));
        if self.last_flush.elapsed().as_secs_f64() >= FLUSH_EVERY_S {
            self.flush();
        }
    }

    fn flush(&mut self) {
        self.last_flush = Instant::now();
        for (path, w) in [&mut self.stress_strain, &mut self.cracks] {
            if let (Err(e), None) = (w.flush(), &self.error) {
                self.error = Some(OutputError::io(path)(e));
            }
        }
    }

    /// Flush and close; the first write error, if any.
    pub fn finish(mut self) -> Result<(), OutputError> {
        self.flush();
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
