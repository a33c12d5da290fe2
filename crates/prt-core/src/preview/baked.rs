//! The baked input of a preview: geometry, shading normals and transfer, per element.

/// One bake's geometry and transfer, in the layout the preview shades (module docs).
#[derive(Debug, Clone)]
pub struct Baked {
    pub bands: usize,
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Unit shading normal of every triangle corner.
    pub corner_normals: Vec<[[f32; 3]; 3]>,
    /// Element of every triangle corner.
    pub corner_elem: Vec<[u32; 3]>,
    pub elements: usize,
    /// 1 (grey) or 3 (RGB).
    pub channels: usize,
    /// `[element][channel][coefficient]`.
    pub transfer: Vec<f32>,
    /// `(channels, [element][channel][row][column])`.
    pub matrix: Option<(usize, Vec<f32>)>,
    /// Per element: the bake's standard error estimate of the transfer (L2 over coefficients).
    pub error: Option<Vec<f32>>,
}

impl Baked {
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
