//! Environment maps: the direction <-> texel mappings of lat-long, cube, cross and disk images,
//! their texel solid angles, and their projection onto SH.
//!
//! # Conventions shared by every layout
//!
//! - **Frame.** Directions are in the **asset frame**: x, y, z as stored in the asset, which is
//!   also the SH frame of [`crate::sh`] (z the SH polar axis). A layout never swizzles axes on its
//!   own account: a y-up lat-long puts its image "up" on asset +y, a cube map's +Y face is asset
//!   +y. Aligning an environment with a stage whose up axis differs is a rotation applied by the
//!   caller.
//! - **Image coordinates.** Texel `(x, y)` is column `x` (left to right) and row `y` (**row 0 on
//!   top**), row-major storage. `s = (x + ½)/W` and `t = (y + ½)/H` are the texel centre's
//!   normalised coordinates, `t` growing downwards. Directions returned are unit length; directions
//!   taken may have any non-zero finite length (zero or non-finite is
//!   [`crate::sh::ShError::BadDirection`]).
//! - **Texel -> direction and solid angle.** Every layout maps a texel to the direction through its
//!   centre and knows the exact solid angle `Ω` the texel covers (closed forms for lat-long, cube
//!   and mirror ball, Gauss-Legendre for the angular map); the texels of a layout sum to `4π`.
//! - **Projection** ([`project`]): each texel is point-sampled at its centre direction and
//!   weighted by its solid angle, `c_lm = Σ Ω_texel f(texel) y_lm(d_texel)`.
//!
//! # Layouts
//!
//! - [`latlong`]: equirectangular images in the OpenEXR y-up, RenderMan z-up and Blender z-up
//!   conventions ([`LatLongConvention`]).
//! - [`cube`]: six faces in the OpenGL orientation, stored as OpenGL / OIIO 3x2 / OIIO 6x1
//!   ([`CubeConvention`]).
//! - [`cross`]: horizontal and vertical cube crosses in one image ([`CrossLayout`]).
//! - [`disk`]: Debevec's angular map and the mirror ball ([`DiskLayout`]).

pub mod cross;
pub mod cube;
pub mod disk;
pub mod latlong;
pub mod project;

pub use cross::CrossLayout;
pub use cube::{CubeConvention, CubeFace, CubeTexel};
pub use disk::DiskLayout;
pub use latlong::LatLongConvention;
pub use project::{
    project_cross, project_cube, project_disk, project_latlong, reconstruct_latlong,
};

use crate::sh::ShError;

/// A direction argument must be finite and non-zero.
fn check_dir(d: [f64; 3]) -> Result<(), ShError> {
    if d.iter().all(|c| c.is_finite()) && d.iter().any(|&c| c != 0.0) {
        Ok(())
    } else {
        Err(ShError::BadDirection(d))
    }
}

/// An image must have at least one texel.
pub(crate) fn check_size(width: usize, height: usize) -> Result<(), ShError> {
    if width == 0 || height == 0 {
        return Err(ShError::Invalid(format!(
            "image size {width}x{height}: both must be >= 1"
        )));
    }
    Ok(())
}

/// Helpers of the layout tests.
#[cfg(test)]
mod test_util {
    use glam::DVec3;

    /// The angle between two directions, accurate for tiny angles (atan2 of |a×b| and a·b).
    pub(super) fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
        let (a, b) = (DVec3::from(a), DVec3::from(b));
        a.cross(b).length().atan2(a.dot(b))
    }

    /// Directions away from -z (the disk maps' rim) and from cube edges.
    pub(super) const DIRS: [[f64; 3]; 5] = [
        [0.3, -0.5, 0.8],
        [-0.9, 0.1, -0.2],
        [0.05, 0.99, 0.1],
        [-0.2, -0.3, -0.6],
        [0.7, 0.2, 0.1],
    ];

    pub(super) fn unit(d: [f64; 3]) -> [f64; 3] {
        let v = DVec3::from(d);
        (v / v.length()).to_array()
    }
}
