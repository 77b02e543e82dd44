//! Streamed run files: `stress_strain.csv` and `cracks.csv` written row by row while a test runs
//! (each row made by `csv::Writer` and written whole)
//! and flushed at least every [`FLUSH_EVERY_S`] seconds, so that a run killed outright (SIGKILL,
//! the out-of-memory killer) leaves readable CSV files up to the last flush (flushed to the
//! operating system, not synced to the disk: a power cut may lose what it had not written). The
//! rows are those of the final files ([`super::results::stress_strain_row`], [`super::results::crack_row`]); the final
//! writer replaces both files atomically at the end of the test, when the cracks' AE event ids
//! (empty while streaming) are known.

use super::files::{csv_line, OutputError};
use super::results::{crack_row, stress_strain_row, CRACKS_HEADER, STRESS_STRAIN_HEADER};
use crate::engine::Engine;
use crate::procedure::triaxial::{CrackRow, Record};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The longest time between two flushes of the streamed files \[s\].
pub const FLUSH_EVERY_S: f64 = 2.0;

/// The two streamed files of one test.
pub struct StreamFiles {
    stress_strain: (PathBuf, BufWriter<File>),
    cracks: (PathBuf, BufWriter<File>),
    n_cracks: usize,
    last_flush: Instant,
    /// The first write error (the run reports it when the test ends).
    error: Option<OutputError>,
}

/// A streamed file, its header written and flushed. Rows go in whole (`files::csv_line`).
fn open(path: PathBuf, header: &str) -> Result<(PathBuf, BufWriter<File>), OutputError> {
    let f = File::create(&path).map_err(OutputError::io(&path))?;
    let mut w = BufWriter::new(f);
    w.write_all(&csv_line(header.split(',')))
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

    /// Start both files for a test resumed from a checkpoint: written afresh with the records and
    /// cracks the test had then (what a killed run streamed after the checkpoint is streamed again,
    /// and a file rewritten by a graceful stop, with its event ids, is streamed as before).
    pub fn resume(
        dir: &Path,
        records: &[Record],
        cracks: &[CrackRow],
    ) -> Result<StreamFiles, OutputError> {
        let mut f = StreamFiles::create(dir)?;
        records
            .iter()
            .for_each(|r| f.write(0, stress_strain_row(r)));
        cracks.iter().for_each(|c| f.push_crack(c));
        f.flush_now()?;
        Ok(f)
    }

    /// Flush both files now (a checkpoint: what it holds is on the disk's way too); the first
    /// write error, if any.
    pub fn flush_now(&mut self) -> Result<(), OutputError> {
        self.flush();
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn write<const N: usize>(&mut self, which: usize, row: [String; N]) {
        if self.error.is_some() {
            return;
        }
        let (path, w) = if which == 0 {
            (&self.stress_strain.0, &mut self.stress_strain.1)
        } else {
            (&self.cracks.0, &mut self.cracks.1)
        };
        if let Err(e) = w.write_all(&csv_line(&row)) {
            self.error = Some(OutputError::io(path)(e));
        }
    }

    /// One crack row (its id the next one).
    fn push_crack(&mut self, c: &CrackRow) {
        let row = crack_row(self.n_cracks, c, None);
        self.write(1, row);
        self.n_cracks += 1;
    }

    /// The cracks of the step just taken (at axial strain `strain`).
    pub fn on_step(&mut self, e: &Engine, strain: f64) {
        for c in e.cracks() {
            self.push_crack(&CrackRow {
                crack: *c,
                axial_strain: strain,
            });
        }
        // cracks come in consolidation too, where there are no records
        if !e.cracks().is_empty() && self.last_flush.elapsed().as_secs_f64() >= FLUSH_EVERY_S {
            self.flush();
        }
    }

    /// One record of the loading stage; flushes both files when the last flush is older than
    /// [`FLUSH_EVERY_S`].
    pub fn on_record(&mut self, r: &Record) {
        self.write(0, stress_strain_row(r));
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
        self.flush_now()
    }
}
