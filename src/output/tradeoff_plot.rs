//! `tradeoff.png`: wall time against error, one point per run of the speed/accuracy study, the
//! Pareto front (no other run both faster and more accurate) drawn as a line.

use super::ae_plots::register_font;
use super::files::{draw_atomic, OutputError};
use plotters::prelude::*;
use std::path::Path;

/// `pts`: (wall time [s], error [%], label); `front`: which of them are on the Pareto front.
pub fn plot(path: &Path, pts: &[(f64, f64, String)], front: &[bool]) -> Result<(), OutputError> {
    register_font();
    let tmax = pts.iter().map(|p| p.0).fold(1.0f64, f64::max) * 1.1;
    let emax = pts.iter().map(|p| p.1).fold(1.0f64, f64::max) * 1.15;
    let mut on: Vec<(f64, f64)> = pts
        .iter()
        .zip(front)
        .filter(|(_, &f)| f)
        .map(|(p, _)| (p.0, p.1))
        .collect();
    on.sort_by(|a, b| a.0.total_cmp(&b.0));
    draw_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (900, 600)).into_drawing_area();
        (|| -> Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption("speed against accuracy", ("sans-serif", 24))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..tmax, 0.0..emax)?;
            chart
                .configure_mesh()
                .x_desc("wall time of the test [s]")
                .y_desc("larger of the q_peak and E errors [%]")
                .draw()?;
            chart
                .draw_series(LineSeries::new(on.clone(), RED.stroke_width(2)))?
                .label("Pareto front")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            for ((t, e, label), &f) in pts.iter().zip(front) {
                let colour = if f { RED } else { BLUE };
                chart.draw_series(std::iter::once(Circle::new((*t, *e), 5, colour.filled())))?;
                chart.draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*t, *e),
                    ("sans-serif", 13).into_font(),
                )))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
            root.present()?;
            Ok(())
        })()
        .map_err(|e| e.to_string())
    })
}
