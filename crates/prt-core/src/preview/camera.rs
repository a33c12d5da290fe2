//! The preview's perspective camera, framed on a bounding box (conventions in the module docs of
//! [`crate::preview`]).

use glam::DVec3;

/// The up axis of the camera (the stage's: SH directions are in asset space regardless).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Up {
    Y,
    Z,
}

/// Where the eye sits about the framed box's centre: the up axis, azimuth and elevation
/// (degrees), and a factor on the auto-framed distance.
#[derive(Debug, Clone, Copy)]
pub struct Orbit {
    pub up: Up,
    pub azimuth: f64,
    pub elevation: f64,
    pub distance: f64,
}

/// The picture the camera takes: vertical field of view (degrees) and size in pixels.
#[derive(Debug, Clone, Copy)]
pub struct Lens {
    pub fov_deg: f64,
    pub width: usize,
    pub height: usize,
}

/// A perspective camera.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub eye: DVec3,
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    /// `tan(fov/2)` vertically and horizontally.
    pub tan_v: f64,
    pub tan_h: f64,
    pub width: usize,
    pub height: usize,
}

impl Camera {
    /// Camera on `orbit` looking at the centre of `bounds`, auto-framed (module docs) for `lens`.
    pub fn framed(bounds: ([f64; 3], [f64; 3]), orbit: Orbit, lens: Lens) -> Camera {
        let Orbit {
            up,
            azimuth: az,
            elevation: el,
            distance: dist,
        } = orbit;
        let Lens {
            fov_deg,
            width,
            height,
        } = lens;
        let (lo, hi) = (DVec3::from(bounds.0), DVec3::from(bounds.1));
        let c = 0.5 * (lo + hi);
        let (h1, h2, u) = match up {
            Up::Z => (DVec3::X, DVec3::Y, DVec3::Z),
            Up::Y => (DVec3::X, DVec3::NEG_Z, DVec3::Y),
        };
        let (az, el) = (az.to_radians(), el.to_radians());
        let dir = el.cos() * az.cos() * h1 + el.cos() * az.sin() * h2 + el.sin() * u;
        let forward = -dir;
        let right = forward.cross(u).try_normalize().unwrap_or(h2);
        let cam_up = right.cross(forward);
        let tan_v = (0.5 * fov_deg.to_radians()).tan();
        let tan_h = tan_v * width as f64 / height as f64;
        // Smallest distance with every corner inside: for a corner p (relative to c) at depth
        // z = p·dir towards the eye, |p·right| <= (d - z) tan_h and |p·up| <= (d - z) tan_v.
        let mut d: f64 = 0.0;
        let mut near: f64 = 0.0;
        for k in 0..8 {
            let p = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            ) - c;
            let z = p.dot(dir);
            // 5% margin: the extreme corner lands at 1/1.05 of the half-frame.
            d = d
                .max(z + 1.05 * p.dot(right).abs() / tan_h)
                .max(z + 1.05 * p.dot(cam_up).abs() / tan_v);
            near = near.max(z);
        }
        let extent = (hi - lo).length().max(1e-30);
        let d = d.max(near + 1e-3 * extent) * dist;
        Camera {
            eye: c + d * dir,
            forward,
            right,
            up: cam_up,
            tan_v,
            tan_h,
            width,
            height,
        }
    }

    /// The unit direction through image position `(px, py)` (pixels, `(0, 0)` the top-left
    /// corner, row 0 on top).
    pub fn dir(&self, px: f64, py: f64) -> DVec3 {
        let x = (2.0 * px / self.width as f64 - 1.0) * self.tan_h;
        let y = (1.0 - 2.0 * py / self.height as f64) * self.tan_v;
        (self.forward + x * self.right + y * self.up).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_framing_keeps_the_box_inside_and_touches_an_edge() {
        // Every corner projects inside [-1, 1]² and at least one lies on the 5% margin.
        let bounds = ([-1.0, -0.3, -0.2], [1.0, 0.3, 0.6]);
        for up in [Up::Y, Up::Z] {
            let cam = Camera::framed(
                bounds,
                Orbit {
                    up,
                    azimuth: 35.0,
                    elevation: 25.0,
                    distance: 1.0,
                },
                Lens {
                    fov_deg: 30.0,
                    width: 64,
                    height: 48,
                },
            );
            let mut edge: f64 = 0.0;
            for k in 0..8 {
                let p = DVec3::new(
                    [bounds.0[0], bounds.1[0]][k & 1],
                    [bounds.0[1], bounds.1[1]][(k >> 1) & 1],
                    [bounds.0[2], bounds.1[2]][(k >> 2) & 1],
                );
                let q = p - cam.eye;
                let z = q.dot(cam.forward);
                let (x, y) = (
                    q.dot(cam.right) / z / cam.tan_h,
                    q.dot(cam.up) / z / cam.tan_v,
                );
                assert!(x.abs() <= 1.0 && y.abs() <= 1.0, "{x} {y}");
                edge = edge.max(x.abs()).max(y.abs());
            }
            assert!((edge - 1.0 / 1.05).abs() < 1e-9, "{edge}");
        }
    }
}
