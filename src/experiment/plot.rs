//! Plots: the phase differences of a CPG integration against their targets (like the paper's
//! Fig. 3), and a sweep's speed and cost of transport against ω₁. PNG or SVG by the file's
//! extension; written under a temporary name and renamed when complete.

use std::path::Path;

use crate::cpg::wrap;
use crate::error::{Error, Result};
use crate::experiment::SweepRow;

/// Draw with `draw` into a temporary file beside `path` and rename it into place.
fn write_plot(path: &Path, draw: impl FnOnce(&Path) -> std::result::Result<(), String>) -> Result<()> {
    let mut failed = None;
    let res = crate::record::output::write_atomic_with("plot", path, |tmp| {
        draw(tmp).map_err(|msg| {
            failed = Some(msg.clone());
            std::io::Error::other(msg)
        })
    });
    match (res, failed) {
        (Err(_), Some(msg)) => Err(Error::runtime(format!("cannot draw the plot ({msg}): {}", path.display()))),
        (res, _) => res,
    }
}

/// Register the embedded font (DejaVu Sans, from the `dejavu` crate) for plot text, once, so
/// that plots look the same on every machine. Returns whether text can be drawn.
pub fn ensure_font() -> bool {
    use std::sync::OnceLock;
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, dejavu::sans::regular()).is_ok())
}

/// Phase differences against time with dashed targets, like the paper's Fig. 3. Each d_e is drawn
/// in (d*_e − π, d*_e + π] so that a lock at ±π does not jump across the plot.
pub fn phase_plot(path: &Path, title: &str, target: [f64; 3], samples: &[(f64, [f64; 3])]) -> Result<()> {
    let is_svg = plot_is_svg(path)?;
    write_plot(path, |tmp| {
        if is_svg {
            draw(plotters::backend::SVGBackend::new(tmp, (960, 540)), title, target, samples)
        } else {
            draw(plotters::backend::BitMapBackend::new(tmp, (960, 540)), title, target, samples)
        }
    })
}

fn draw<DB: plotters::prelude::DrawingBackend>(
    backend: DB,
    title: &str,
    target: [f64; 3],
    samples: &[(f64, [f64; 3])],
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let text = ensure_font();
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let t_end = samples.last().map_or(1.0, |s| s.0).max(1e-9);
    let lo = target.iter().fold(f64::INFINITY, |m, &x| m.min(x)) - std::f64::consts::PI;
    let hi = target.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x)) + std::f64::consts::PI;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(16);
    if text {
        builder.caption(title, ("sans-serif", 22)).x_label_area_size(44).y_label_area_size(64);
    }
    let mut chart = builder.build_cartesian_2d(0.0..t_end, lo..hi).map_err(|e| e.to_string())?;
    if text {
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("phase difference (rad)")
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|e| e.to_string())?;
    } else {
        chart.configure_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
    }
    let colors = [RGBColor(0xd6, 0x27, 0x28), RGBColor(0x1f, 0x77, 0xb4), RGBColor(0x2c, 0xa0, 0x2c)];
    let names = ["d12", "d23", "d34"];
    for e in 0..3 {
        let c = colors[e];
        let series = LineSeries::new(samples.iter().map(|(t, d)| (*t, target[e] + wrap(d[e] - target[e]))), c.stroke_width(2));
        let drawn = chart.draw_series(series).map_err(|er| er.to_string())?;
        if text {
            drawn.label(names[e]).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
    }
    for &d in &target {
        chart
            .draw_series(DashedLineSeries::new([(0.0, d), (t_end, d)], 8, 6, BLACK.stroke_width(1)))
            .map_err(|er| er.to_string())?;
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

pub fn plot_is_svg(path: &Path) -> Result<bool> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("svg") => Ok(true),
        Some("png") => Ok(false),
        _ => Err(Error::input(format!("--plot: the file name must end in .png or .svg: {}", path.display()))),
    }
}

