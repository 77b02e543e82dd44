//! Output of a run: every file the program writes.
//!
//! * [`results`]: `stress_strain.csv`, `cracks.csv` and the stress–strain plot;
//! * [`ae_files`] and [`ae_plots`]: the AE catalogue's CSV files and plots;
//! * [`sensor_files`]: `hits.csv`, `located.csv`, the resolution map (CSV and PNG);
//! * [`mod@mcap`]: the MCAP logger for Foxglove, with the Foxglove JSON message types in
//!   [`foxglove`] (the official SDK's types) and the `--live` WebSocket server in [`live`]; see
//!   `src/output/FOXGLOVE.md` for how to view a file or a running test;
//! * [`files`]: the error type and the atomic write (temporary file in the same folder, renamed).
//! * [`report`]: `report.md` and the self-contained `report.html` of a run folder (tests against
//!   the lab, the strength envelope both ways, the plots of all pressures, the paper's values).
//! * [`run_files`]: a run folder from the run layer's results: the CSV catalogues,
//!   `summary.json`, the plots and the four-pressure table; [`mcap_observer`]: the MCAP writer as
//!   an observer of the test; [`stream`]: `stress_strain.csv` and `cracks.csv` streamed while
//!   the test runs (flushed every 2 s), replaced by the final files when it ends.
//! * [`vtk`]: the ParaView files (`--vtk`): particles, cracks and membrane as `.vtu` frames
//!   with `.pvd` collections, written by an observer of the test.
//!
//! This layer takes plain data (catalogues, slices of positions, radii, glyph structs) and knows
//! nothing of the engine except in [`mcap_observer`], [`stream`] and [`vtk`], which read it; `ae` and `sensors` write no
//! files. Output reads every layer; only the run layer and the CLI import it.

pub mod ae_files;
pub mod ae_plots;
pub mod files;
pub mod foxglove;
pub mod live;
pub mod mcap;
pub mod sensor_files;
pub mod stream;
pub mod tradeoff_plot;
pub mod vtk;

pub use self::files::OutputError;
pub use self::foxglove::LogLevel;
pub use self::mcap::{
    CrackGlyph, EventGlyph, LocatedGlyph, McapError, McapLogger, McapOptions, McapSummary,
    ParticleView, SensorGlyph, TestState,
};
pub mod mcap_observer;
pub mod report;
pub mod results;
pub mod run_files;

pub use mcap_observer::{McapFile, McapObserver};
pub use vtk::{VtkFiles, VtkObserver};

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
