//! Radiance RGBE (`.hdr`, `.pic`) reading and writing, pure Rust.
//!
//! Format (Greg Ward, "Real Pixels", Graphics Gems II, 1991; Radiance's `color.c` and the public
//! `rgbe.c` of Bruce Walter that OpenImageIO and stb_image follow):
//! - A text header: a first line starting with `#?` (`#?RADIANCE`, `#?RGBE`), `NAME=value` lines
//!   and comments, ended by an empty line. `FORMAT` must be `32-bit_rle_rgbe` when present
//!   (`32-bit_rle_xyze`, CIE XYZ, is rejected rather than silently read as RGB).
//! - A resolution line: two axes, slow (scanline) axis first, e.g. the standard `-Y H +X W`
//!   (scanlines top to bottom, pixels left to right). All eight orientations of the format are
//!   read (`+Y` is bottom to top, `-X` right to left, `±X W ±Y H` stores columns) and returned
//!   with row 0 on top, column 0 on the left.
//! - Scanlines, each either flat (4 bytes R, G, B, E per pixel) or "new-style" run-length
//!   encoded: the 4 bytes `2 2 hi lo` (the width), then each of the 4 components in turn as runs:
//!   a byte `n > 128` repeats the next byte `n - 128` times, a byte `1..=128` is followed by `n`
//!   literal bytes. Widths below 8 or above 32767 are always flat. Old-style RLE (repeat pixels
//!   `1 1 1 n`) is not read, as in `rgbe.c`.
//! - A texel `(r, g, b, e)` is `(r, g, b) * 2^(e - 136)`, 0 when `e = 0`. No half-unit offset
//!   is added (as `rgbe.c`, OpenImageIO and stb_image, unlike Radiance's own `colr_color`), so this
//!   reader and OpenImageIO agree bit for bit. `EXPOSURE` is not applied (nor by OpenImageIO).
//!
//! Robustness: the image size is checked against [`crate::probe::MAX_TEXELS`] and against the
//! bytes the file holds (a scanline takes at least `8 * ceil(W / 127)` bytes) before any pixel
//! buffer is allocated, so a forged header cannot exhaust memory; every run is bounds-checked.

use super::{Image, MAX_TEXELS};
use crate::IoError;
use std::path::Path;

/// Longest header accepted (real headers are a few hundred bytes).
const MAX_HEADER: usize = 1 << 16;

/// Reads a Radiance `.hdr` file.
pub fn read_hdr(path: &Path) -> Result<Image, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::input(path, e))?;
    read_hdr_bytes(path, &bytes)
}

/// As [`read_hdr`] from bytes in memory; `path` names the source in messages.
pub fn read_hdr_bytes(path: &Path, bytes: &[u8]) -> Result<Image, IoError> {
    decode(bytes)
        .map_err(|m| IoError::input(path, format!("not a readable Radiance .hdr file: {m}")))
}

/// One axis of the resolution line.
#[derive(Clone, Copy)]
struct Axis {
    is_x: bool,
    /// Increasing coordinate along the stored order (`+Y` bottom to top, `+X` left to right).
    plus: bool,
    len: usize,
}

fn parse_axis(sign: &str, name: &str, len: &str) -> Result<Axis, String> {
    let plus = match sign {
        "+" => true,
        "-" => false,
        _ => return Err(format!("bad axis sign '{sign}'")),
    };
    let is_x = match name {
        "X" => true,
        "Y" => false,
        _ => return Err(format!("bad axis name '{name}'")),
    };
    let len: usize = len
        .parse()
        .map_err(|_| format!("bad axis length '{len}'"))?;
    Ok(Axis { is_x, plus, len })
}