/// Speed (top) and cost of transport (bottom) against ω₁, one colour per gait; trials that fell
/// are crosses, trials that diverged are crosses on the ω₁ axis. Written under a temporary name
/// (same extension, for the encoder) and renamed.
pub fn sweep_plot(path: &Path, rows: &[SweepRow]) -> Result<()> {
    let is_svg = plot_is_svg(path)?;
    let size = (1000, 760);
    write_plot(path, |tmp| {
        if is_svg {
            draw_sweep(plotters::backend::SVGBackend::new(tmp, size), rows)
        } else {
            draw_sweep(plotters::backend::BitMapBackend::new(tmp, size), rows)
        }
    })
}

/// One colour per gait, in order (matplotlib's tab10).
const PALETTE: [plotters::style::RGBColor; 8] = [
    plotters::style::RGBColor(0x1f, 0x77, 0xb4),
    plotters::style::RGBColor(0xff, 0x7f, 0x0e),
    plotters::style::RGBColor(0x2c, 0xa0, 0x2c),
    plotters::style::RGBColor(0x94, 0x67, 0xbd),
    plotters::style::RGBColor(0x8c, 0x56, 0x4b),
    plotters::style::RGBColor(0xe3, 0x77, 0xc2),
    plotters::style::RGBColor(0x7f, 0x7f, 0x7f),
    plotters::style::RGBColor(0x17, 0xbe, 0xcf),
];

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-3 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

