//! The bounce operator as a plain sparse matrix (compressed sparse rows): the solver's
//! [`BounceRows`] for tests and small systems (the bake's own is `bounce/hits.rs`'s hits).

use crate::bake::solve::rows::{BounceRows, VectorElement};

/// The hit matrix `H` in compressed sparse row form.
#[derive(Debug, Clone, Default)]
pub struct HitMatrix {
    offsets: Vec<usize>,
    cols: Vec<u32>,
    weights: Vec<f64>,
}

impl HitMatrix {
    /// Builds from per-row `(column, weight)` lists (already merged and sorted by column).
    pub fn from_rows(rows: Vec<Vec<(u32, f64)>>) -> Self {
        let mut m = HitMatrix {
            offsets: Vec::with_capacity(rows.len() + 1),
            ..Default::default()
        };
        m.offsets.push(0);
        for r in rows {
            for (c, w) in r {
                m.cols.push(c);
                m.weights.push(w);
            }
            m.offsets.push(m.cols.len());
        }
        m
    }

    /// Number of rows (points).
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Row `p`: its columns and weights.
    pub fn row(&self, p: usize) -> (&[u32], &[f64]) {
        let (s, e) = (self.offsets[p], self.offsets[p + 1]);
        (&self.cols[s..e], &self.weights[s..e])
    }

    /// Row sum (the occluded fraction of the point's samples).
    pub fn row_sum(&self, p: usize) -> f64 {
        self.weights[self.offsets[p]..self.offsets[p + 1]]
            .iter()
            .sum()
    }
}

impl BounceRows for HitMatrix {
    fn rows(&self) -> usize {
        HitMatrix::rows(self)
    }

    fn row_sum(&self, p: usize) -> f64 {
        HitMatrix::row_sum(self, p)
    }

    fn gather<T: VectorElement>(&self, p: usize, x: &[T], ncols: usize, out: &mut [f64]) {
        out.fill(0.0);
        for k in self.offsets[p]..self.offsets[p + 1] {
            let j = self.cols[k] as usize;
            let w = self.weights[k];
            for (oc, xc) in out.iter_mut().zip(&x[j * ncols..(j + 1) * ncols]) {
                *oc += w * (*xc).into();
            }
        }
    }
}
