//! The result of a bake ([`BakeOutput`]): transfer per bake point in the layouts of the module
//! docs of [`super`], and how to read it.

use crate::bake::estimate::parts::{with_solve_error, worst_channel_norm};
use crate::bake::plan::BakePlan;
use crate::bake::points::mesh::BakePoints;
use crate::bake::report::BakeReport;
use crate::transfer::Transfer;

/// The result of a bake.
#[derive(Debug, Clone)]
pub struct BakeOutput {
    pub bands: usize,
    /// Colour channels of the diffuse transfer: 1 (grey) or 3 (RGB).
    pub channels: usize,
    pub points: BakePoints,
    /// Diffuse transfer, `channels` vectors per point.
    pub transfer: Transfer<f64>,
    /// Direct (shadowed, no bounce) transfer in the layout of `transfer`, kept when bounces ran.
    pub direct: Option<Transfer<f64>>,
    /// Standard error of the direct diffuse transfer, one vector per point (1 channel), scaled
    /// by the point's largest albedo channel (0 where computed exactly).
    pub stderr: Transfer<f64>,
    /// 1-sigma noise of `transfer` (direct and bounce gather), in its layout.
    pub noise: Transfer<f64>,
    /// Estimated bias of `transfer` from the bounce gather's discretisation, signed, in its
    /// layout (zero without bounces).
    pub bias: Transfer<f64>,
    /// Bound on every coefficient's error from the interreflection solve (see
    /// [`crate::bake::ErrorParts::solve`]; 0 without one).
    pub solve_error: f64,
    /// Glossy matrices (`glossy_channels` per point), if requested.
    pub glossy: Option<Transfer<f64>>,
    /// Standard error of every glossy matrix entry, same layout (0 where computed exactly).
    pub glossy_stderr: Option<Transfer<f64>>,
    /// Channels of the glossy matrices: 1, or 3 for interreflected RGB.
    pub glossy_channels: usize,
    /// Transfer at the bake's surface points (texels), in their order ([`Bake::with_surface_points`](crate::bake::Bake::with_surface_points)).
    pub surface: Option<crate::bake::SurfaceTransfer>,
    pub plan: BakePlan,
    pub report: BakeReport,
}

impl BakeOutput {
    /// Number of coefficients, `bands²`.
    pub fn coefficients(&self) -> usize {
        self.bands * self.bands
    }

    /// Transfer vector of `point`, channel `c` (0 for grey).
    pub fn transfer_of(&self, point: usize, c: usize) -> &[f64] {
        self.transfer.of(point, c)
    }

    /// Exit radiance RGB at `point` under lighting `light` (SH of any band count: coefficients
    /// beyond the bake's bands are ignored, missing ones count as zero).
    pub fn exit_radiance(&self, point: usize, light: &[f64]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let t = self.transfer.of_rgb(point, c);
            *o = t.iter().zip(light).map(|(a, b)| a * b).sum();
        }
        out
    }

    /// Exit radiance RGB at `point` under RGB lighting `light` (`[coefficient][channel]`, as a
    /// probe projects): channel `k` dots its transfer (grey transfer: the one vector) with the
    /// light's channel `k`; coefficients beyond either's length count as zero.
    pub fn exit_radiance_rgb(&self, point: usize, light: &[[f64; 3]]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let t = self.transfer.of_rgb(point, k);
            *o = t.iter().zip(light).map(|(t, l)| t * l[k]).sum();
        }
        out
    }

    /// Total error of `point`'s transfer: the L2 norm over the coefficients of
    /// `sqrt(noise² + bias² + solve_error²)`, for its largest channel
    /// (`primvars:prt:transferError`).
    pub fn transfer_error(&self, point: usize) -> f64 {
        let parts: [&[f64]; 2] = [&self.noise, &self.bias];
        let nc = self.coefficients();
        let norm = worst_channel_norm(&parts, self.channels, nc, point);
        with_solve_error(norm, nc, self.solve_error)
    }

    /// Estimated 1-sigma error of [`BakeOutput::exit_radiance`] at `point` under RGB lighting
    /// `light` (`[coefficient][channel]`): the bias `Σ_i b_i L_i` adds coherently, the noise of
    /// the coefficients in quadrature (taken as independent), and the solve's bound as its worst
    /// case `solve_error Σ_i |L_i|`: `sqrt(bias² + noise² + solve²)`.
    pub fn exit_radiance_error(&self, point: usize, light: &[[f64; 3]]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let (bias, noise) = (self.bias.of_rgb(point, k), self.noise.of_rgb(point, k));
            let (mut b, mut n2, mut l1) = (0.0, 0.0, 0.0);
            for ((l, bi), ni) in light.iter().zip(bias).zip(noise) {
                b += bi * l[k];
                n2 += (ni * l[k]).powi(2);
                l1 += l[k].abs();
            }
            let s = self.solve_error * l1;
            *o = (b * b + n2 + s * s).sqrt();
        }
        out
    }

    /// Glossy matrix of `point`, channel `c`, row-major.
    pub fn glossy_of(&self, point: usize, c: usize) -> Option<&[f64]> {
        self.glossy.as_ref().map(|g| g.of(point, c))
    }
}
