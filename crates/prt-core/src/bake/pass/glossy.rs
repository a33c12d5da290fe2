//! Glossy transfer matrices at one point (phase 3 of the bake): `M_ij = ∫_H L_j→i(ω)` with
//! row `i` the incident coefficient and column `j` the source coefficient, over the point's upper
//! hemisphere.
//!
//! # Estimator
//! Directions `ω_k` are uniform over the hemisphere (density `1 / 2π`), so
//! `M ≈ (2π / m) Σ_k y(ω_k) g(ω_k)ᵀ` where `g(ω) = y(ω)` for an unoccluded direction (distant
//! light arrives as is), and for a blocked one `g` is zero when shadowed or, interreflected, the
//! solved diffuse transfer interpolated at the hit ([`crate::bake::gather::hit::interpolate_transfer`]): the
//! light the hit point sends back. Replicates give the standard error as in
//! [`crate::bake::sampling::replicates`]. Points that trace nothing get the exact unshadowed matrix
//! ([`crate::bake::analytic::transfer::unshadowed_glossy`]), zero without a normal.

use crate::bake::gather::hit::interpolate_transfer;
use crate::bake::pass::PassContext;
use crate::bake::sampling::replicates::replicate_mean;
use crate::bake::{analytic::transfer, sampling};
use crate::tracer::{Hit, Ray};
use std::f64::consts::PI;
use std::time::Instant;

/// Glossy matrices of one point, computed shard-side (bakes that do not interreflect).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointGlossy {
    /// The glossy transfer matrices, `[channel][row][column]` (row = incident coefficient,
    /// column = source coefficient).
    pub matrices: Vec<f64>,
    /// Standard error of every entry of `matrices` over the replicates, same layout.
    pub std_error: Vec<f64>,
    /// Rays traced for the point.
    pub rays: u64,
    /// Thread seconds in tracer calls (report only, never in the output).
    pub tracer_seconds: f64,
    /// Thread seconds of the whole point (report only, never in the output).
    pub seconds: f64,
}

/// What a blocked glossy direction brings.
#[derive(Debug, Clone, Copy)]
pub(crate) enum GlossyLight<'a> {
    /// Nothing: one matrix per point (shadowed glossy).
    Shadowed,
    /// The solved diffuse transfer `[point][channel][coefficient]` of `channels` channels at the
    /// hit: one matrix per channel.
    Interreflected {
        transfer: &'a [f64],
        channels: usize,
    },
}

impl GlossyLight<'_> {
    /// Matrices per point.
    pub fn channels(&self) -> usize {
        match self {
            GlossyLight::Shadowed => 1,
            GlossyLight::Interreflected { channels, .. } => *channels,
        }
    }
}

/// Where a glossy matrix is estimated: a bake point or a surface point (a texel).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GlossySite {
    pub origin: glam::Vec3,
    pub normal: Option<glam::DVec3>,
    /// Traces rays (else the matrix is the exact unshadowed one).
    pub traced: bool,
    /// Seeds the scrambles: the point's index in its sample `stream`.
    pub index: u32,
    pub stream: sampling::Stream,
}

/// Phase 3 (and the surface points' matrices): the context and what blocked directions bring.
#[derive(Clone, Copy)]
pub(crate) struct GlossyPass<'a> {
    pub cx: PassContext<'a>,
    pub light: GlossyLight<'a>,
}

