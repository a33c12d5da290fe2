//! `prtbake plot`: pictures of the SH math itself.
//!
//! - `plot kernel`: the clamped cosine `max(cos θ, 0)` (the Lambert kernel of irradiance,
//!   Ramamoorthi & Hanrahan 2001) and its truncated SH expansions
//!   ([`zonal::clamped_cosine_zh`], evaluated with [`zonal::eval_zonal`]), against `θ` and as a
//!   polar plot `r = |f(θ)|` about the kernel's axis (negative lobes dashed).
//! - `plot basis`: the real basis functions `y_lm` of the first bands as spherical functions,
//!   radius `|y_lm(d)|` along `d`, coloured by sign, one panel per `(l, m)` in the usual triangle
//!   (row `l`, column `m`), each scaled to its own maximum.
//!
//! Charts and text are drawn by `plotters` on its bitmap backend, text in the embedded font of
//! [`crate::draw::font`] (no system font library). The basis surfaces are the one thing
//! drawn by hand: an orthographic projection of a triangulated (θ, φ) grid through a z-buffer,
//! which no plotting crate offers for sign-coloured spherical functions.

use crate::draw::encode::write_png;
use crate::draw::font::{draw_labels, register_font, FAMILY};
use crate::draw::image::Rgb8;
use crate::error::CliError;
use crate::log;
use clap::{Args, Subcommand};
use plotters::coord::Shift;
use plotters::prelude::*;
use prt_core::sh::{self, zonal};
use std::f64::consts::PI;
use std::path::PathBuf;

/// Arguments of `prtbake plot`.
#[derive(Debug, Args)]
#[command(
    about = "Plot the SH clamped-cosine kernel or the SH basis functions (PNG)",
    after_help = "Examples:\n  prtbake plot kernel --bands 3,5 -o kernel.png\n  prtbake plot basis --bands 5 -o basis.png\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct PlotArgs {
    #[command(subcommand)]
    pub what: PlotCmd,
}

#[derive(Debug, Subcommand)]
pub enum PlotCmd {
    Kernel(KernelArgs),
    Basis(BasisArgs),
}

/// Arguments of `prtbake plot kernel`.
#[derive(Debug, Args)]
#[command(
    about = "The clamped cosine max(cos θ, 0) and its SH approximations: against θ and as a polar plot",
    after_help = "Example:\n  prtbake plot kernel --bands 3,5 -o kernel.png\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct KernelArgs {
    /// Band counts of the approximations, comma separated (each 1..=64, at most 8).
    #[arg(long, value_delimiter = ',', default_value = "3,5")]
    pub bands: Vec<usize>,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Arguments of `prtbake plot basis`.
#[derive(Debug, Args)]
#[command(
    about = "The real SH basis y_lm of the first bands as spherical functions (radius |y_lm|, colour = sign)",
    after_help = "Example:\n  prtbake plot basis --bands 5 -o basis.png\n\nExit codes: 0 ok, 1 internal error, 2 usage, 3 unreadable/corrupt input, 4 invalid input data, 5 output not writable, 130 interrupted (nothing partial left)."
)]
pub struct BasisArgs {
    /// Number of bands n (l = 0..n-1), 1..=8.
    #[arg(long, default_value_t = 5)]
    pub bands: usize,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size of each (l, m) panel in pixels (32..=512).
    #[arg(long, default_value_t = 120)]
    pub panel: usize,
}

/// `prtbake plot`.
pub fn run(a: &PlotArgs) -> Result<(), CliError> {
    let (img, out) = match &a.what {
        PlotCmd::Kernel(k) => (kernel(&k.bands)?, &k.output),
        PlotCmd::Basis(b) => (basis(b.bands, b.panel)?, &b.output),
    };
    write_png(out, &img)?;
    log::wrote(out, true);
    Ok(())
}

fn plot_err<E: std::fmt::Display>(e: E) -> CliError {
    CliError::Internal(format!("plotting failed: {e}"))
}

/// Line colours of the approximations (black is the exact kernel).
const COLOURS: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Samples of `θ` over [0, π] for every curve.
const SAMPLES: usize = 361;

