//! Figures as SVG (plotters, no system fonts needed) and the style they share: the record
//! overview of Fig. 7, work-precision and step-size diagrams, calibration fits. The study's
//! own figures (Figs. 12-15) are the study's (`study::figures`).

use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::Path;

/// A drawing backend's error as the figure's error.
pub(crate) fn perr<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws the chart's legend in the style every figure shares.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    c: &mut ChartContext<'a, DB, CT>,
    path: &Path,
) -> Result<()> {
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(perr(path))
}

pub(crate) const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub(crate) fn distinct(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

/// The record overview of Fig. 7: displacement, velocity and acceleration histories, and
/// the response spectrum (pseudo-acceleration against period).
pub fn record_figure(
    path: &Path,
    t: &[f64],
    a_g: &[f64],
    v: &[f64],
    d: &[f64],
    spectrum: &[(f64, f64)],
    damping: f64,
    title: &str,
) -> Result<()> {
    let root = SVGBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let (top, bottom) = root.split_vertically(480);
    let rows = top.split_evenly((3, 1));
    let tmax = t.last().copied().unwrap_or(1.0);
    let series: [(&[f64], &str); 3] = [
        (d, "displacement (m)"),
        (v, "velocity (m/s)"),
        (a_g, "acceleration (g)"),
    ];
    for (i, (area, (ys, label))) in rows.iter().zip(series).enumerate() {
        let lim = ys.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12) * 1.1;
        let mut c = ChartBuilder::on(area)
            .caption(
                if i == 0 {
                    title.to_string()
                } else {
                    String::new()
                },
                ("sans-serif", 15),
            )
            .margin(6)
            .x_label_area_size(if i == 2 { 30 } else { 10 })
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..tmax, -lim..lim)
            .map_err(perr(path))?;
        c.configure_mesh()
            .y_desc(label)
            .x_desc(if i == 2 { "time (s)" } else { "" })
            .y_labels(4)
            .draw()
            .map_err(perr(path))?;
        c.draw_series(LineSeries::new(
            t.iter().zip(ys.iter()).map(|(a, b)| (*a, *b)),
            BLUE.stroke_width(1),
        ))
        .map_err(perr(path))?;
    }
    let pmax = spectrum.iter().map(|p| p.1).fold(0.0f64, f64::max) * 1.1;
    let (tlo, thi) = (
        spectrum.first().map_or(0.01, |p| p.0),
        spectrum.last().map_or(10.0, |p| p.0),
    );
    let mut c = ChartBuilder::on(&bottom)
        .caption(
            format!("{:.0}%-damped response spectrum", damping * 100.0),
            ("sans-serif", 15),
        )
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(60)
        .build_cartesian_2d((tlo..thi).log_scale(), 0.0..pmax.max(1e-9))
        .map_err(perr(path))?;
    c.configure_mesh()
        .x_desc("period (s)")
        .y_desc("PSA (g)")
        .draw()
        .map_err(perr(path))?;
    c.draw_series(LineSeries::new(
        spectrum.iter().copied(),
        RED.stroke_width(2),
    ))
    .map_err(perr(path))?;
    root.present().map_err(perr(path))?;
    Ok(())
}

/// Named curves of (x, y) points.
pub type Curves = Vec<(String, Vec<(f64, f64)>)>;