fn draw_sweep<DB: plotters::prelude::DrawingBackend>(backend: DB, rows: &[SweepRow]) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let text = ensure_font();
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(380);
    let palette = PALETTE;
    let mut gaits: Vec<crate::gait::Gait> = rows.iter().map(|r| r.gait).collect();
    gaits.dedup();
    let (wmin, wmax) = rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.omega1), b.max(r.omega1)));
    let (wlo, whi) = padded(wmin, wmax);
    type Pick = fn(&SweepRow) -> Option<f64>;
    let panels: [(&DrawingArea<DB, plotters::coord::Shift>, &str, Pick); 2] = [
        (&top, "forward speed (m/s)", |r| r.mean_forward_speed_mps),
        (&bottom, "cost of transport", |r| r.cost_of_transport),
    ];
    for (pi, (area, ylabel, pick)) in panels.into_iter().enumerate() {
        let vals: Vec<f64> = rows.iter().filter_map(pick).filter(|v| v.is_finite()).collect();
        let (vmin, vmax) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        // Cost of transport explodes as the speed goes to zero: cap its axis at 4× the median
        // and draw larger values on the top edge.
        let mut sorted = vals.clone();
        sorted.sort_by(f64::total_cmp);
        let cap = if pi == 1 && !sorted.is_empty() { 4.0 * sorted[sorted.len() / 2].abs() } else { f64::INFINITY };
        let vmax = if vmax > cap && cap > 0.0 { cap } else { vmax };
        let (ylo, yhi) = if vals.is_empty() { (0.0, 1.0) } else { padded(vmin.min(0.0), vmax) };
        // A value above the axis is drawn as a marker on the top edge with its value, never as
        // a point on the line; a missing value (no forward progress) is not drawn and breaks it.
        let value = move |r: &SweepRow| pick(r).filter(|v| v.is_finite());
        let mut builder = ChartBuilder::on(area);
        builder.margin(14);
        if text {
            builder.x_label_area_size(40).y_label_area_size(64);
            if pi == 0 {
                builder.caption(
                    "quadcpg sweep: speed and cost of transport against ω₁ (● steady, ○ unsteady, × fell, ◆ diverged, ▲ off scale)",
                    ("sans-serif", 19),
                );
            }
        }
        let mut chart = builder.build_cartesian_2d(wlo..whi, ylo..yhi).map_err(|e| e.to_string())?;
        if text {
            chart
                .configure_mesh()
                .x_desc("ω₁ (rad/s)")
                .y_desc(ylabel)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
        } else {
            chart.configure_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
        }
        for (gi, g) in gaits.iter().enumerate() {
            let c = palette[gi % palette.len()];
            let mine: Vec<&SweepRow> = rows.iter().filter(|r| r.gait == *g).collect();
            // Lines join neighbouring trials that neither fell nor diverged and whose value is
            // on the axis; anything else ends the stretch.
            let mut stretches: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for r in &mine {
                match value(r) {
                    Some(v) if !r.fell && !r.diverged && r.error.is_none() && v <= yhi => stretches.last_mut().unwrap().push((r.omega1, v)),
                    _ => stretches.push(Vec::new()),
                }
            }
            for (k, st) in stretches.iter().filter(|s| !s.is_empty()).enumerate() {
                let drawn = chart.draw_series(LineSeries::new(st.iter().copied(), c.stroke_width(2))).map_err(|e| e.to_string())?;
                if text && pi == 0 && k == 0 {
                    drawn.label(g.name()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                }
            }
            // Steady trials filled, unsteady ones (off rhythm, sideways, turning) hollow.
            let ok = |r: &&&SweepRow| !r.fell && !r.diverged && r.error.is_none();
            let dots: Vec<((f64, f64), bool)> =
                mine.iter().filter(ok).filter_map(|r| value(r).filter(|&v| v <= yhi).map(|v| ((r.omega1, v), r.steady()))).collect();
            chart
                .draw_series(dots.iter().map(|&(p, steady)| Circle::new(p, 5, if steady { c.filled() } else { c.stroke_width(2) })))
                .map_err(|e| e.to_string())?;
            // Off scale: a triangle on the top edge, labelled with the value.
            let off: Vec<(f64, f64)> = mine.iter().filter_map(|r| value(r).filter(|&v| v > yhi).map(|v| (r.omega1, v))).collect();
            for &(w, v) in &off {
                chart
                    .draw_series(std::iter::once(TriangleMarker::new((w, yhi), 7, c.filled())))
                    .map_err(|e| e.to_string())?;
                if text {
                    chart
                        .draw_series(std::iter::once(Text::new(format!("{v:.1}"), (w, yhi - 0.06 * (yhi - ylo)), ("sans-serif", 13).into_font().color(&c))))
                        .map_err(|e| e.to_string())?;
                }
            }
            // Falls at their measured value (only where there is one: a fall without forward
            // progress has no cost of transport, and 0 would read as free); divergences, which
            // have no values, as diamonds on the ω₁ axis.
            let fell: Vec<(f64, f64)> =
                mine.iter().filter(|r| r.fell && !r.diverged).filter_map(|r| value(r).map(|v| (r.omega1, v.min(yhi)))).collect();
            chart.draw_series(fell.iter().map(|&p| Cross::new(p, 7, c.stroke_width(2)))).map_err(|e| e.to_string())?;
            let diverged: Vec<(f64, f64)> = mine.iter().filter(|r| r.diverged || r.error.is_some()).map(|r| (r.omega1, ylo.max(0.0))).collect();
            chart
                .draw_series(diverged.iter().map(|&(x, y)| EmptyElement::at((x, y)) + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], c.filled())))
                .map_err(|e| e.to_string())?;
        }
        if text && pi == 0 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}


/// The energy map in the style of Hoyt & Taylor (1981): cost of transport against speed, one
/// colour per gait (reached rows joined; ○ not reached), the crossings of the cheapest gait
/// marked, and the Froude number v²/(g h) on the top axis (h: the rows' mean hip height).
pub fn map_plot(path: &Path, report: &crate::experiment::map::MapReport) -> Result<()> {
    let is_svg = plot_is_svg(path)?;
    let size = (1000, 620);
    write_plot(path, |tmp| {
        if is_svg {
            draw_map(plotters::backend::SVGBackend::new(tmp, size), report)
        } else {
            draw_map(plotters::backend::BitMapBackend::new(tmp, size), report)
        }
    })
}

