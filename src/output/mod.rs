//! Output of a run: every file a run writes is written here, from data the other layers hand
//! over. The run folder ([`run_files`]: CSV catalogues, `summary.json`, the four-pressure table,
//! plots), the MCAP logger for Foxglove ([`mcap`], with the Foxglove JSON message types in
//! [`foxglove`] and the test's observer in [`mcap_observer`]; see `src/output/FOXGLOVE.md` for how
//! to view a file). Files are written to a temporary name and renamed
//! ([`results::write_atomic`]), so a folder never holds a half-written file under its final name.
//!
//! Output reads every layer; no layer below imports it.

pub mod foxglove;
pub mod mcap;

pub use self::foxglove::LogLevel;
pub use self::mcap::{
    write_demo, CrackGlyph, EventGlyph, LocatedGlyph, McapError, McapLogger, McapOptions,
    McapSummary, ParticleView, SensorGlyph, TestState,
};
pub mod mcap_observer;
pub mod results;
pub mod run_files;

pub use mcap_observer::{McapFile, McapObserver};

/// A file of the run could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("writing {path} failed: {message}")]
    Mcap {
        path: std::path::PathBuf,
        message: String,
    },
    #[error(transparent)]
    McapLog(#[from] McapError),
    #[error("cannot draw {path}: {message}")]
    Plot {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("cannot encode {what}: {message}")]
    Encode { what: &'static str, message: String },
}

/// Register the embedded DejaVu Sans as plotters' "sans-serif" (ab_glyph does no system font
/// lookup); every plot calls this first.
pub fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}
