//! Flags `render` and `view` share: the camera orbit (`--camera AZ,EL[,DIST]`) and the light
//! rotation (`--rotate-light AXIS:DEG`, repeatable), so that both draw the same picture.

use crate::error::CliError;
use clap::ValueEnum;
use glam::DVec3;
use prt_core::preview::Up;

/// `--up`: the camera's up axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UpArg {
    /// The stage's upAxis (OBJ/OFF/PLY: Z).
    Auto,
    Y,
    Z,
}

impl UpArg {
    /// The up axis, `stage`'s for `auto`.
    pub fn resolve(self, stage: Up) -> Up {
        match self {
            UpArg::Y => Up::Y,
            UpArg::Z => Up::Z,
            UpArg::Auto => stage,
        }
    }
}

/// `(az, el, dist)` of `--camera`.
pub fn parse_camera(s: Option<&str>) -> Result<(f64, f64, f64), CliError> {
    let Some(s) = s else {
        return Ok((35.0, 20.0, 1.0));
    };
    let bad = || {
        CliError::Usage(format!(
            "--camera '{s}': expected AZ,EL or AZ,EL,DIST (degrees, degrees, > 0)"
        ))
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let (az, el, d) = match v.as_slice() {
        [a, e] => (*a, *e, 1.0),
        [a, e, d] => (*a, *e, *d),
        _ => return Err(bad()),
    };
    if !(az.is_finite() && el.is_finite() && d.is_finite() && d > 0.0 && el.abs() <= 90.0) {
        return Err(bad());
    }
    Ok((az, el, d))
}

/// The rotation `R = R_k ⋯ R_1` of `--rotate-light AXIS:DEG` arguments (applied in the order
/// given), as a quaternion. Axes: `x`, `y`, `z`, or `up` (the stage's up axis).
pub fn parse_rotations(args: &[String], up: Up) -> Result<glam::DQuat, String> {
    let mut q = glam::DQuat::IDENTITY;
    for a in args {
        let (axis, deg) = a
            .split_once(':')
            .ok_or_else(|| format!("--rotate-light '{a}': expected AXIS:DEGREES, e.g. z:90"))?;
        let deg: f64 = deg
            .trim()
            .parse()
            .map_err(|_| format!("--rotate-light '{a}': '{deg}' is not a number of degrees"))?;
        if !deg.is_finite() {
            return Err(format!("--rotate-light '{a}': the angle must be finite"));
        }
        let ax = match axis.trim().to_ascii_lowercase().as_str() {
            "x" => DVec3::X,
            "y" => DVec3::Y,
            "z" => DVec3::Z,
            "up" => match up {
                Up::Y => DVec3::Y,
                Up::Z => DVec3::Z,
            },
            other => {
                return Err(format!(
                    "--rotate-light '{a}': axis '{other}' is not x, y, z or up"
                ))
            }
        };
        q = glam::DQuat::from_axis_angle(ax, deg.to_radians()) * q;
    }
    Ok(q.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_compose_in_the_order_given() {
        // x:90 then z:90 takes +y -> +z -> +z, and +x -> +x -> +y.
        let q = parse_rotations(&["x:90".into(), "z:90".into()], Up::Z).unwrap();
        assert!((q * DVec3::Y - DVec3::Z).length() < 1e-15);
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-15);
        let q = parse_rotations(&["up:90".into()], Up::Y).unwrap();
        assert!((q * DVec3::Z - DVec3::X).length() < 1e-15);
        assert!(parse_rotations(&["w:3".into()], Up::Y).is_err());
        assert!(parse_rotations(&["z".into()], Up::Y).is_err());
    }
}
