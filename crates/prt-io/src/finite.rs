//! The one check every reader makes of its coordinates, colours and texture coordinates: is any
//! component NaN or infinite? A reader refuses the first such value, naming it.

/// The index and value of the first array of `values` with a NaN or infinite component.
pub(crate) fn first_non_finite<T: Copy + Into<f64>, const N: usize>(
    values: &[[T; N]],
) -> Option<(usize, [T; N])> {
    values
        .iter()
        .position(|v| v.iter().any(|&c| !c.into().is_finite()))
        .map(|i| (i, values[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_first_nan_or_infinity() {
        assert_eq!(first_non_finite::<f32, 2>(&[]), None);
        assert_eq!(first_non_finite(&[[0.0f32, 1.0], [2.0, 3.0]]), None);
        let v = [
            [0.0f64, 1.0, 2.0],
            [f64::INFINITY, 0.0, 0.0],
            [f64::NAN, 0.0, 0.0],
        ];
        assert_eq!(first_non_finite(&v), Some((1, v[1])));
        let nan = first_non_finite(&[[1.0f32; 3], [1.0, f32::NAN, 1.0]]).unwrap();
        assert_eq!(nan.0, 1);
    }
}
