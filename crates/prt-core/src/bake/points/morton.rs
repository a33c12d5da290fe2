//! Z-order (Morton) curves: an order of points in which neighbours in the order are neighbours
//! in space. The bake traces its points in this order (consecutive rays of a thread start close
//! together and walk the same part of the BVH, which stays in cache) and solves in it (a sparse
//! product reads its vector at nearby points), whatever the asset's vertex order.

/// The indices `0..n` sorted by the 63-bit Morton code of `position(i)` in the points' bounding
/// cube (ties by index: deterministic).
pub(crate) fn morton_order(n: usize, position: impl Fn(usize) -> glam::Vec3) -> Vec<usize> {
    let pos: Vec<glam::Vec3> = (0..n).map(position).collect();
    let (lo, hi) = pos.iter().fold(
        (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let extent = (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let mut keyed: Vec<(u64, usize)> = pos
        .iter()
        .enumerate()
        .map(|(i, x)| (morton3(((*x - lo) / extent).to_array()), i))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// The 63-bit Morton code of a point of the unit cube (21 bits per axis, x lowest).
fn morton3(p: [f32; 3]) -> u64 {
    fn spread(v: u64) -> u64 {
        // Moves bit k of a 21-bit value to bit 3k.
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let q = |c: f32| ((c.clamp(0.0, 1.0) * 2_097_151.0) as u64).min(2_097_151);
    spread(q(p[0])) | spread(q(p[1])) << 1 | spread(q(p[2])) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_order_follows_the_curve() {
        // Four corners of a square: the Z visits (0,0), (1,0), (0,1), (1,1).
        let p = [
            glam::Vec3::new(1.0, 1.0, 0.0),
            glam::Vec3::new(0.0, 0.0, 0.0),
            glam::Vec3::new(0.0, 1.0, 0.0),
            glam::Vec3::new(1.0, 0.0, 0.0),
        ];
        assert_eq!(morton_order(4, |i| p[i]), vec![1, 3, 2, 0]);
        assert_eq!(morton_order(0, |i| p[i]), Vec::<usize>::new());
    }

    #[test]
    fn morton_code_interleaves_the_axes() {
        assert_eq!(morton3([0.0; 3]), 0);
        // The top bit of x, y and z: bits 60, 61 and 62.
        let half = 1_048_576.0 / 2_097_151.0;
        assert_eq!(morton3([half, 0.0, 0.0]), 1 << 60);
        assert_eq!(morton3([0.0, half, 0.0]), 1 << 61);
        assert_eq!(morton3([0.0, 0.0, half]), 1 << 62);
        assert_eq!(morton3([1.0; 3]), (1 << 63) - 1);
    }
}
