//! The baked input of a preview: geometry, shading normals and transfer, per element and, for
//! texture bakes, per texel (layout in the module docs of [`crate::preview`]).

use crate::transfer::Transfer;

/// One bake's geometry and transfer, in the layout the preview shades (module docs).
#[derive(Debug, Clone)]
pub struct Baked {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Unit shading normal of every triangle corner.
    pub corner_normals: Vec<[[f32; 3]; 3]>,
    /// Element of every triangle corner.
    pub corner_elem: Vec<[u32; 3]>,
    /// Diffuse transfer of every element: its points are the elements, its bands and channels
    /// (1 grey, 3 RGB) the bake's.
    pub transfer: Transfer<f32>,
    /// Glossy matrices of every element (1 or 3 channels).
    pub matrix: Option<Transfer<f32>>,
    /// Per element: the bake's standard error estimate of the transfer (L2 over coefficients).
    pub error: Option<Vec<f32>>,
    /// Per-texel transfer sources (module docs: "Per-texel transfer"); empty when every
    /// triangle shades from its elements.
    pub textures: Vec<TexelTransfer>,
    /// Empty, or one entry per triangle: the texture (index into `textures`) it shades from and
    /// its corners' UVs; `None` for a triangle that shades from its elements.
    pub triangle_texture: Vec<Option<(u32, [[f32; 2]; 3])>>,
}

/// One texture of per-texel transfer, with the texel conventions of [`crate::texture`] (texel
/// `(i, j)` at index `j * width + i`, row 0 at `v = 1`, gutters already filled).
#[derive(Debug, Clone)]
pub struct TexelTransfer {
    pub width: u32,
    pub height: u32,
    /// One point per texel, with the bands and [`Baked::channels`] of the bake it belongs to.
    pub transfer: Transfer<f32>,
    /// Per texel: the bake's error estimate (the `error` channel).
    pub error: Option<Vec<f32>>,
}

impl TexelTransfer {
    /// Texels in the texture.
    pub fn texels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

impl Baked {
    pub fn bands(&self) -> usize {
        self.transfer.bands()
    }

    /// 1 (grey) or 3 (RGB).
    pub fn channels(&self) -> usize {
        self.transfer.channels()
    }

    /// Elements the transfer is stored per.
    pub fn elements(&self) -> usize {
        self.transfer.points()
    }

    /// The texture and the UV at barycentric `weights` of triangle `tri`, for a triangle that
    /// shades from a texture.
    pub fn texture_uv(&self, tri: u32, weights: [f64; 3]) -> Option<(usize, [f64; 2])> {
        let (k, c) = (*self.triangle_texture.get(tri as usize)?)?;
        let mut uv = [0.0; 2];
        for (w, c) in weights.iter().zip(c) {
            uv[0] += w * f64::from(c[0]);
            uv[1] += w * f64::from(c[1]);
        }
        Some((k as usize, uv))
    }

    /// Axis-aligned bounds of the points the triangles use.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &v in t {
                let p = self.positions[v as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] as f64);
                    hi[k] = hi[k].max(p[k] as f64);
                }
            }
        }
        (lo, hi)
    }
}
