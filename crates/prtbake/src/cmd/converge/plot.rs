//! The convergence figure: error against bake wall time, log-log; per line a solid measured
//! error with dots and a dashed reported error in a darker shade of the same colour (they should
//! lie on each other: that is the point, so the dashes must stay visible there), and an optional
//! horizontal floor (a reference's own error). Labels use the embedded font of
//! [`crate::draw::font`]: no system fonts.

use crate::draw::encode::encode_png_chart;
use crate::draw::font::{register_font, FAMILY};
use plotters::prelude::*;

/// One measured / reported pair of curves, `(seconds, error)` points.
pub struct Line {
    pub name: String,
    pub measured: Vec<(f64, f64)>,
    pub reported: Vec<(f64, f64)>,
    /// Legend of the reported curve (after the name).
    pub reported_label: String,
}

/// The PNG as encoded bytes.
pub fn plot(
    title: &str,
    y_desc: &str,
    lines: &[Line],
    floor: Option<(f64, &str)>,
) -> Result<Vec<u8>, String> {
    register_font()?;
    const W: u32 = 900;
    const H: u32 = 600;
    let pos = |v: f64| v.is_finite() && v > 0.0;
    let keep = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        v.iter()
            .filter(|p| pos(p.1))
            .map(|&(x, y)| (x.max(1e-6), y))
            .collect()
    };
    let xs: Vec<f64> = lines
        .iter()
        .flat_map(|l| l.measured.iter().chain(&l.reported).map(|p| p.0.max(1e-6)))
        .collect();
    let ys: Vec<f64> = lines
        .iter()
        .flat_map(|l| l.measured.iter().chain(&l.reported).map(|p| p.1))
        .chain(floor.map(|f| f.0))
        .filter(|&v| pos(v))
        .collect();
    let range = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        if lo.is_finite() && hi > 0.0 {
            (lo / 1.5, hi * 1.5)
        } else {
            (1e-6, 1.0)
        }
    };
    let (x0, x1) = range(&xs);
    let (y0, y1) = range(&ys);
    let mut buf = vec![0u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FAMILY, 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("bake wall time [s]")
            .y_desc(y_desc)
            .label_style((FAMILY, 14))
            .x_labels(6)
            .x_label_formatter(&|v| format!("{v:.1e}"))
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, line) in lines.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let dark = RGBAColor(color.0 / 2, color.1 / 2, color.2 / 2, 1.0);
            let measured = keep(&line.measured);
            chart
                .draw_series(LineSeries::new(measured.clone(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("{}: measured", line.name))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(measured.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(DashedLineSeries::new(
                    keep(&line.reported),
                    10,
                    6,
                    dark.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(format!("{}: {}", line.name, line.reported_label))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 10, y)], dark.stroke_width(2))
                });
        }
        if let Some((f, label)) = floor.filter(|f| pos(f.0)) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x0, f), (x1, f)],
                    3,
                    5,
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 10, y)], BLACK.mix(0.5).stroke_width(1))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    encode_png_chart(W, H, &buf)
}