impl GlossyPass<'_> {
    /// Glossy matrices of bake point `p` and their standard errors, from `samples` samples (0:
    /// the most the settings allow); hits gather on the gather mesh.
    pub(crate) fn point(&self, p: usize, samples: usize) -> PointGlossy {
        let bake = self.cx.bake;
        let site = GlossySite {
            origin: bake.origin(p),
            normal: bake.points.normal[p],
            traced: bake.work.traced_glossy[p],
            index: p as u32,
            stream: sampling::Stream::Glossy,
        };
        self.at(site, samples)
    }

    /// Glossy matrices at `site` (see [`GlossyPass::point`]).
    pub(crate) fn at(&self, site: GlossySite, samples: usize) -> PointGlossy {
        let PassContext {
            bake,
            tracer,
            ev,
            gather: g,
        } = self.cx;
        let light = self.light;
        let nc = ev.len();
        let n2 = nc * nc;
        let gch = light.channels();
        let mut out = vec![0.0; gch * n2];
        let Some(n) = site.normal else {
            return PointGlossy {
                matrices: out,
                std_error: vec![0.0; gch * n2],
                ..Default::default()
            };
        };
        if !site.traced {
            transfer::unshadowed_glossy(ev, n, &mut out[..n2]);
            for c in 1..gch {
                out.copy_within(0..n2, c * n2);
            }
            return PointGlossy {
                matrices: out,
                std_error: vec![0.0; gch * n2],
                ..Default::default()
            };
        }
        let s = &bake.settings;
        let reps = s.replicates;
        let total = if samples > 0 {
            samples
        } else {
            s.samples_bounds().1
        };
        let m = total.div_ceil(reps);
        let origin = site.origin;
        let (t, b) = n.any_orthonormal_pair();
        let cp = &bake.points.corner_points;
        let interreflect = matches!(light, GlossyLight::Interreflected { .. });
        let mut acc = vec![0.0; reps * gch * n2];
        let mut y = vec![0.0; nc];
        let mut th = vec![0.0; nc];
        let mut rays = Vec::with_capacity(m);
        let mut dirs = Vec::with_capacity(m);
        let mut hits = vec![None; m];
        let mut occl = vec![false; m];
        let mut tracer_seconds = 0.0;
        for r in 0..reps {
            let seeds = sampling::scramble_seeds(s.seed, site.index, r as u32, site.stream);
            dirs.clear();
            rays.clear();
            for i in 0..m {
                let l = sampling::uniform_hemisphere(s.strategy.point(i as u32, seeds));
                let d = t * l.x + b * l.y + n * l.z;
                dirs.push(d);
                rays.push(Ray::new(origin, d.as_vec3()));
            }
            let a = &mut acc[r * gch * n2..(r + 1) * gch * n2];
            let clock = Instant::now();
            if interreflect {
                tracer.intersect_batch(&rays, &mut hits);
            } else {
                tracer.occluded_batch(&rays, &mut occl);
            }
            tracer_seconds += clock.elapsed().as_secs_f64();
            for k in 0..m {
                let blocked = if interreflect {
                    hits[k].is_some()
                } else {
                    occl[k]
                };
                ev.eval_unit_unchecked(dirs[k].to_array(), &mut y);
                if !blocked {
                    for c in 0..gch {
                        transfer::add_outer(&mut a[c * n2..(c + 1) * n2], &y, &y, 1.0);
                    }
                } else if let (
                    Some(Hit { tri, u, v, .. }),
                    GlossyLight::Interreflected {
                        transfer: solved,
                        channels,
                    },
                ) = (hits[k], light)
                {
                    if tri as usize >= cp.len() {
                        continue;
                    }
                    let (corners, w) = g.locate(cp, tri, u, v);
                    for c in 0..gch {
                        interpolate_transfer(solved, channels, &corners, w, c, &mut th);
                        transfer::add_outer(&mut a[c * n2..(c + 1) * n2], &y, &th, 1.0);
                    }
                }
            }
        }
        // Hemisphere measure 2π, uniform density: weight 2π / samples.
        let len = gch * n2;
        let (mean, se) = replicate_mean(&acc, reps, len, m);
        for (o, v) in out.iter_mut().zip(&mean) {
            *o = 2.0 * PI * v;
        }
        let se = se.into_iter().map(|x| 2.0 * PI * x).collect();
        PointGlossy {
            matrices: out,
            std_error: se,
            rays: (m * reps) as u64,
            tracer_seconds,
            seconds: 0.0,
        }
    }
}
