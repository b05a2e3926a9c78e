//! Plots (PNG): error against run time, one line per case and scheme.

use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::Path;

/// One line of the error-vs-runtime plot: label and (wall_s, error) points.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (wall time in s, error) points.
    pub points: Vec<(f64, f64)>,
}

/// Draws a log-log plot of error against wall time into `path`.
pub fn error_vs_runtime(path: &Path, title: &str, series: &[Series]) -> Result<()> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().cloned())
        .filter(|(t, e)| *t > 0.0 && *e > 0.0 && t.is_finite() && e.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (no positive errors and run times)",
            path.display()
        )));
    }
    let (mut t0, mut t1, mut e0, mut e1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (t, e) in &pts {
        t0 = t0.min(*t);
        t1 = t1.max(*t);
        e0 = e0.min(*e);
        e1 = e1.max(*e);
    }
    let (t0, t1) = (t0 / 2.0, t1 * 2.0);
    let (e0, e1) = (e0 / 2.0, e1 * 2.0);
    let err = |e: Box<dyn std::error::Error>| Error::io(path, e);
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((t0..t1).log_scale(), (e0..e1).log_scale())
        .map_err(|e| err(Box::new(e)))?;
    chart
        .configure_mesh()
        .x_desc("wall time (s)")
        .y_desc("error")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|e| err(Box::new(e)))?;
    for (i, s) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let mut p: Vec<(f64, f64)> = s
            .points
            .iter()
            .cloned()
            .filter(|(t, e)| *t > 0.0 && *e > 0.0)
            .collect();
        p.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
        chart
            .draw_series(LineSeries::new(p.clone(), colour.stroke_width(2)))
            .map_err(|e| err(Box::new(e)))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(p.into_iter().map(|q| Circle::new(q, 4, colour.filled())))
            .map_err(|e| err(Box::new(e)))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(Box::new(e)))?;
    root.present().map_err(|e| err(Box::new(e)))?;
    Ok(())
}
