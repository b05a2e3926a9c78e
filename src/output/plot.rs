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
    // the legend has a panel of its own to the right of the plot, one row a series, so
    // that it covers no data however many series there are (a full verify has about 40)
    let (plot_w, row_h) = (1000u32, 17u32);
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    let probe = BitMapBackend::new(path, (10, 10)).into_drawing_area();
    let mut text_w = 0u32;
    for s in series {
        let (w, _) = probe
            .estimate_text_size(&s.label, &font)
            .map_err(|e| err(Box::new(e)))?;
        text_w = text_w.max(w);
    }
    drop(probe);
    // line sample, gap, text, right margin
    let legend_w = 30 + text_w + 15;
    let height = 700u32.max(60 + row_h * series.len() as u32);
    let root = BitMapBackend::new(path, (plot_w + legend_w, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
    let (plot_area, legend_area) = root.split_horizontally(plot_w);
    let mut chart = ChartBuilder::on(&plot_area)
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
            .map_err(|e| err(Box::new(e)))?;
        chart
            .draw_series(p.into_iter().map(|q| Circle::new(q, 4, colour.filled())))
            .map_err(|e| err(Box::new(e)))?;
        let y = 50 + (row_h * i as u32) as i32;
        legend_area
            .draw(&PathElement::new(
                vec![(5, y), (25, y)],
                colour.stroke_width(2),
            ))
            .map_err(|e| err(Box::new(e)))?;
        legend_area
            .draw(&Text::new(s.label.clone(), (30, y - 7), font.clone()))
            .map_err(|e| err(Box::new(e)))?;
    }
    root.present().map_err(|e| err(Box::new(e)))?;
    Ok(())
}

type Err = Box<dyn std::error::Error>;

fn io_err<E: std::error::Error + 'static>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::io(path, Box::new(e) as Err)
}

fn range(vals: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        a = a.min(v);
        b = b.max(v);
    }
    if a > b {
        return None;
    }
    let w = if b > a { b - a } else { a.abs().max(1e-30) };
    Some((a - pad * w, b + pad * w))
}

/// One closed curve of a force-displacement plot.
pub struct Loop {
    /// Legend text (the frequency, say).
    pub label: String,
    /// (displacement in mm, force in kN) points in time order.
    pub points: Vec<(f64, f64)>,
}

