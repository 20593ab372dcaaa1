//! The study's figures as SVG: the IDA curves of the paper's Figs. 12-14 and the
//! performance curves of Fig. 15, in the style of [`crate::plot`].

use super::performance::Summary;
use super::result::{PointResult, ResponseType};
use crate::error::Result;
use crate::plot::{COLOURS, distinct, legend, perr};
use plotters::prelude::*;
use std::path::Path;

/// The peak response an IDA figure plots against the ground-motion scaling.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// The peak total acceleration a_max (g).
    AMax,
    /// The peak bearing displacement d_max (m).
    DMax,
    /// The peak rotation θ_max (plotted in degrees).
    ThetaMax,
}

impl Quantity {
    /// Every quantity, in the order the figures are written.
    pub const ALL: [Quantity; 3] = [Quantity::AMax, Quantity::DMax, Quantity::ThetaMax];

    /// The value plotted for one run.
    fn value(self, r: &PointResult) -> f64 {
        match self {
            Quantity::AMax => r.a_max_g,
            Quantity::DMax => r.d_max_m,
            Quantity::ThetaMax => r.theta_max_rad.to_degrees(),
        }
    }

    /// The axis label.
    fn label(self) -> &'static str {
        match self {
            Quantity::AMax => "peak total acceleration a_max (g)",
            Quantity::DMax => "peak bearing displacement d_max (m)",
            Quantity::ThetaMax => "peak rotation θ_max (deg)",
        }
    }

    /// The figure's file stem: `ida_a_max`, `ida_d_max` or `ida_theta_max`.
    pub fn file_stem(self) -> &'static str {
        match self {
            Quantity::AMax => "ida_a_max",
            Quantity::DMax => "ida_d_max",
            Quantity::ThetaMax => "ida_theta_max",
        }
    }
}

/// One IDA figure: a panel per e_y; GM scaling against `quantity`; one line per N; markers
/// by response type (I open, II grey, III black), as in the paper's Figs. 12-14.
pub fn ida_figure(
    path: &Path,
    results: &[PointResult],
    angle: f64,
    quantity: Quantity,
) -> Result<()> {
    let value = |r: &PointResult| quantity.value(r);
    let xlabel = quantity.label();
    let rs: Vec<&PointResult> = results
        .iter()
        .filter(|r| (r.angle_deg - angle).abs() < 1e-9 && r.status.is_ok())
        .collect();
    if rs.is_empty() {
        return Ok(());
    }
    let eys = distinct(rs.iter().map(|r| r.ey_m).collect());
    let ns: Vec<usize> = {
        let mut v: Vec<usize> = rs.iter().map(|r| r.cabinets).collect();
        v.sort();
        v.dedup();
        v
    };
    let records: Vec<String> = {
        let mut v: Vec<String> = rs.iter().map(|r| r.record.clone()).collect();
        v.sort();
        v.dedup();
        v
    };
    let xmax = rs
        .iter()
        .map(|r| value(r))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        * 1.05;
    let ymax = rs.iter().map(|r| r.scale).fold(0.0f64, f64::max) * 1.05;
    let w = 420 * eys.len() as u32;
    let root = SVGBackend::new(path, (w.max(420), 440)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let panels = root.split_evenly((1, eys.len()));
    for (panel, ey) in panels.iter().zip(&eys) {
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("e_y = {:.0} cm, {angle}°", ey * 100.0),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(0.0..xmax.max(1e-9), 0.0..ymax.max(1e-9))
            .map_err(perr(path))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc("GM scaling")
            .x_labels(6)
            .y_labels(6)
            .draw()
            .map_err(perr(path))?;
        for (ci, n) in ns.iter().enumerate() {
            let colour = COLOURS[ci % COLOURS.len()];
            for rec in &records {
                let mut pts: Vec<&&PointResult> = rs
                    .iter()
                    .filter(|r| r.cabinets == *n && (r.ey_m - ey).abs() < 1e-9 && &r.record == rec)
                    .collect();
                pts.sort_by(|a, b| a.scale.total_cmp(&b.scale));
                let line: Vec<(f64, f64)> = pts.iter().map(|r| (value(r), r.scale)).collect();
                let s = chart
                    .draw_series(LineSeries::new(line, colour.stroke_width(1)))
                    .map_err(perr(path))?;
                if rec == &records[0] {
                    s.label(format!("N = {n}")).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                    });
                }
                chart
                    .draw_series(pts.iter().map(|r| {
                        let style = match r.response_type {
                            Some(ResponseType::II) => RGBColor(160, 160, 160).filled(),
                            Some(ResponseType::III) => BLACK.filled(),
                            Some(ResponseType::I) | None => WHITE.filled(),
                        };
                        EmptyElement::at((value(r), r.scale))
                            + Circle::new((0, 0), 3, style)
                            + Circle::new((0, 0), 3, colour.stroke_width(1))
                    }))
                    .map_err(perr(path))?;
            }
        }
        legend(&mut chart, path)?;
    }
    root.present().map_err(perr(path))?;
    Ok(())
}

