//! PNG plots of an AE catalogue (plotters, bitmap backend, embedded DejaVu font): the paper's
//! Figs. 16, 17 and 9. Each file is written atomically.

use super::files::{draw_atomic, OutputError};
use crate::ae::stats::{cracks_per_event, cumulative_fraction_vs_strain, magnitude_histogram};
use crate::ae::AeEvent;
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (800, 560);

pub(crate) fn register_font() {
    crate::output::fonts();
}

/// The magnitude histogram (paper Fig. 16's analog): the physical 3D Mw (blue) and, beside it,
/// the magnitude a unit-thickness 2D model would give the same events (orange,
/// [`crate::ae::moment::moment_magnitude_2d`]), with the paper's reported range shaded.
pub fn plot_magnitude_histogram(
    path: &Path,
    events: &[AeEvent],
    bin_width: f64,
    title: &str,
) -> Result<(), OutputError> {
    register_font();
    let finite = |f: fn(&AeEvent) -> f64| -> Vec<f64> {
        events.iter().map(f).filter(|m| m.is_finite()).collect()
    };
    let bins = magnitude_histogram(&finite(|e| e.mw), bin_width)?;
    let bins2 = magnitude_histogram(&finite(|e| e.mw_2d), bin_width)?;
    let lo = bins
        .iter()
        .chain(&bins2)
        .map(|b| b.lower)
        .fold(PAPER_MW_RANGE.0, f64::min);
    let hi = bins
        .iter()
        .chain(&bins2)
        .map(|b| b.upper)
        .fold(PAPER_MW_RANGE.1, f64::max);
    let (x0, x1) = (lo - bin_width, hi + bin_width);
    let ymax = bins
        .iter()
        .chain(&bins2)
        .map(|b| b.count)
        .max()
        .unwrap_or(1)
        .max(1) as f64
        * 1.15;
    draw_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, SIZE).into_drawing_area();
        (|| -> Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 24))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, 0.0..ymax)?;
            chart
                .configure_mesh()
                .x_desc("moment magnitude")
                .y_desc("events")
                .y_label_formatter(&|y| format!("{y:.0}"))
                .draw()?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(PAPER_MW_RANGE.0, 0.0), (PAPER_MW_RANGE.1, ymax)],
                    BLACK.mix(0.08).filled(),
                )))?
                .label("paper (2D PFC), Fig. 16: −6 … −4.5")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], BLACK.mix(0.2).filled())
                });
            for (set, colour, label) in [
                (&bins, BLUE, "3D Mw (physical)"),
                (
                    &bins2,
                    RGBColor(230, 120, 0),
                    "2D-equivalent Mw (unit thickness)",
                ),
            ] {
                chart
                    .draw_series(set.iter().map(|b| {
                        Rectangle::new(
                            [(b.lower, 0.0), (b.upper, b.count as f64)],
                            colour.mix(0.5).filled(),
                        )
                    }))?
                    .label(label)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.mix(0.5).filled())
                    });
                chart.draw_series(set.iter().map(|b| {
                    Rectangle::new(
                        [(b.lower, 0.0), (b.upper, b.count as f64)],
                        BLACK.stroke_width(1),
                    )
                }))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()?;
            root.present()?;
            Ok(())
        })()
        .map_err(|e| e.to_string())
    })
}

/// The magnitude range the paper reports (Fig. 16, section 3.3): −6 … −4.5.
pub const PAPER_MW_RANGE: (f64, f64) = (-6.0, -4.5);

/// Number of events against the number of cracks per event (paper Fig. 17), log count axis.
pub fn plot_cracks_per_event(
    path: &Path,
    events: &[AeEvent],
    title: &str,
) -> Result<(), OutputError> {
    register_font();
    let h = cracks_per_event(events);
    let nmax = h.len().max(1) as f64;
    let ymax = h.iter().map(|b| b.n_events).max().unwrap_or(1).max(1) as f64 * 2.0;
    draw_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, SIZE).into_drawing_area();
        (|| -> Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 24))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(0.5..nmax + 0.5, (0.5..ymax).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("microcracks per event")
                .y_desc("events")
                .x_label_formatter(&|x| {
                    // integer counts only: no labels at the half-way ticks
                    if (x - x.round()).abs() < 1e-9 {
                        format!("{}", x.round())
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&|y| format!("{y:.0}"))
                .draw()?;
            chart.draw_series(h.iter().filter(|b| b.n_events > 0).map(|b| {
                let x = b.n_cracks as f64;
                Rectangle::new(
                    [(x - 0.4, 0.5), (x + 0.4, b.n_events as f64)],
                    RED.mix(0.6).filled(),
                )
            }))?;
            root.present()?;
            Ok(())
        })()
        .map_err(|e| e.to_string())
    })
}

/// Cumulative fraction of AE events against axial strain, with the stress on a second axis
/// (paper Fig. 9). `stress_strain`: `(axial strain \[-\], stress \[Pa\])` of the run. Strain is drawn
/// in %, stress in MPa.
pub fn plot_cumulative_ae(
    path: &Path,
    events: &[AeEvent],
    stress_strain: &[(f64, f64)],
    title: &str,
) -> Result<(), OutputError> {
    register_font();
    let cum = cumulative_fraction_vs_strain(events);
    let xmax = stress_strain
        .iter()
        .map(|p| p.0)
        .chain(cum.iter().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1e-6)
        * 100.0;
    let smax = stress_strain
        .iter()
        .map(|p| p.1 / 1e6)
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.1;
    draw_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, SIZE).into_drawing_area();
        (|| -> Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 24))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .right_y_label_area_size(60)
                .build_cartesian_2d(0.0..xmax, 0.0..1.05)?
                .set_secondary_coord(0.0..xmax, 0.0..smax);
            chart
                .configure_mesh()
                .x_desc("axial strain [%]")
                .y_desc("cumulative AE fraction")
                .draw()?;
            chart
                .configure_secondary_axes()
                .y_desc("stress [MPa]")
                .draw()?;
            // Step curve of the cumulative fraction.
            let mut pts = vec![(0.0, 0.0)];
            let mut last = 0.0;
            for &(s, f) in &cum {
                pts.push((s * 100.0, last));
                pts.push((s * 100.0, f));
                last = f;
            }
            pts.push((xmax, last));
            chart
                .draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))?
                .label("cumulative AE events")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
            chart
                .draw_secondary_series(LineSeries::new(
                    stress_strain.iter().map(|&(e, s)| (e * 100.0, s / 1e6)),
                    RED.stroke_width(2),
                ))?
                .label("stress")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()?;
            root.present()?;
            Ok(())
        })()
        .map_err(|e| e.to_string())
    })
}