/// A drawing area of the figure's bitmap.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// The kernel figure: `f(θ)` on the left, polar `r = |f(θ)|` on the right.
fn kernel(bands: &[usize]) -> Result<Rgb8, CliError> {
    if bands.is_empty()
        || bands.len() > COLOURS.len()
        || bands.iter().any(|&n| !(1..=64).contains(&n))
    {
        return Err(CliError::Usage(format!(
            "--bands {bands:?}: give 1 to {} band counts, each in 1..=64",
            COLOURS.len()
        )));
    }
    register_font().map_err(CliError::Internal)?;
    let k = KernelCurves::new(bands)?;
    let (w, h) = (1300u32, 600u32);
    let mut img = Rgb8::filled(w as usize, h as usize, [255; 3]);
    {
        let root = BitMapBackend::with_buffer(&mut img.data, (w, h)).into_drawing_area();
        let (left, right) = root.split_horizontally(700);
        k.draw_against_theta(&left)?;
        k.draw_polar(&right)?;
        root.present().map_err(plot_err)?;
    }
    Ok(img)
}

/// The exact kernel and its truncated expansions sampled over `θ`, and the expansions' range.
struct KernelCurves {
    theta: Vec<f64>,
    exact: Vec<f64>,
    /// (band count, values at `theta`), in the order of `--bands`.
    curves: Vec<(usize, Vec<f64>)>,
    lo: f64,
    hi: f64,
}

