//! Heat maps: the viridis colour scale and its labelled colour bar (`prtbake render --show
//! error`).

use crate::draw::image::Rgb8;

/// Viridis (matplotlib, CC0) at nine stops, sRGB; `v` in `[0, 1]` (clamped), linear between
/// the stops.
pub fn heat(v: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = v * 8.0;
    let i = (x.floor() as usize).min(7);
    let f = x - i as f64;
    std::array::from_fn(|k| (STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f).round() as u8)
}

/// Draws a colour bar of [`heat`] (0 at the bottom, `max` on top) in the `h` rows below `y0`
/// of the strip right of `x0`, and queues its labels (`(x, y, text)`) in `text`.
pub fn colour_bar(
    img: &mut Rgb8,
    x0: usize,
    y0: usize,
    h: usize,
    max: f64,
    text: &mut Vec<(i32, i32, String)>,
) {
    let (bx, bw) = (x0 + 12, 18);
    let (top, bottom) = (y0 + 24, y0 + h.saturating_sub(12));
    let span = bottom.saturating_sub(top).max(1);
    for y in top..bottom {
        let c = heat(1.0 - (y - top) as f64 / span as f64);
        for x in bx..bx + bw {
            let o = 3 * (y * img.width + x);
            img.data[o..o + 3].copy_from_slice(&c);
        }
    }
    for (f, y) in [(1.0, top), (0.5, top + span / 2), (0.0, bottom)] {
        text.push((
            (bx + bw + 4) as i32,
            y as i32 - 8,
            format!("{:.2e}", f * max),
        ));
    }
    text.push((x0 as i32 + 4, y0 as i32 + 4, "std. error".into()));
}
