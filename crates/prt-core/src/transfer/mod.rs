//! Transfer data with its layout ([`Transfer`]): per point (a bake point, a USD element, a
//! texel) and per colour channel, a transfer vector of `n²` SH coefficients or a transfer matrix
//! of `n² x n²` entries for `n` bands (row-major, `L_in = M L`: row = output coefficient of
//! the transferred radiance, column = input coefficient of the lighting).
//!
//! In memory the layout is always `[point][channel][value]`: a point's channel is one
//! contiguous vector (or matrix), which is what dot products with lighting read. USD stores
//! `[element][value][channel]` instead (`float3[]` for RGB: one triple per coefficient, the
//! contract of `prt_io::usd::primvars`); [`Transfer::to_usd`] and [`Transfer::from_usd`] are the
//! only conversions between the two.

/// Whether each point's channel holds a transfer vector or a transfer matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// `n²` coefficients (diffuse transfer, its noise and bias).
    Vectors,
    /// `n² x n²` entries, row-major (glossy transfer).
    Matrices,
}

/// What a [`Transfer`] holds per point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub bands: usize,
    /// Colour channels: 1 (grey) or 3 (RGB).
    pub channels: usize,
    pub shape: Shape,
}

impl Layout {
    pub fn vectors(bands: usize, channels: usize) -> Layout {
        Layout {
            bands,
            channels,
            shape: Shape::Vectors,
        }
    }

    pub fn matrices(bands: usize, channels: usize) -> Layout {
        Layout {
            bands,
            channels,
            shape: Shape::Matrices,
        }
    }

    /// SH coefficients, `n²`.
    pub fn coefficients(&self) -> usize {
        self.bands * self.bands
    }

    /// Values per point and channel: `n²` for vectors, `n⁴` for matrices.
    pub fn width(&self) -> usize {
        match self.shape {
            Shape::Vectors => self.coefficients(),
            Shape::Matrices => self.coefficients().pow(2),
        }
    }

    /// Values per point (every channel).
    pub fn stride(&self) -> usize {
        self.channels * self.width()
    }
}

/// Transfer values that do not fit their [`Layout`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransferError {
    #[error("{bands} bands and {channels} channels: both must be at least 1")]
    Empty { bands: usize, channels: usize },
    #[error("{got} values do not fill whole points of {channels} channels x {width} values")]
    Length {
        got: usize,
        channels: usize,
        width: usize,
    },
}

/// The scalar types transfer is kept in: f64 while baking, f32 in files and previews.
pub trait Value: Copy + Default + PartialEq + Send + Sync + 'static {
    fn to_f32(self) -> f32;
}

impl Value for f32 {
    fn to_f32(self) -> f32 {
        self
    }
}

impl Value for f64 {
    fn to_f32(self) -> f32 {
        self as f32
    }
}

/// Transfer of a set of points, `[point][channel][value]` (module docs). Reads as the slice of
/// all its values in that order (`Deref`); the length is fixed by the layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer<T> {
    layout: Layout,
    values: Vec<T>,
}

impl<T> Default for Transfer<T> {
    /// No points of grey one-band vectors.
    fn default() -> Self {
        Transfer {
            layout: Layout::vectors(1, 1),
            values: Vec::new(),
        }
    }
}

impl<T> std::ops::Deref for Transfer<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.values
    }
}

impl<T> std::ops::DerefMut for Transfer<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.values
    }
}

impl<'a, T> IntoIterator for &'a Transfer<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.values.iter()
    }
}

fn check_layout(layout: Layout, len: usize) -> Result<(), TransferError> {
    if layout.bands == 0 || layout.channels == 0 {
        return Err(TransferError::Empty {
            bands: layout.bands,
            channels: layout.channels,
        });
    }
    if len % layout.stride() != 0 {
        return Err(TransferError::Length {
            got: len,
            channels: layout.channels,
            width: layout.width(),
        });
    }
    Ok(())
}