impl KernelCurves {
    fn new(bands: &[usize]) -> Result<Self, CliError> {
        let theta: Vec<f64> = (0..SAMPLES)
            .map(|i| PI * i as f64 / (SAMPLES - 1) as f64)
            .collect();
        let mut curves = Vec::new();
        for &n in bands {
            let zh = zonal::clamped_cosine_zh(n);
            let v = theta
                .iter()
                .map(|t| zonal::eval_zonal(&zh, t.cos().clamp(-1.0, 1.0)))
                .collect::<Result<Vec<f64>, _>>()
                .map_err(|e| CliError::Internal(e.to_string()))?;
            curves.push((n, v));
        }
        let exact: Vec<f64> = theta.iter().map(|t| t.cos().max(0.0)).collect();
        let (lo, hi) = curves
            .iter()
            .flat_map(|(_, v)| v.iter())
            .fold((0.0f64, 1.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        Ok(KernelCurves {
            theta,
            exact,
            curves,
            lo,
            hi,
        })
    }

    /// The left chart: every curve against `θ` in degrees, with a legend.
    fn draw_against_theta(&self, left: &Area) -> Result<(), CliError> {
        let name = |n: usize| format!("{n} bands (l <= {})", n - 1);
        let mut c = ChartBuilder::on(left)
            .caption("max(cos theta, 0) and its SH approximations", (FAMILY, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..180f64, (self.lo - 0.05)..(self.hi + 0.05))
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("theta (degrees from the normal)")
            .y_desc("value")
            .label_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        let deg = |i: usize| self.theta[i].to_degrees();
        c.draw_series(LineSeries::new(
            (0..SAMPLES).map(|i| (deg(i), 0.0)),
            RGBColor(120, 120, 120),
        ))
        .map_err(plot_err)?;
        c.draw_series(LineSeries::new(
            (0..SAMPLES).map(|i| (deg(i), self.exact[i])),
            BLACK.stroke_width(3),
        ))
        .map_err(plot_err)?
        .label("max(cos theta, 0)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(3)));
        for (k, (n, v)) in self.curves.iter().enumerate() {
            let col = COLOURS[k];
            c.draw_series(LineSeries::new(
                (0..SAMPLES).map(|i| (deg(i), v[i])),
                col.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(name(*n))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(2)));
        }
        c.configure_series_labels()
            .label_font((FAMILY, 16))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }

    /// The right chart, polar: the kernel's axis points up; r = |f(θ)| at angle θ from it,
    /// mirrored to both sides. Equal scales on both axes: the x range follows from the plotting
    /// area's pixel size, which without a chart caption is the area less margins and label areas.
    fn draw_polar(&self, right: &Area) -> Result<(), CliError> {
        let right = right.margin(8, 0, 0, 0);
        let right = right
            .titled("polar: r = |f(theta)|, dashed where f < 0", (FAMILY, 22))
            .map_err(plot_err)?;
        let (rw, rh) = right.dim_in_pixel();
        let (margin, xl, yl) = (12u32, 30u32, 40u32);
        let (pw, ph) = ((rw - 2 * margin - yl) as f64, (rh - 2 * margin - xl) as f64);
        let (y0, y1) = (-0.14, self.hi.max(1.0) + 0.06);
        let xr = 0.5 * (y1 - y0) * pw / ph;
        let mut p = ChartBuilder::on(&right)
            .margin(margin)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(-xr..xr, y0..y1)
            .map_err(plot_err)?;
        p.configure_mesh()
            .label_style((FAMILY, 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        let exact_polar = self.polar(&self.exact);
        p.draw_series(LineSeries::new(
            exact_polar.iter().map(|q| (q.0, q.1)),
            BLACK.stroke_width(3),
        ))
        .map_err(plot_err)?;
        for (k, (_, v)) in self.curves.iter().enumerate() {
            let col = COLOURS[k].stroke_width(2);
            let pts = self.polar(v);
            // Runs of one sign, each sharing its end point with the next so the curve is unbroken.
            let mut start = 0;
            while start + 1 < pts.len() {
                let neg = pts[start + 1].2;
                let mut end = start + 1;
                while end + 1 < pts.len() && pts[end + 1].2 == neg {
                    end += 1;
                }
                let run = pts[start..=end].iter().map(|q| (q.0, q.1));
                if neg {
                    p.draw_series(DashedLineSeries::new(run, 4, 3, col))
                        .map_err(plot_err)?;
                } else {
                    p.draw_series(LineSeries::new(run, col)).map_err(plot_err)?;
                }
                start = end;
            }
        }
        Ok(())
    }

    /// The curve `v` as polar points `(x, y, negative)`.
    fn polar(&self, v: &[f64]) -> Vec<(f64, f64, bool)> {
        // θ from -π to π (the left half mirrors the right), every 2nd sample: thick lines
        // through pixel-dense points come out ragged.
        const STEP: usize = 2;
        let half = (SAMPLES - 1) / STEP;
        (0..=2 * half)
            .map(|j| {
                let (i, s) = if j < half {
                    ((half - j) * STEP, -1.0)
                } else {
                    ((j - half) * STEP, 1.0)
                };
                let r = v[i].abs();
                (
                    s * r * self.theta[i].sin(),
                    r * self.theta[i].cos(),
                    v[i] < 0.0,
                )
            })
            .collect()
    }
}

/// Orthographic view of the basis surfaces: camera direction (towards the viewer) at azimuth
/// 35°, elevation 20°, asset `+z` up on screen.
fn view() -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (az, el) = (35f64.to_radians(), 20f64.to_radians());
    let c = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
    // right = z x c (normalised), up = c x right.
    let r = normalize([-c[1], c[0], 0.0]);
    let u = cross(c, r);
    (c, r, u)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    a.map(|x| x / n)
}

/// Colours of positive and negative lobes (linear-ish sRGB, before shading).
const POSITIVE: [f64; 3] = [60.0, 170.0, 75.0];
const NEGATIVE: [f64; 3] = [215.0, 55.0, 50.0];

/// The basis figure: `bands` rows, `2 bands - 1` columns, panel `(l, m)` at row `l`, column
/// `m + bands - 1`.
fn basis(bands: usize, panel: usize) -> Result<Rgb8, CliError> {
    if !(1..=8).contains(&bands) {
        return Err(CliError::Usage(format!("--bands {bands} must be in 1..=8")));
    }
    if !(32..=512).contains(&panel) {
        return Err(CliError::Usage(format!(
            "--panel {panel} must be in 32..=512"
        )));
    }
    // (θ, φ) grid; the basis at every vertex, once for all panels.
    let (nt, np) = (64usize, 128usize);
    let mut dirs = Vec::with_capacity((nt + 1) * (np + 1));
    for i in 0..=nt {
        let (st, ct) = (PI * i as f64 / nt as f64).sin_cos();
        for j in 0..=np {
            let (sp, cp) = (2.0 * PI * j as f64 / np as f64).sin_cos();
            dirs.push([st * cp, st * sp, ct]);
        }
    }
    let ys: Vec<Vec<f64>> = dirs.iter().map(|&d| sh::eval_basis_f64(bands, d)).collect();
    let (cam, right, up) = view();
    let light = normalize([
        cam[0] + 0.4 * up[0] - 0.3 * right[0],
        cam[1] + 0.4 * up[1] - 0.3 * right[1],
        cam[2] + 0.4 * up[2] - 0.3 * right[2],
    ]);

    let cols = 2 * bands - 1;
    let (title_h, label_h) = (54usize, 18usize);
    let cell_h = panel + label_h;
    let mut img = Rgb8::filled(cols * panel, title_h + bands * cell_h, [255; 3]);
    let mut labels = Vec::new();
    // Render each panel at twice the size and average 2x2 blocks (anti-aliasing).
    let ss = 2 * panel;
    for l in 0..bands {
        for m in -(l as i64)..=(l as i64) {
            let q = sh::index(l, m);
            let rmax = ys.iter().map(|y| y[q].abs()).fold(0.0, f64::max);
            let scale = 0.46 * ss as f64 / rmax;
            let centre = ss as f64 / 2.0;
            // Screen position (x right, y down), depth (larger is nearer), value.
            let verts: Vec<([f64; 3], [f64; 3], f64)> = dirs
                .iter()
                .zip(&ys)
                .map(|(&d, y)| {
                    let p = d.map(|x| x * y[q].abs());
                    (
                        [
                            centre + scale * dot(p, right),
                            centre - scale * dot(p, up),
                            dot(p, cam),
                        ],
                        p,
                        y[q],
                    )
                })
                .collect();
            let mut colour = vec![[255u8; 3]; ss * ss];
            let mut depth = vec![f64::NEG_INFINITY; ss * ss];
            let at = |i: usize, j: usize| i * (np + 1) + j;
            for i in 0..nt {
                for j in 0..np {
                    for tri in [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ] {
                        let [a, b, c] = tri.map(|k| &verts[k]);
                        let n = cross(
                            std::array::from_fn(|k| b.1[k] - a.1[k]),
                            std::array::from_fn(|k| c.1[k] - a.1[k]),
                        );
                        let nn = dot(n, n).sqrt();
                        if nn == 0.0 {
                            continue; // pole rows and zero crossings
                        }
                        let shade = 0.3 + 0.7 * (dot(n, light) / nn).abs();
                        let base = if a.2 + b.2 + c.2 >= 0.0 {
                            POSITIVE
                        } else {
                            NEGATIVE
                        };
                        let rgb = base.map(|v| (v * shade).round().min(255.0) as u8);
                        raster(&mut colour, &mut depth, ss, [a.0, b.0, c.0], rgb);
                    }
                }
            }
            let small: Vec<u8> = downsample2(&colour, ss);
            let (x0, y0) = (
                (m + bands as i64 - 1) as usize * panel,
                title_h + l * cell_h + label_h,
            );
            img.blit(&small, panel, panel, x0, y0);
            labels.push((
                (x0 + panel / 2) as i32 - 38,
                (y0 - label_h + 2) as i32,
                format!("l={l} m={m:+}"),
            ));
        }
    }
    labels.push((
        8,
        6,
        format!(
            "Real SH basis y_lm, l = 0..{} (rows), m = -l..l (columns): radius |y_lm|",
            bands - 1
        ),
    ));
    labels.push((
        8,
        28,
        "green > 0, red < 0; each panel scaled to its maximum; orthographic, +z up".to_string(),
    ));
    draw_labels(&mut img, &labels, 16.0).map_err(CliError::Internal)?;
    Ok(img)
}

/// Fills the screen triangle `v` (x, y, depth) with `rgb` where it is nearer than `depth`.
/// Pixel centres at `(x + ½, y + ½)`; both windings are drawn (the surfaces are two-sided).
fn raster(colour: &mut [[u8; 3]], depth: &mut [f64], size: usize, v: [[f64; 3]; 3], rgb: [u8; 3]) {
    let area =
        (v[1][0] - v[0][0]) * (v[2][1] - v[0][1]) - (v[2][0] - v[0][0]) * (v[1][1] - v[0][1]);
    if area.abs() < 1e-12 {
        return;
    }
    let lo = |k: usize| {
        v.iter()
            .map(|p| p[k])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize
    };
    let hi = |k: usize| {
        (v.iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .max(0.0) as usize)
            .min(size)
    };
    for y in lo(1)..hi(1) {
        for x in lo(0)..hi(0) {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let edge = |a: [f64; 3], b: [f64; 3]| {
                (b[0] - a[0]) * (py - a[1]) - (px - a[0]) * (b[1] - a[1])
            };
            let w = [
                edge(v[1], v[2]) / area,
                edge(v[2], v[0]) / area,
                edge(v[0], v[1]) / area,
            ];
            if w.iter().any(|&k| k < 0.0) {
                continue;
            }
            let z = w[0] * v[0][2] + w[1] * v[1][2] + w[2] * v[2][2];
            let k = y * size + x;
            if z > depth[k] {
                depth[k] = z;
                colour[k] = rgb;
            }
        }
    }
}

/// Averages 2x2 blocks of a square `size x size` image into packed RGB of half the size.
fn downsample2(px: &[[u8; 3]], size: usize) -> Vec<u8> {
    let h = size / 2;
    let mut out = Vec::with_capacity(3 * h * h);
    for y in 0..h {
        for x in 0..h {
            let at = |dx: usize, dy: usize| px[(2 * y + dy) * size + 2 * x + dx];
            let q = [at(0, 0), at(1, 0), at(0, 1), at(1, 1)];
            out.extend(
                (0..3).map(|c| ((q.iter().map(|p| p[c] as u32).sum::<u32>() + 2) / 4) as u8),
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_frame_is_orthonormal_with_z_up() {
        let (c, r, u) = view();
        for (a, b) in [(c, r), (c, u), (r, u)] {
            assert!(dot(a, b).abs() < 1e-15);
        }
        for a in [c, r, u] {
            assert!((dot(a, a) - 1.0).abs() < 1e-15);
        }
        // +z projects upwards on screen and has no horizontal component.
        assert!(dot([0.0, 0.0, 1.0], u) > 0.9 && dot([0.0, 0.0, 1.0], r).abs() < 1e-15);
    }

    #[test]
    fn raster_fills_the_inside_and_respects_depth() {
        let n = 8;
        let mut col = vec![[0u8; 3]; n * n];
        let mut dep = vec![f64::NEG_INFINITY; n * n];
        // A right triangle covering the lower-left half of the 8x8 image, depth 0.
        raster(
            &mut col,
            &mut dep,
            n,
            [[0.0, 0.0, 0.0], [0.0, 8.0, 0.0], [8.0, 8.0, 0.0]],
            [1, 1, 1],
        );
        let filled = col.iter().filter(|c| c[0] == 1).count();
        // Pixel centres strictly below the diagonal: 28, and the 8 on it (edge weights 0).
        assert_eq!(filled, 36);
        // A farther triangle over it changes nothing; a nearer one wins.
        raster(
            &mut col,
            &mut dep,
            n,
            [[0.0, 0.0, -1.0], [8.0, 8.0, -1.0], [0.0, 8.0, -1.0]],
            [2, 2, 2],
        );
        assert_eq!(col.iter().filter(|c| c[0] == 2).count(), 0);
        raster(
            &mut col,
            &mut dep,
            n,
            [[0.0, 0.0, 1.0], [8.0, 8.0, 1.0], [0.0, 8.0, 1.0]],
            [3, 3, 3],
        );
        assert_eq!(col.iter().filter(|c| c[0] == 3).count(), 36);
    }
}