/// Force-displacement loops, one colour per loop (the paper's Fig. 7).
pub fn loops(path: &Path, title: &str, ylabel: &str, loops: &[Loop]) -> Result<()> {
    let all = || loops.iter().flat_map(|l| l.points.iter());
    let (Some((x0, x1)), Some((y0, y1))) = (
        range(all().map(|p| p.0), 0.05),
        range(all().map(|p| p.1), 0.05),
    ) else {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (no finite samples)",
            path.display()
        )));
    };
    let e = io_err(path);
    let root = BitMapBackend::new(path, (1000, 750)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("shaft displacement (mm)")
        .y_desc(ylabel)
        .draw()
        .map_err(&e)?;
    for (i, l) in loops.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(l.points.clone(), colour.stroke_width(2)))
            .map_err(&e)?
            .label(l.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// K(f) and C(f) of one scene (or one resolution) for [`kc_curves`].
pub struct KcSeries {
    /// Legend text.
    pub label: String,
    /// (frequency in Hz, K in N/m, C in N s/m, whether the fit is trusted (r2 >= 0.9)).
    pub points: Vec<(f64, f64, f64, bool)>,
}

/// Two panels side by side: K against frequency and C against frequency, one line per
/// series (the paper's Figs. 8 and 9). Points of untrusted fits are drawn as crosses.
pub fn kc_curves(path: &Path, title: &str, series: &[KcSeries]) -> Result<()> {
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (Some((f0, f1)), Some((k0, k1)), Some((c0, c1))) = (
        range(all().map(|p| p.0), 0.08),
        range(all().map(|p| p.1 * 1e-6), 0.1),
        range(all().map(|p| p.2 * 1e-3), 0.1),
    ) else {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (no finite K, C)",
            path.display()
        )));
    };
    let e = io_err(path);
    let root = BitMapBackend::new(path, (1500, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let root = root.titled(title, ("sans-serif", 26)).map_err(&e)?;
    let panels = root.split_evenly((1, 2));
    let axes = [
        ("stiffness K (MN/m)", k0, k1, 1e-6),
        ("damping C (kN s/m)", c0, c1, 1e-3),
    ];
    // K is flat or rising with frequency, C falling: their legends go where the lines are not
    let corners = [
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::UpperRight,
    ];
    for ((p, (name, lo, hi, scale)), corner) in panels.iter().zip(axes).zip(corners) {
        let mut chart = ChartBuilder::on(p)
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(f0..f1, lo.min(0.0)..hi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc(name)
            .draw()
            .map_err(&e)?;
        for (i, s) in series.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            let pick =
                |q: &(f64, f64, f64, bool)| (q.0, if scale == 1e-6 { q.1 } else { q.2 } * scale);
            let pts: Vec<(f64, f64)> = s.points.iter().map(pick).collect();
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(&e)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(s.points.iter().map(|q| {
                    let xy = pick(q);
                    if q.3 {
                        Circle::new(xy, 5, colour.filled()).into_dyn()
                    } else {
                        Cross::new(xy, 7, colour.stroke_width(3)).into_dyn()
                    }
                }))
                .map_err(&e)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(corner)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}

/// Colour of a cell from its material fractions: shaft dark grey, housing mid grey,
/// rubber sand, fluid blue, anything else light grey; mixed cells blend.
fn material_colour(frame: &super::frame::Frame, c: usize) -> RGBColor {
    let mut rgb = [0.0; 3];
    let mut w = 0.0;
    for (name, f) in &frame.fractions {
        let col = match name.as_str() {
            "shaft" => [70.0, 70.0, 75.0],
            "housing" => [140.0, 140.0, 145.0],
            "rubber" => [232.0, 212.0, 165.0],
            "fluid" => [120.0, 170.0, 235.0],
            _ => [210.0, 210.0, 210.0],
        };
        let a = f[c].clamp(0.0, 1.0);
        for k in 0..3 {
            rgb[k] += a * col[k];
        }
        w += a;
    }
    if w <= 0.0 {
        return RGBColor(255, 255, 255);
    }
    RGBColor((rgb[0] / w) as u8, (rgb[1] / w) as u8, (rgb[2] / w) as u8)
}

/// Streamlines of the instantaneous velocity over a frame's first layer: seeds on a
/// regular lattice, each line traced both ways with second-order Runge-Kutta steps along
/// the unit direction, stopping at the mesh's edge, in a rigid body, where the speed is
/// below 1e-3 of the frame's largest, or where it comes closer than half the seed spacing
/// to another line. Returns polylines (m).
pub fn streamlines(frame: &super::frame::Frame, seeds_per_side: usize) -> Vec<Vec<[f64; 2]>> {
    let lx = frame.n[0] as f64 * frame.h[0];
    let ly = frame.n[1] as f64 * frame.h[1];
    let sep = lx.max(ly) / seeds_per_side as f64;
    let occ_h = 0.5 * sep;
    let (ox, oy) = (
        (lx / occ_h).ceil() as usize + 1,
        (ly / occ_h).ceil() as usize + 1,
    );
    let mut occ: Vec<usize> = vec![usize::MAX; ox * oy];
    let occ_at = |p: [f64; 2]| {
        let i = ((p[0] - frame.min[0]) / occ_h) as usize;
        let j = ((p[1] - frame.min[1]) / occ_h) as usize;
        (i < ox && j < oy).then_some(i + ox * j)
    };
    let np0 = frame.n[0] + 1;
    let np1 = frame.n[1] + 1;
    let vmax = (0..np0 * np1)
        .map(|p| frame.velocity[0][p].hypot(frame.velocity[1][p]))
        .fold(0.0, f64::max);
    if vmax <= 0.0 {
        return vec![];
    }
    let rigid: Vec<&[f64]> = ["shaft", "housing"]
        .iter()
        .filter_map(|n| frame.fraction(n))
        .collect();
    let blocked = |p: [f64; 2]| match frame.cell_at(p) {
        None => true,
        Some(c) => rigid.iter().map(|r| r[c]).sum::<f64>() > 0.5,
    };
    let dir = |p: [f64; 2]| -> Option<[f64; 2]> {
        let v = frame.velocity_at(p)?;
        let s = v[0].hypot(v[1]);
        (s > 1e-3 * vmax).then(|| [v[0] / s, v[1] / s])
    };
    let ds = 0.3 * frame.h[0].min(frame.h[1]);
    let max_steps = (4.0 * (lx + ly) / ds) as usize;
    let mut lines = vec![];
    for j in 0..seeds_per_side {
        for i in 0..seeds_per_side {
            let seed = [
                frame.min[0] + (i as f64 + 0.5) * sep,
                frame.min[1] + (j as f64 + 0.5) * sep,
            ];
            if seed[0] > frame.min[0] + lx || seed[1] > frame.min[1] + ly || blocked(seed) {
                continue;
            }
            match occ_at(seed) {
                Some(o) if occ[o] == usize::MAX => {}
                _ => continue,
            }
            if dir(seed).is_none() {
                continue;
            }
            let id = lines.len();
            let mut halves: [Vec<[f64; 2]>; 2] = [vec![], vec![]];
            for (h, sign) in [1.0, -1.0].into_iter().enumerate() {
                let mut p = seed;
                for _ in 0..max_steps {
                    let Some(d1) = dir(p) else { break };
                    let mid = [
                        p[0] + 0.5 * ds * sign * d1[0],
                        p[1] + 0.5 * ds * sign * d1[1],
                    ];
                    let Some(d2) = dir(mid) else { break };
                    let q = [p[0] + ds * sign * d2[0], p[1] + ds * sign * d2[1]];
                    if blocked(q) {
                        break;
                    }
                    match occ_at(q) {
                        Some(o) if occ[o] == usize::MAX || occ[o] == id => occ[o] = id,
                        _ => break,
                    }
                    halves[h].push(q);
                    p = q;
                    if halves[h].len() > 8 {
                        let d = [p[0] - seed[0], p[1] - seed[1]];
                        if d[0].hypot(d[1]) < 0.5 * ds {
                            break; // closed on itself
                        }
                    }
                }
            }
            let [fwd, back] = halves;
            let mut line: Vec<[f64; 2]> = back.into_iter().rev().collect();
            line.push(seed);
            line.extend(fwd);
            if line.len() >= 6 {
                lines.push(line);
            }
        }
    }
    lines
}

/// The material map with velocity streamlines, one panel per frame in a grid of two
/// columns (the paper's Fig. 6 at four phases of a period). `labels` head the panels.
pub fn flow_panels(
    path: &Path,
    title: &str,
    frames: &[(String, super::frame::Frame)],
) -> Result<()> {
    if frames.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no frames to draw",
            path.display()
        )));
    }
    let e = io_err(path);
    let rows = frames.len().div_ceil(2);
    let cols = frames.len().min(2);
    let side = 640u32;
    let root =
        BitMapBackend::new(path, (side * cols as u32, side * rows as u32 + 50)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let root = root.titled(title, ("sans-serif", 24)).map_err(&e)?;
    let panels = root.split_evenly((rows, cols));
    for (panel, (label, fr)) in panels.iter().zip(frames) {
        let (x0, y0) = (fr.min[0] * 1e3, fr.min[1] * 1e3);
        let (x1, y1) = (
            x0 + fr.n[0] as f64 * fr.h[0] * 1e3,
            y0 + fr.n[1] as f64 * fr.h[1] * 1e3,
        );
        let mut chart = ChartBuilder::on(panel)
            .caption(label, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .draw()
            .map_err(&e)?;
        let (hx, hy) = (fr.h[0] * 1e3, fr.h[1] * 1e3);
        chart
            .draw_series((0..fr.n[0] * fr.n[1]).map(|c| {
                let (i, j) = (c % fr.n[0], c / fr.n[0]);
                let a = (x0 + i as f64 * hx, y0 + j as f64 * hy);
                let b = (a.0 + hx, a.1 + hy);
                Rectangle::new([a, b], material_colour(fr, c).filled())
            }))
            .map_err(&e)?;
        let lines = streamlines(fr, 36);
        let ink = RGBColor(20, 20, 60);
        for l in &lines {
            let pts: Vec<(f64, f64)> = l.iter().map(|p| (p[0] * 1e3, p[1] * 1e3)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    ink.stroke_width(1),
                )))
                .map_err(&e)?;
            // an arrowhead in the middle, pointing downstream
            let m = pts.len() / 2;
            let (p, q) = (pts[m - 1], pts[m + 1]);
            let (dx, dy) = (q.0 - p.0, q.1 - p.1);
            let s = dx.hypot(dy);
            if s > 0.0 {
                let (ux, uy) = (dx / s, dy / s);
                let a = 0.9 * hx.max(hy);
                let tip = (pts[m].0 + a * ux, pts[m].1 + a * uy);
                let l = (pts[m].0 - 0.5 * a * uy, pts[m].1 + 0.5 * a * ux);
                let r = (pts[m].0 + 0.5 * a * uy, pts[m].1 - 0.5 * a * ux);
                chart
                    .draw_series(std::iter::once(Polygon::new(vec![tip, l, r], ink.filled())))
                    .map_err(&e)?;
            }
        }
    }
    root.present().map_err(&e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With as many series as a full verify draws, the legend gets a panel of its own to
    /// the right of the 1000-pixel plot, tall enough for one row a series (the old legend,
    /// drawn inside the plot, covered most of the data).
    #[test]
    fn legend_beside_the_plot() {
        let series: Vec<Series> = (0..40)
            .map(|i| Series {
                label: format!("case-{i} K_rel (quickest/consistent)"),
                points: (1..5)
                    .map(|k| (k as f64 * (1.0 + i as f64), 1e-2 / (k * k) as f64))
                    .collect(),
            })
            .collect();
        let path = std::env::temp_dir().join(format!("eb-plot-{}.png", std::process::id()));
        error_vs_runtime(&path, "test", &series).unwrap();
        let png = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        // IHDR: width and height, big-endian, at bytes 16..24
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        // a panel beside the plot wide enough for the longest label at 4 pixels a
        // character at least (the font measures about 5.4 at 13 px); the old plot was
        // 1000 wide with the legend inside
        let longest = series.iter().map(|s| s.label.len()).max().unwrap() as u32;
        assert!(w >= 1000 + 30 + 4 * longest, "{w} x {h}");
        assert!(h >= 60 + 17 * 40, "{w} x {h}");
    }
}