fn draw_map<DB: plotters::prelude::DrawingBackend>(backend: DB, m: &crate::experiment::map::MapReport) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let text = ensure_font();
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let palette = PALETTE;
    let mut gaits: Vec<crate::gait::Gait> = Vec::new();
    for r in &m.rows {
        if !gaits.contains(&r.gait) {
            gaits.push(r.gait);
        }
    }
    let (vmin, vmax) = m.rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.speed_mps), b.max(r.speed_mps)));
    let (xlo, xhi) = padded(vmin, vmax);
    let costs: Vec<f64> = m.rows.iter().filter(|r| r.reached).filter_map(|r| r.cost(m.cost)).collect();
    let cmax = costs.iter().fold(0.0f64, |a, &c| a.max(c));
    let (_, yhi) = padded(0.0, if cmax > 0.0 { cmax } else { 1.0 });
    let hs: Vec<f64> = m.rows.iter().filter(|r| r.reached).filter_map(|r| r.mean_hip_height_m).collect();
    let h = if hs.is_empty() { f64::NAN } else { hs.iter().sum::<f64>() / hs.len() as f64 };
    let mut builder = ChartBuilder::on(&root);
    builder.margin(16);
    if text {
        builder.x_label_area_size(44).y_label_area_size(64).top_x_label_area_size(44);
        builder.caption("quadcpg map: cost of transport against speed (● reached, ○ not reached; | cheapest gait changes)", ("sans-serif", 18));
    }
    let mut chart = builder.build_cartesian_2d(xlo..xhi, 0.0..yhi).map_err(|e| e.to_string())?.set_secondary_coord(xlo..xhi, 0.0..yhi);
    if text {
        chart.configure_mesh().x_desc("speed (m/s)").y_desc(match m.cost {
            crate::sim::analysis::Cost::Mechanical => "cost of transport Σ|τ·q̇| / (m g d)",
            crate::sim::analysis::Cost::Positive => "cost of transport Σ max(τ·q̇, 0) / (m g d)",
            crate::sim::analysis::Cost::Electrical => "electrical cost of transport (positive work + τ²R/k²) / (m g d)",
        }).label_style(("sans-serif", 15)).draw().map_err(|e| e.to_string())?;
        let fr = move |v: &f64| format!("{:.2}", v * v / (crate::sim::analysis::G * h));
        chart
            .configure_secondary_axes()
            .x_desc(format!("Froude number v² / (g h), h = {h:.3} m"))
            .x_label_formatter(&fr)
            .y_labels(0)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
    } else {
        chart.configure_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
    }
    for (gi, g) in gaits.iter().enumerate() {
        let c = palette[gi % palette.len()];
        let mine: Vec<_> = m.rows.iter().filter(|r| r.gait == *g).collect();
        let mut stretches: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for r in &mine {
            match r.cost(m.cost).filter(|_| r.reached) {
                Some(cst) => stretches.last_mut().unwrap().push((r.achieved_speed_mps.unwrap_or(r.speed_mps), cst.min(yhi))),
                None => stretches.push(Vec::new()),
            }
        }
        for (k, st) in stretches.iter().filter(|s| !s.is_empty()).enumerate() {
            let drawn = chart.draw_series(LineSeries::new(st.iter().copied(), c.stroke_width(2))).map_err(|e| e.to_string())?;
            if text && k == 0 {
                drawn.label(g.name()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
        }
        let dots: Vec<((f64, f64), bool)> = mine
            .iter()
            .filter_map(|r| Some(((r.achieved_speed_mps.unwrap_or(r.speed_mps), r.cost(m.cost)?.min(yhi)), r.reached)))
            .collect();
        chart.draw_series(dots.iter().map(|&(p, ok)| Circle::new(p, 4, if ok { c.filled() } else { c.stroke_width(1) }))).map_err(|e| e.to_string())?;
    }
    // Each gait's minimum over its reached rows, marked (interior: the curve is U-shaped there;
    // at the first or last reached speed: "edge").
    for (gi, g) in gaits.iter().enumerate() {
        let c = palette[gi % palette.len()];
        let reached: Vec<(f64, f64)> = m.rows.iter().filter(|r| r.gait == *g && r.reached).filter_map(|r| Some((r.achieved_speed_mps.unwrap_or(r.speed_mps), r.cost(m.cost)?))).collect();
        let Some((k, &(v, cst))) = reached.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1)) else { continue };
        let interior = k > 0 && k + 1 < reached.len();
        chart.draw_series(std::iter::once(TriangleMarker::new((v, cst.min(yhi)), 9, c.stroke_width(2)))).map_err(|e| e.to_string())?;
        if text {
            let label = format!(" min {cst:.2}{}", if interior { "" } else { " (edge)" });
            chart.draw_series(std::iter::once(Text::new(label, (v, (cst + 0.04 * yhi).min(yhi)), ("sans-serif", 13).into_font().color(&c)))).map_err(|e| e.to_string())?;
        }
    }
    // Animal anchors, placed by Froude number with this map's hip height h (v = √(Fr g h)):
    // the horses' walk → trot at Fr 0.35 (Griffin, Kram, Wickler & Hoyt 2004), trot → gallop at
    // Fr 2-3 (Alexander & Jayes 1983); and the metabolic cost of transport of animals of the
    // robot's mass, 10.7 M^-0.32 J kg⁻¹ m⁻¹ / g (Taylor, Heglund & Maloiy 1982).
    if h.is_finite() {
        let at = |fr: f64| (fr * crate::sim::analysis::G * h).sqrt();
        let anchor = RGBColor(130, 80, 0);
        let mut lines: Vec<(f64, String)> = vec![(at(0.35), "horse walk→trot, Fr 0.35".into())];
        lines.extend([(at(2.0), "trot→gallop, Fr 2".to_string()), (at(3.0), "Fr 3".to_string())]);
        for (k, (v, label)) in lines.iter().enumerate().filter(|(_, (v, _))| *v > xlo && *v < xhi) {
            let dash: Vec<(f64, f64)> = (0..40).filter(|i| i % 2 == 0).flat_map(|i| [(*v, yhi * i as f64 / 40.0), (*v, yhi * (i + 1) as f64 / 40.0)]).collect();
            for seg in dash.chunks(2) {
                chart.draw_series(std::iter::once(PathElement::new(seg.to_vec(), anchor.stroke_width(1)))).map_err(|e| e.to_string())?;
            }
            if text {
                chart.draw_series(std::iter::once(Text::new(format!(" {label}"), (*v, yhi * (0.80 - 0.04 * k as f64)), ("sans-serif", 13).into_font().color(&anchor)))).map_err(|e| e.to_string())?;
            }
        }
        if let Some(mass) = m.robot_mass_kg.filter(|m| *m > 0.0) {
            let cot = 10.7 * mass.powf(-0.32) / crate::sim::analysis::G;
            if cot < yhi {
                chart.draw_series(std::iter::once(PathElement::new(vec![(xlo, cot), (xhi, cot)], anchor.mix(0.7).stroke_width(1)))).map_err(|e| e.to_string())?;
                if text {
                    chart
                        .draw_series(std::iter::once(Text::new(format!(" animals of {mass:.1} kg, metabolic: {cot:.2} (Taylor et al. 1982)"), (xlo, cot + 0.03 * yhi), ("sans-serif", 13).into_font().color(&anchor))))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
    }
    for (k, x) in m.crossings.iter().enumerate() {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(x.speed_mps, 0.0), (x.speed_mps, yhi)], BLACK.mix(0.5).stroke_width(1))))
            .map_err(|e| e.to_string())?;
        if text {
            // Staggered down the plot so that neighbouring labels do not overlap.
            let y = yhi * (0.06 + 0.055 * (k % 5) as f64);
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {}→{} {:.2} m/s, Fr {:.2}{}", x.from, x.to, x.speed_mps, x.froude, if x.kind == crate::experiment::map::CrossingKind::Crossing { "" } else { " (range)" }),
                    (x.speed_mps, y),
                    ("sans-serif", 13).into_font().color(&BLACK),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
