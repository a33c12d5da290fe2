//! The two compressions of the crate file: integer coding and LZ4 framing.
//!
//! **Integer coding** (what USD calls integer compression; the structural sections' index
//! arrays and `int[]` values of 16 or more elements use it): the sequence is turned into deltas
//! (each value minus the previous one, the first minus 0, in wrapping 32-bit arithmetic), and
//! written as
//! 1. the *common* delta, an `i32` (the most frequent one; ties go to the smallest, so that the
//!    output is deterministic),
//! 2. a code table of 2 bits per delta, four per byte, the first delta in the low bits:
//!    0 = the common delta (no payload), 1 = an `i8`, 2 = an `i16`, 3 = an `i32`,
//! 3. the payloads in order, little-endian.
//!
//! **LZ4 framing** (USD's "fast compression"): a first byte giving the number of chunks, 0 for a
//! buffer compressed in one piece, then one LZ4 block (the plain block format, no frame
//! header). One piece holds at most `0x7E000000` input bytes (LZ4's input limit); our sections
//! are far smaller, so larger input is refused rather than chunked.

use std::collections::HashMap;

/// LZ4's largest input for one block.
const LZ4_MAX_INPUT: usize = 0x7E00_0000;

/// The integer coding of `values` (see the module doc).
pub(super) fn encode_ints(values: &[i32]) -> Vec<u8> {
    let mut deltas = Vec::with_capacity(values.len());
    let mut prev = 0i32;
    for &v in values {
        deltas.push(v.wrapping_sub(prev));
        prev = v;
    }
    let common = most_common(&deltas);
    let code = |d: i32| -> u8 {
        if d == common {
            0
        } else if i8::try_from(d).is_ok() {
            1
        } else if i16::try_from(d).is_ok() {
            2
        } else {
            3
        }
    };
    let mut out = Vec::with_capacity(4 + values.len().div_ceil(4) + values.len());
    out.extend_from_slice(&common.to_le_bytes());
    let table = out.len();
    out.resize(table + (2 * values.len()).div_ceil(8), 0);
    for (i, &d) in deltas.iter().enumerate() {
        out[table + i / 4] |= code(d) << (2 * (i % 4));
    }
    for &d in &deltas {
        match code(d) {
            0 => {}
            1 => out.push(d as i8 as u8),
            2 => out.extend_from_slice(&(d as i16).to_le_bytes()),
            _ => out.extend_from_slice(&d.to_le_bytes()),
        }
    }
    out
}

fn most_common(deltas: &[i32]) -> i32 {
    let mut counts: HashMap<i32, usize> = HashMap::new();
    for &d in deltas {
        *counts.entry(d).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
        .map_or(0, |(d, _)| d)
}

/// `input` LZ4-compressed in one piece, with the chunk-count byte in front.
pub(super) fn lz4(input: &[u8]) -> Result<Vec<u8>, String> {
    if input.len() > LZ4_MAX_INPUT {
        return Err(format!(
            "{} bytes exceed one LZ4 block ({LZ4_MAX_INPUT})",
            input.len()
        ));
    }
    let block = lz4_flex::block::compress(input);
    let mut out = Vec::with_capacity(block.len() + 1);
    out.push(0);
    out.extend_from_slice(&block);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decodes the integer coding (the inverse, written from the module doc).
    fn decode(bytes: &[u8], n: usize) -> Vec<i32> {
        let common = i32::from_le_bytes(bytes[..4].try_into().unwrap());
        let table = &bytes[4..4 + (2 * n).div_ceil(8)];
        let mut pos = 4 + table.len();
        let mut prev = 0i32;
        (0..n)
            .map(|i| {
                let d = match (table[i / 4] >> (2 * (i % 4))) & 3 {
                    0 => common,
                    1 => {
                        pos += 1;
                        bytes[pos - 1] as i8 as i32
                    }
                    2 => {
                        pos += 2;
                        i16::from_le_bytes(bytes[pos - 2..pos].try_into().unwrap()) as i32
                    }
                    _ => {
                        pos += 4;
                        i32::from_le_bytes(bytes[pos - 4..pos].try_into().unwrap())
                    }
                };
                prev = prev.wrapping_add(d);
                prev
            })
            .collect()
    }

    #[test]
    fn integer_coding_round_trips() {
        let v = vec![0, 1, 2, 3, 3, 100, -5, 40_000, -1, i32::MAX, i32::MIN, 7];
        let e = encode_ints(&v);
        // Common delta 1 (three times), 12 codes in 3 bytes.
        assert_eq!(&e[..4], &1i32.to_le_bytes());
        assert_eq!(e[4] & 3, 1, "first delta 0 is an i8");
        assert_eq!(decode(&e, v.len()), v);
        assert_eq!(decode(&encode_ints(&[]), 0), Vec::<i32>::new());
        // u32::MAX terminators (as -1) survive.
        let f = [0, 1, -1, 2, 3, -1];
        assert_eq!(decode(&encode_ints(&f), 6), f);
    }

    #[test]
    fn lz4_has_the_chunk_byte_and_decompresses() {
        let input: Vec<u8> = (0..10_000u32).map(|i| (i % 7) as u8).collect();
        let c = lz4(&input).unwrap();
        assert_eq!(c[0], 0);
        assert!(c.len() < input.len() / 10);
        assert_eq!(
            lz4_flex::block::decompress(&c[1..], input.len()).unwrap(),
            input
        );
    }
}