fn decode(bytes: &[u8]) -> Result<Image, String> {
    if !bytes.starts_with(b"#?") {
        return Err("missing the '#?' magic of the first line".into());
    }
    // Header lines up to the empty line.
    let mut pos = 0;
    let line = |pos: &mut usize| -> Result<&[u8], String> {
        let rest = &bytes[*pos..];
        let n = rest
            .iter()
            .take(MAX_HEADER)
            .position(|&b| b == b'\n')
            .ok_or_else(|| {
                if rest.len() < MAX_HEADER {
                    "truncated header".to_string()
                } else {
                    "header line too long".to_string()
                }
            })?;
        *pos += n + 1;
        Ok(&rest[..n])
    };
    line(&mut pos)?;
    loop {
        if pos > MAX_HEADER {
            return Err("header too long".into());
        }
        let l = line(&mut pos)?;
        let l = String::from_utf8_lossy(l);
        let l = l.trim();
        if l.is_empty() {
            break;
        }
        if let Some(f) = l.strip_prefix("FORMAT=") {
            if f.trim() != "32-bit_rle_rgbe" {
                return Err(format!(
                    "unsupported FORMAT={} (only 32-bit_rle_rgbe is read)",
                    f.trim()
                ));
            }
        }
    }
    let res = String::from_utf8_lossy(line(&mut pos)?).into_owned();
    let t: Vec<&str> = res.split_whitespace().collect();
    // Byte slicing below: the axis tokens must be two ASCII bytes (a multi-byte character there
    // was a fuzzer finding).
    if t.len() != 4 || t[0].len() != 2 || t[2].len() != 2 || !t[0].is_ascii() || !t[2].is_ascii() {
        return Err(format!("bad resolution line '{}'", res.trim()));
    }
    let slow = parse_axis(&t[0][..1], &t[0][1..], t[1])?;
    let fast = parse_axis(&t[2][..1], &t[2][1..], t[3])?;
    if slow.is_x == fast.is_x {
        return Err(format!(
            "bad resolution line '{}': needs one X and one Y axis",
            res.trim()
        ));
    }
    let (nscan, w) = (slow.len, fast.len);
    let texels = nscan as u64 * w as u64;
    if texels == 0 || texels > MAX_TEXELS {
        return Err(format!(
            "image size {}x{} is empty or exceeds the limit of {MAX_TEXELS} texels",
            if slow.is_x { slow.len } else { fast.len },
            if slow.is_x { fast.len } else { slow.len }
        ));
    }
    let data = &bytes[pos..];
    // Smallest possible encoding of one scanline: RLE with every component one run per 127 pixels
    // (2 bytes each) plus the 4-byte marker; flat is 4 bytes a pixel.
    let min_scan = if (8..=0x7fff).contains(&w) {
        4 + 8 * w.div_ceil(127)
    } else {
        4 * w
    } as u64;
    if (data.len() as u64) < min_scan * nscan as u64 {
        return Err(format!(
            "truncated: {} scanlines of {w} pixels need at least {} bytes, the file has {}",
            nscan,
            min_scan * nscan as u64,
            data.len()
        ));
    }
    let (width, height) = if fast.is_x { (w, nscan) } else { (nscan, w) };
    let mut pixels = vec![[0f32; 3]; width * height];
    let mut scan = vec![[0u8; 4]; w];
    let mut at = 0usize;
    for s in 0..nscan {
        at = read_scanline(data, at, &mut scan).map_err(|m| format!("scanline {s}: {m}"))?;
        for (p, rgbe) in scan.iter().enumerate() {
            // Coordinates along each axis, then (column, row) with row 0 on top.
            let a = |ax: Axis, i: usize| {
                let up = if ax.plus { i } else { ax.len - 1 - i };
                if ax.is_x {
                    up
                } else {
                    ax.len - 1 - up
                }
            };
            let (x, y) = if fast.is_x {
                (a(fast, p), a(slow, s))
            } else {
                (a(slow, s), a(fast, p))
            };
            pixels[y * width + x] = rgbe_to_rgb(*rgbe);
        }
    }
    Ok(Image {
        width,
        height,
        pixels,
    })
}