/// A work-precision diagram: error against wall time, one panel per value of `panel`, one
/// line per series (method and kink handling), log-log.
pub fn work_precision_figure(path: &Path, panels: &[(String, Curves)]) -> Result<()> {
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    let root = SVGBackend::new(path, (380 * cols as u32, 340 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let areas = root.split_evenly((rows, cols));
    for (area, (title, series)) in areas.iter().zip(panels) {
        let all: Vec<(f64, f64)> = series
            .iter()
            .flat_map(|s| s.1.iter().copied())
            .filter(|p| p.0 > 0.0 && p.1 > 0.0)
            .collect();
        if all.is_empty() {
            continue;
        }
        let (x0, x1) = all.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
        let (y0, y1) = all.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
        let mut c = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 14))
            .margin(6)
            .x_label_area_size(32)
            .y_label_area_size(52)
            .build_cartesian_2d(
                (x0 / 1.5..x1 * 1.5).log_scale(),
                (y0 / 3.0..y1 * 3.0).log_scale(),
            )
            .map_err(perr(path))?;
        c.configure_mesh()
            .x_desc("wall time (s)")
            .y_desc("error")
            .x_labels(4)
            .y_labels(5)
            .draw()
            .map_err(perr(path))?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let mut p: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .collect();
            p.sort_by(|a, b| a.0.total_cmp(&b.0));
            c.draw_series(LineSeries::new(p.clone(), colour.stroke_width(2)))
                .map_err(perr(path))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                });
            c.draw_series(p.iter().map(|q| Circle::new(*q, 2, colour.filled())))
                .map_err(perr(path))?;
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 10))
            .draw()
            .map_err(perr(path))?;
    }
    root.present().map_err(perr(path))?;
    Ok(())
}

/// Step-size histories h(t) of several methods over a time window (log h).
pub fn step_size_figure(
    path: &Path,
    histories: &[(String, Vec<(f64, f64)>)],
    window: (f64, f64),
) -> Result<()> {
    let pts: Vec<(f64, f64)> = histories
        .iter()
        .flat_map(|h| h.1.iter().copied())
        .filter(|p| p.0 >= window.0 && p.0 <= window.1 && p.1 > 0.0)
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (h0, h1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let mut c = ChartBuilder::on(&root)
        .caption("step sizes through the first impact", ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(60)
        .build_cartesian_2d(window.0..window.1, (h0 / 2.0..h1 * 2.0).log_scale())
        .map_err(perr(path))?;
    c.configure_mesh()
        .x_desc("time (s)")
        .y_desc("step size h (s)")
        .draw()
        .map_err(perr(path))?;
    for (i, (name, h)) in histories.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let p: Vec<(f64, f64)> = h
            .iter()
            .copied()
            .filter(|p| p.0 >= window.0 && p.0 <= window.1 && p.1 > 0.0)
            .collect();
        c.draw_series(LineSeries::new(p, colour.stroke_width(1)))
            .map_err(perr(path))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
    }
    legend(&mut c, path)?;
    root.present().map_err(perr(path))?;
    Ok(())
}

/// One panel of [`fit_figure`]: title, measured (t, value) and fitted (t, value).
pub type FitPanel = (String, Vec<(f64, f64)>, Vec<(f64, f64)>);

/// Measured against fitted histories: one panel per (title, measured, fitted).
pub fn fit_figure(path: &Path, panels: &[FitPanel]) -> Result<()> {
    let rows = panels.len().max(1);
    let root = SVGBackend::new(path, (900, 200 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let areas = root.split_evenly((rows, 1));
    for (area, (title, meas, fitted)) in areas.iter().zip(panels) {
        let (t0, t1) = (
            meas.first().map_or(0.0, |p| p.0),
            meas.last().map_or(1.0, |p| p.0),
        );
        let lim = meas
            .iter()
            .chain(fitted)
            .fold(0.0f64, |m, p| m.max(p.1.abs()))
            .max(1e-12)
            * 1.1;
        let mut c = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 13))
            .margin(5)
            .x_label_area_size(38)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1.max(t0 + 1e-9), -lim..lim)
            .map_err(perr(path))?;
        c.configure_mesh()
            .x_desc("time (s)")
            .y_labels(4)
            .draw()
            .map_err(perr(path))?;
        c.draw_series(LineSeries::new(
            meas.iter().copied(),
            RGBColor(160, 160, 160).stroke_width(1),
        ))
        .map_err(perr(path))?
        .label("measured")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 16, y)],
                RGBColor(160, 160, 160).stroke_width(2),
            )
        });
        c.draw_series(LineSeries::new(fitted.iter().copied(), RED.stroke_width(1)))
            .map_err(perr(path))?
            .label("fitted")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(2)));
        legend(&mut c, path)?;
    }
    root.present().map_err(perr(path))?;
    Ok(())
}