impl<T: Value> Transfer<T> {
    /// `values` in the layout `[point][channel][value]`; errors on a band or channel count of 0
    /// and on values that do not fill whole points.
    pub fn new(layout: Layout, values: Vec<T>) -> Result<Self, TransferError> {
        check_layout(layout, values.len())?;
        Ok(Transfer { layout, values })
    }

    /// `points` points of zeros. Panics on a band or channel count of 0.
    pub fn zeros(layout: Layout, points: usize) -> Self {
        check_layout(layout, 0).expect("a transfer layout needs bands and channels");
        Transfer {
            layout,
            values: vec![T::default(); points * layout.stride()],
        }
    }

    /// No points yet, room for `points` ([`Transfer::push_point`]). Panics on a band or
    /// channel count of 0.
    pub fn with_capacity(layout: Layout, points: usize) -> Self {
        check_layout(layout, 0).expect("a transfer layout needs bands and channels");
        Transfer {
            layout,
            values: Vec::with_capacity(points * layout.stride()),
        }
    }

    /// Appends one point: `[channel][value]`, exactly [`Layout::stride`] values (panics
    /// otherwise: a point is whole or absent).
    pub fn push_point(&mut self, values: impl IntoIterator<Item = T>) {
        let before = self.values.len();
        self.values.extend(values);
        assert_eq!(
            self.values.len() - before,
            self.layout.stride(),
            "a transfer point of the wrong length"
        );
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The values in place, `[point][channel][value]` (their number, hence the layout, is
    /// fixed).
    pub fn values_mut(&mut self) -> &mut [T] {
        &mut self.values
    }

    pub fn bands(&self) -> usize {
        self.layout.bands
    }

    pub fn channels(&self) -> usize {
        self.layout.channels
    }

    /// SH coefficients, `n²`.
    pub fn coefficients(&self) -> usize {
        self.layout.coefficients()
    }

    /// Number of points.
    pub fn points(&self) -> usize {
        self.values.len() / self.layout.stride()
    }

    /// The vector (or row-major matrix) of `point`, channel `c`.
    pub fn of(&self, point: usize, c: usize) -> &[T] {
        let w = self.layout.width();
        &self.values[(point * self.layout.channels + c) * w..][..w]
    }

    /// Channel `k` of RGB at `point`: channel `k` of RGB transfer, the one channel of grey.
    pub fn of_rgb(&self, point: usize, k: usize) -> &[T] {
        self.of(point, k.min(self.layout.channels - 1))
    }

    /// Every channel of `point`, `[channel][value]`.
    pub fn point(&self, point: usize) -> &[T] {
        let s = self.layout.stride();
        &self.values[point * s..][..s]
    }

    /// Every point in order, `[channel][value]` each.
    pub fn iter_points(&self) -> std::slice::ChunksExact<'_, T> {
        self.values.chunks_exact(self.layout.stride())
    }

    pub fn into_values(self) -> Vec<T> {
        self.values
    }

    /// The points `points` in that order (repeats allowed), as f32 (the precision files and
    /// previews keep).
    pub fn f32_at(&self, points: &[u32]) -> Transfer<f32> {
        let mut out = Transfer::with_capacity(self.layout, points.len());
        for &p in points {
            out.values
                .extend(self.point(p as usize).iter().map(|x| x.to_f32()));
        }
        out
    }

    /// Every point with `channels` channels: grey widened to RGB (its one channel repeated),
    /// unchanged when it already has them. Panics on narrowing RGB.
    pub fn widened(&self, channels: usize) -> Transfer<T> {
        assert!(channels >= self.layout.channels, "transfer narrowed");
        let layout = Layout {
            channels,
            ..self.layout
        };
        let mut out = Transfer::with_capacity(layout, self.points());
        for p in 0..self.points() {
            for c in 0..channels {
                out.values.extend_from_slice(self.of_rgb(p, c));
            }
        }
        out
    }

    /// Appends every point of `other` (same layout; panics otherwise).
    pub fn append(&mut self, other: &Transfer<T>) {
        assert_eq!(self.layout, other.layout, "appending another layout");
        self.values.extend_from_slice(&other.values);
    }

    /// The values in USD's element layout `[element][value][channel]`, one element per point
    /// (module docs), as f32.
    pub fn to_usd(&self) -> Vec<f32> {
        let (ch, w) = (self.layout.channels, self.layout.width());
        let mut out = Vec::with_capacity(self.values.len());
        for p in self.iter_points() {
            for i in 0..w {
                out.extend((0..ch).map(|c| p[c * w + i].to_f32()));
            }
        }
        out
    }
}

impl Transfer<f32> {
    /// Transfer from values in USD's element layout `[element][value][channel]` (module docs);
    /// errors as [`Transfer::new`].
    pub fn from_usd(layout: Layout, usd: &[f32]) -> Result<Self, TransferError> {
        check_layout(layout, usd.len())?;
        let (ch, w) = (layout.channels, layout.width());
        let mut values = Vec::with_capacity(usd.len());
        for e in usd.chunks_exact(layout.stride()) {
            for c in 0..ch {
                values.extend((0..w).map(|i| e[i * ch + c]));
            }
        }
        Ok(Transfer { layout, values })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usd_layout_interleaves_the_channels_per_coefficient() {
        // Two points of 2-band RGB vectors: value = 100 p + 10 c + i.
        let l = Layout::vectors(2, 3);
        let v: Vec<f64> = (0..2)
            .flat_map(|p| {
                (0..3).flat_map(move |c| (0..4).map(move |i| (100 * p + 10 * c + i) as f64))
            })
            .collect();
        let t = Transfer::new(l, v).unwrap();
        assert_eq!(
            (t.points(), t.of(1, 2)),
            (2, &[120.0, 121.0, 122.0, 123.0][..])
        );
        let usd = t.to_usd();
        // [element][coefficient][channel].
        assert_eq!(&usd[..6], &[0.0, 10.0, 20.0, 1.0, 11.0, 21.0]);
        assert_eq!(usd[12 + 3 * 3 + 2], 123.0);
        let back = Transfer::from_usd(l, &usd).unwrap();
        assert_eq!(back.into_values(), t.f32_at(&[0, 1]).into_values());
    }

    #[test]
    fn matrices_and_grey_keep_their_order() {
        let l = Layout::matrices(2, 1);
        assert_eq!((l.width(), l.stride()), (16, 16));
        let v: Vec<f32> = (0..32).map(|x| x as f32).collect();
        let t = Transfer::new(l, v.clone()).unwrap();
        assert_eq!(t.to_usd(), v);
        assert_eq!(t.of(1, 0)[0], 16.0);
        assert_eq!(t.of_rgb(1, 2), t.of(1, 0));
        let w = t.widened(3);
        assert_eq!((w.channels(), w.points(), w.of(1, 2)), (3, 2, t.of(1, 0)));
    }

    #[test]
    fn lengths_that_do_not_fill_points_are_errors() {
        let e = Transfer::new(Layout::vectors(2, 3), vec![0.0f64; 13]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "13 values do not fill whole points of 3 channels x 4 values"
        );
        assert!(Transfer::from_usd(Layout::matrices(2, 1), &[0.0; 15]).is_err());
        assert!(matches!(
            Transfer::<f32>::new(Layout::vectors(0, 1), vec![]),
            Err(TransferError::Empty { .. })
        ));
        let mut t = Transfer::with_capacity(Layout::vectors(1, 3), 2);
        t.push_point([1.0f32, 2.0, 3.0]);
        let grey = Transfer::new(Layout::vectors(1, 1), vec![4.0f32]).unwrap();
        t.append(&grey.widened(3));
        assert_eq!(&t[..], &[1.0, 2.0, 3.0, 4.0, 4.0, 4.0]);
    }
}