/// The performance curves of Fig. 15: the limiting scaling against N (one line per e_y) and
/// against e_y (one line per N), median over records with a 16-84% band.
pub fn performance_figure(path: &Path, sum: &[Summary], angle: f64) -> Result<()> {
    let s: Vec<&Summary> = sum
        .iter()
        .filter(|x| (x.angle_deg - angle).abs() < 1e-9)
        .collect();
    if s.is_empty() {
        return Ok(());
    }
    let eys = distinct(s.iter().map(|x| x.ey_m).collect());
    let ns = distinct(s.iter().map(|x| x.cabinets as f64).collect());
    let ymax = s
        .iter()
        .map(|x| x.p84.max(x.median))
        .fold(0.0f64, f64::max)
        .max(0.1)
        * 1.1;
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(perr(path))?;
    let (left, right) = root.split_horizontally(450);
    let xmax_n = ns.iter().cloned().fold(0.0, f64::max) + 0.5;
    let mut c = ChartBuilder::on(&left)
        .caption(
            format!("(a) limiting scaling against N, {angle}°"),
            ("sans-serif", 15),
        )
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(0.5..xmax_n, 0.0..ymax)
        .map_err(perr(path))?;
    c.configure_mesh()
        .x_desc("number of cabinets N")
        .y_desc("GM scaling without impact")
        .draw()
        .map_err(perr(path))?;
    for (ci, ey) in eys.iter().enumerate() {
        let colour = COLOURS[ci % COLOURS.len()];
        let mut pts: Vec<&&Summary> = s.iter().filter(|x| (x.ey_m - ey).abs() < 1e-9).collect();
        pts.sort_by_key(|x| x.cabinets);
        c.draw_series(LineSeries::new(
            pts.iter().map(|x| (x.cabinets as f64, x.median)),
            colour.stroke_width(2),
        ))
        .map_err(perr(path))?
        .label(format!("e_y = {:.0} cm", ey * 100.0))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        c.draw_series(pts.iter().map(|x| {
            PathElement::new(
                vec![(x.cabinets as f64, x.p16), (x.cabinets as f64, x.p84)],
                colour.stroke_width(1),
            )
        }))
        .map_err(perr(path))?;
        c.draw_series(
            pts.iter()
                .map(|x| Circle::new((x.cabinets as f64, x.median), 3, colour.filled())),
        )
        .map_err(perr(path))?;
    }
    legend(&mut c, path)?;
    let xmax_e = eys.iter().cloned().fold(0.0, f64::max) * 100.0 + 2.0;
    let mut c = ChartBuilder::on(&right)
        .caption(
            format!("(b) limiting scaling against e_y, {angle}°"),
            ("sans-serif", 15),
        )
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(-2.0..xmax_e, 0.0..ymax)
        .map_err(perr(path))?;
    c.configure_mesh()
        .x_desc("eccentricity e_y (cm)")
        .y_desc("GM scaling without impact")
        .draw()
        .map_err(perr(path))?;
    for (ci, n) in ns.iter().enumerate() {
        let colour = COLOURS[ci % COLOURS.len()];
        let mut pts: Vec<&&Summary> = s.iter().filter(|x| x.cabinets as f64 == *n).collect();
        pts.sort_by(|a, b| a.ey_m.total_cmp(&b.ey_m));
        c.draw_series(LineSeries::new(
            pts.iter().map(|x| (x.ey_m * 100.0, x.median)),
            colour.stroke_width(2),
        ))
        .map_err(perr(path))?
        .label(format!("N = {n}"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        c.draw_series(
            pts.iter()
                .map(|x| Circle::new((x.ey_m * 100.0, x.median), 3, colour.filled())),
        )
        .map_err(perr(path))?;
    }
    legend(&mut c, path)?;
    root.present().map_err(perr(path))?;
    Ok(())
}

/// All IDA figures for a result set into `dir`.
pub fn ida_plots(dir: &Path, results: &[PointResult], sum: &[Summary]) -> Result<()> {
    let angles = distinct(results.iter().map(|r| r.angle_deg).collect());
    for a in angles {
        let tag = format!("{a:.0}deg");
        for q in Quantity::ALL {
            let path = dir.join(format!("{}_{tag}.svg", q.file_stem()));
            ida_figure(&path, results, a, q)?;
        }
        performance_figure(&dir.join(format!("performance_{tag}.svg")), sum, a)?;
    }
    Ok(())
}
