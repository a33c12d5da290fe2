//! usda text literals as the writer prints them: identifiers, quoted strings, doubles, and f32
//! arrays (`float[]`, `float3[]`) in the shortest decimal that reads back to the same f32 (Rust's
//! `Display`; also `float2[]`-like pairs). A non-finite value is an error, never text: `inf`/`nan` are not usda.

use std::fmt::Write as _;

/// A USD identifier (prim name).
pub(super) fn valid_identifier(name: &str) -> bool {
    let mut c = name.chars();
    matches!(c.next(), Some(ch) if ch == '_' || ch.is_alphabetic())
        && c.all(|ch| ch == '_' || ch.is_alphanumeric())
}

/// A double-quoted usda string literal.
pub(super) fn quote(x: &str) -> String {
    let mut o = String::with_capacity(x.len() + 2);
    o.push('"');
    for ch in x.chars() {
        match ch {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\r' => o.push_str("\\r"),
            '\t' => o.push_str("\\t"),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

pub(super) fn double(x: f64) -> Result<String, String> {
    if !x.is_finite() {
        return Err(format!("non-finite value {x}"));
    }
    Ok(format!("{x}"))
}

/// Shortest round-trip decimal of an f32 (Rust's Display), never `inf`/`NaN`.
fn f32_text(x: f32, o: &mut String) -> Result<(), String> {
    if !x.is_finite() {
        return Err(format!("non-finite value {x}"));
    }
    write!(o, "{x}").ok();
    Ok(())
}

pub(super) fn floats(v: &[f32]) -> Result<String, String> {
    let mut o = String::with_capacity(v.len() * 12 + 2);
    o.push('[');
    for (i, &x) in v.iter().enumerate() {
        if i > 0 {
            o.push_str(", ");
        }
        f32_text(x, &mut o).map_err(|e| format!("element {i}: {e}"))?;
    }
    o.push(']');
    Ok(o)
}

pub(super) fn floats3(v: &[f32]) -> Result<String, String> {
    tuples(v, 3)
}

/// `float2[]`-like arrays (`texCoord2f[]`): pairs, flattened.
pub(super) fn floats2(v: &[f32]) -> Result<String, String> {
    tuples(v, 2)
}

/// An array of `n`-tuples (`v` flattened, a whole number of tuples).
fn tuples(v: &[f32], n: usize) -> Result<String, String> {
    let mut o = String::with_capacity(v.len() * 12 + 2);
    o.push('[');
    for (i, t) in v.chunks_exact(n).enumerate() {
        if i > 0 {
            o.push_str(", ");
        }
        o.push('(');
        for (k, &x) in t.iter().enumerate() {
            if k > 0 {
                o.push_str(", ");
            }
            f32_text(x, &mut o).map_err(|e| format!("element {i}: {e}"))?;
        }
        o.push(')');
    }
    o.push(']');
    Ok(o)
}

pub(super) fn vec3s(v: &[[f32; 3]]) -> Result<String, String> {
    floats3(v.as_flattened())
}

pub(super) fn ints(v: &[u32]) -> String {
    let mut o = String::with_capacity(v.len() * 6 + 2);
    o.push('[');
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            o.push_str(", ");
        }
        write!(o, "{x}").ok();
    }
    o.push(']');
    o
}