/// Reads one scanline starting at `at`, returns the offset after it.
fn read_scanline(data: &[u8], mut at: usize, scan: &mut [[u8; 4]]) -> Result<usize, String> {
    let w = scan.len();
    let truncated = || "truncated".to_string();
    let head = data.get(at..at + 4).ok_or_else(truncated)?;
    let rle = (8..=0x7fff).contains(&w) && head[0] == 2 && head[1] == 2 && head[2] & 0x80 == 0;
    if !rle {
        let flat = data.get(at..at + 4 * w).ok_or_else(truncated)?;
        for (px, b) in scan.iter_mut().zip(flat.chunks_exact(4)) {
            px.copy_from_slice(b);
        }
        return Ok(at + 4 * w);
    }
    let enc_w = (head[2] as usize) << 8 | head[3] as usize;
    if enc_w != w {
        return Err(format!(
            "run-length scanline width {enc_w} differs from the image width {w}"
        ));
    }
    at += 4;
    for c in 0..4 {
        let mut i = 0;
        while i < w {
            let n = *data.get(at).ok_or_else(truncated)? as usize;
            at += 1;
            let (run, len) = if n > 128 { (true, n - 128) } else { (false, n) };
            if len == 0 || i + len > w {
                return Err(format!(
                    "bad run length {len} at pixel {i} of component {c}"
                ));
            }
            if run {
                let v = *data.get(at).ok_or_else(truncated)?;
                at += 1;
                scan[i..i + len].iter_mut().for_each(|px| px[c] = v);
            } else {
                let lit = data.get(at..at + len).ok_or_else(truncated)?;
                at += len;
                scan[i..i + len]
                    .iter_mut()
                    .zip(lit)
                    .for_each(|(px, &v)| px[c] = v);
            }
            i += len;
        }
    }
    Ok(at)
}

/// `(r, g, b) * 2^(e - 136)`, 0 for `e = 0` (`rgbe.c`'s `rgbe2float`).
pub fn rgbe_to_rgb(p: [u8; 4]) -> [f32; 3] {
    if p[3] == 0 {
        return [0.0; 3];
    }
    let f = 2f64.powi(p[3] as i32 - 136);
    [p[0], p[1], p[2]].map(|c| (c as f64 * f) as f32)
}

/// The shared-exponent encoding of a non-negative RGB (`rgbe.c`'s `float2rgbe`): the mantissas
/// are truncated, so each channel is below its value by less than `2^-7` times the largest channel
/// (one mantissa step, `2^(e-8)`, with the largest channel in `[2^(e-1), 2^e)`).
/// Non-finite and negative channels are clamped to 0 first; values past the format's range
/// saturate.
pub fn rgb_to_rgbe(rgb: [f32; 3]) -> [u8; 4] {
    let c = rgb.map(|v| {
        if v.is_finite() && v > 0.0 {
            v as f64
        } else {
            0.0
        }
    });
    let v = c[0].max(c[1]).max(c[2]);
    if v < 1e-32 {
        return [0; 4];
    }
    // v = m 2^e with m in [0.5, 1).
    let mut e = v.log2().floor() as i32 + 1;
    if v / 2f64.powi(e) >= 1.0 {
        e += 1;
    }
    if v / 2f64.powi(e) < 0.5 {
        e -= 1;
    }
    let e = e.clamp(-128, 127);
    let scale = 256.0 / 2f64.powi(e);
    let m = c.map(|x| (x * scale).min(255.0) as u8);
    [m[0], m[1], m[2], (e + 128) as u8]
}

/// Encodes an image as a Radiance `.hdr` file (standard `-Y H +X W` orientation), scanlines
/// run-length encoded when `rle` and the width allows it (8..=32767), flat otherwise.
pub fn encode_hdr(img: &Image, rle: bool) -> Vec<u8> {
    let (w, h) = (img.width, img.height);
    let mut out =
        format!("#?RADIANCE\n# written by prtbake\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n")
            .into_bytes();
    let rle = rle && (8..=0x7fff).contains(&w);
    for row in img.pixels.chunks_exact(w.max(1)) {
        let px: Vec<[u8; 4]> = row.iter().map(|&p| rgb_to_rgbe(p)).collect();
        if !rle {
            px.iter().for_each(|p| out.extend_from_slice(p));
            continue;
        }
        out.extend_from_slice(&[2, 2, (w >> 8) as u8, (w & 0xff) as u8]);
        for c in 0..4 {
            let comp: Vec<u8> = px.iter().map(|p| p[c]).collect();
            encode_runs(&comp, &mut out);
        }
    }
    out
}

