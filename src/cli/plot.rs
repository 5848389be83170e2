//! Error-versus-time curves (like the seed paper's Fig. 2) as SVG.

use anyhow::Context;
use plotters::prelude::*;
use sins_align::io::AtomicFile;
use std::io::Write;

/// (time s, [pitch, roll, yaw] arcsec) points.
pub type Points = Vec<(f64, [f64; 3])>;

/// Three panels (pitch, roll, yaw): RMS error over the runs (arcsec) of each method, and the
/// limit, written to `file` and committed (so the plot appears whole, or not at all).
pub fn draw(
    mut file: AtomicFile,
    scenario: &str,
    curves: &[(String, Points)],
    limit: &[(f64, [f64; 3])],
) -> anyhow::Result<()> {
    let mut svg = String::new();
    render(&mut svg, scenario, curves, limit)
        .with_context(|| format!("drawing {}", file.path().display()))?;
    file.write_all(svg.as_bytes())
        .with_context(|| format!("writing {}", file.path().display()))?;
    file.commit()?;
    Ok(())
}

/// The SVG text of the plot.
fn render(
    svg: &mut String,
    scenario: &str,
    curves: &[(String, Points)],
    limit: &[(f64, [f64; 3])],
) -> anyhow::Result<()> {
    let root = SVGBackend::with_string(svg, (900, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let t_max = curves
        .iter()
        .flat_map(|c| c.1.last().map(|p| p.0))
        .fold(1.0, f64::max);
    for (angle, (panel, label)) in panels.iter().zip(["pitch", "roll", "yaw"]).enumerate() {
        // Log scale from a tenth of the smallest limit to the largest error after 60 s (at most 100x the
        // limit), so the curves near the limit stay readable beside the methods far from it.
        let lim_min = limit
            .iter()
            .map(|p| p.1[angle])
            .fold(f64::INFINITY, f64::min)
            .max(0.01);
        let lim_max = limit.iter().map(|p| p.1[angle]).fold(1.0, f64::max);
        let y_min = lim_min / 10.0;
        let y_max = curves
            .iter()
            .flat_map(|c| c.1.iter().filter(|p| p.0 >= 60.0).map(|p| p.1[angle]))
            .fold(lim_max, f64::max)
            .min(100.0 * lim_max);
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{scenario}: {label} RMS error over the runs (arcsec, log scale)"),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_max, (y_min..y_max * 1.05).log_scale())?;
        chart.configure_mesh().x_desc("alignment time (s)").draw()?;
        for (i, (name, pts)) in curves.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    pts.iter()
                        .map(|p| (p.0, p.1[angle].clamp(y_min, y_max * 1.05))),
                    color.stroke_width(2),
                ))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart
            .draw_series(LineSeries::new(
                limit.iter().map(|p| (p.0, p.1[angle])),
                BLACK.stroke_width(1),
            ))?
            .label("limit_rms")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