/// One component of a scanline as runs (of at least 3 equal bytes, up to 127) and literal
/// stretches (up to 128 bytes).
fn encode_runs(v: &[u8], out: &mut Vec<u8>) {
    let mut i = 0;
    while i < v.len() {
        let run = v[i..].iter().take(127).take_while(|&&b| b == v[i]).count();
        if run >= 3 {
            out.extend_from_slice(&[128 + run as u8, v[i]]);
            i += run;
            continue;
        }
        // Literals up to the next run of 3 or the 128-byte limit.
        let mut j = i;
        while j < v.len() && j - i < 128 {
            if j + 2 < v.len() && v[j] == v[j + 1] && v[j] == v[j + 2] {
                break;
            }
            j += 1;
        }
        out.push((j - i) as u8);
        out.extend_from_slice(&v[i..j]);
        i = j;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 9x2 image written by hand in the new-style RLE encoding (width 9 >= 8): row 0 has one
    /// run of 9 equal texels in R, G and E and literals in B; row 1 is a literal per component.
    fn hand_rle() -> Vec<u8> {
        let mut f = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n-Y 2 +X 9\n".to_vec();
        // Row 0: R = 128 (run), G = 64 (run), B = 0..9 (literal), E = 129 (run).
        f.extend_from_slice(&[2, 2, 0, 9]);
        f.extend_from_slice(&[128 + 9, 128]);
        f.extend_from_slice(&[128 + 9, 64]);
        f.push(9);
        f.extend(0u8..9);
        f.extend_from_slice(&[128 + 9, 129]);
        // Row 1: R = 10, 20, ..., 90 literal; G, B run 0; E: literal 136 x 4 then run of 5 x 0.
        f.extend_from_slice(&[2, 2, 0, 9]);
        f.push(9);
        f.extend((1u8..=9).map(|k| 10 * k));
        f.extend_from_slice(&[128 + 9, 0, 128 + 9, 0]);
        f.extend_from_slice(&[4, 136, 136, 136, 136, 128 + 5, 0]);
        f
    }

    #[test]
    fn hand_encoded_rle_texels() {
        let img = read_hdr_bytes(Path::new("hand.hdr"), &hand_rle()).unwrap();
        assert_eq!((img.width, img.height), (9, 2));
        // e = 129: scale 2^-7, so R = 128/128 = 1, G = 0.5, B = k/128 (exact dyadic values).
        for x in 0..9 {
            assert_eq!(img.pixels[x], [1.0, 0.5, x as f32 / 128.0]);
        }
        // e = 136: scale 1, R = 10(x+1); e = 0 is black whatever the mantissas.
        for x in 0..4 {
            assert_eq!(img.pixels[9 + x], [10.0 * (x + 1) as f32, 0.0, 0.0]);
        }
        for x in 4..9 {
            assert_eq!(img.pixels[9 + x], [0.0; 3]);
        }
    }

    #[test]
    fn flat_scanlines_and_orientations() {
        // A 2x3 image (W = 2 < 8: always flat), texel (x, y) = (x + 1, y + 1, 0) at e = 136.
        let value = |x: usize, y: usize| [(x + 1) as f32, (y + 1) as f32, 0.0];
        // Every orientation: the stored order, as (x, y) for each stored texel.
        type StoredToXy = Box<dyn Fn(usize, usize) -> (usize, usize)>;
        let cases: [(&str, StoredToXy); 8] = [
            ("-Y 3 +X 2", Box::new(|s, p| (p, s))),
            ("-Y 3 -X 2", Box::new(|s, p| (1 - p, s))),
            ("+Y 3 +X 2", Box::new(|s, p| (p, 2 - s))),
            ("+Y 3 -X 2", Box::new(|s, p| (1 - p, 2 - s))),
            ("+X 2 -Y 3", Box::new(|s, p| (s, p))),
            ("+X 2 +Y 3", Box::new(|s, p| (s, 2 - p))),
            ("-X 2 -Y 3", Box::new(|s, p| (1 - s, p))),
            ("-X 2 +Y 3", Box::new(|s, p| (1 - s, 2 - p))),
        ];
        for (res, at) in cases {
            let (ns, np) = if res.starts_with(['-', '+']) && res.as_bytes()[1] == b'Y' {
                (3, 2)
            } else {
                (2, 3)
            };
            let mut f = format!("#?RGBE\n\n{res}\n").into_bytes();
            for s in 0..ns {
                for p in 0..np {
                    let (x, y) = at(s, p);
                    f.extend_from_slice(&[(x + 1) as u8, (y + 1) as u8, 0, 136]);
                }
            }
            let img = read_hdr_bytes(Path::new("o.hdr"), &f).unwrap();
            assert_eq!((img.width, img.height), (2, 3), "{res}");
            for y in 0..3 {
                for x in 0..2 {
                    assert_eq!(img.pixels[y * 2 + x], value(x, y), "{res} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn round_trip_rle_and_flat() {
        // Deterministic texels over 20 octaves, with runs (constant stretches) and literals.
        let (w, h) = (300, 5);
        let mut s = prt_test_support::Lcg(12345);
        let mut rnd = || s.f64();
        let pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|i| {
                if (i / 40) % 2 == 0 {
                    [0.25, 3.0, 1000.0]
                } else {
                    let k = 2f64.powf(20.0 * rnd() - 10.0);
                    [k * rnd(), k * rnd(), k * rnd()].map(|v| v as f32)
                }
            })
            .collect();
        let img = Image {
            width: w,
            height: h,
            pixels,
        };
        for rle in [true, false] {
            let bytes = encode_hdr(&img, rle);
            let back = read_hdr_bytes(Path::new("rt.hdr"), &bytes).unwrap();
            assert_eq!((back.width, back.height), (w, h));
            for (a, b) in img.pixels.iter().zip(&back.pixels) {
                // Truncated 8-bit mantissas: the step is 2^(e-8) with the largest channel m in
                // [2^(e-1), 2^e), so every channel is below its value by less than m/128.
                let m = a.iter().cloned().fold(0.0, f32::max);
                for k in 0..3 {
                    assert!(b[k] <= a[k] && a[k] - b[k] < m / 128.0, "{a:?} -> {b:?}");
                }
            }
            // Decoded values are exactly representable: encoding them again gives the same file.
            assert_eq!(encode_hdr(&back, rle), bytes);
        }
        // RLE is smaller than flat on an image with runs.
        assert!(encode_hdr(&img, true).len() < encode_hdr(&img, false).len());
    }

    #[test]
    fn hand_file_round_trips_byte_for_byte_through_the_texels() {
        let img = read_hdr_bytes(Path::new("hand.hdr"), &hand_rle()).unwrap();
        let again = read_hdr_bytes(Path::new("again.hdr"), &encode_hdr(&img, true)).unwrap();
        assert_eq!(img.pixels, again.pixels);
    }

    #[test]
    fn malformed_files_name_the_fault_without_allocating() {
        let err = |b: &[u8]| {
            read_hdr_bytes(Path::new("bad.hdr"), b)
                .unwrap_err()
                .to_string()
        };
        assert!(err(b"P6\n").contains("magic"));
        assert!(err(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n").contains("truncated header"));
        assert!(err(b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n\0\0\0\0").contains("xyze"));
        assert!(err(b"#?RADIANCE\n\n-Y 1 +Y 1\n\0\0\0\0").contains("one X and one Y"));
        assert!(err(b"#?RADIANCE\n\nY 1 X 1\n").contains("resolution line"));
        // 10^6 x 10^6 is refused from the header alone.
        let e = err(b"#?RADIANCE\n\n-Y 1000000 +X 1000000\n");
        assert!(e.contains("exceeds the limit"), "{e}");
        // 8000 x 8000 fits the texel limit but not in a 20-byte file.
        let e = err(b"#?RADIANCE\n\n-Y 8000 +X 8000\n\x02\x02\x1f\x40");
        assert!(e.contains("truncated"), "{e}");
        // Fuzzer finding: a two-byte UTF-8 character as the axis token (was a slicing panic).
        assert!(err("#?RADIANCE\n\n\u{4df} 8 +X 16\n".as_bytes()).contains("bad resolution line"));
        // A run past the scanline's end.
        let mut f = hand_rle();
        let at = f.iter().position(|&b| b == 128 + 9).unwrap();
        f[at] = 128 + 10;
        assert!(err(&f).contains("bad run length"));
        // Truncated pixel data.
        let f = hand_rle();
        assert!(err(&f[..f.len() - 3]).contains("truncated"));
    }
}
