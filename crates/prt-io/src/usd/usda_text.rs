//! usda text literals as the writer prints them: identifiers, quoted strings, asset paths,
//! doubles, and f32 arrays (`float[]`, `float3[]`) in the shortest decimal that reads back to the
//! same f32 (Rust's `Display`; also `float2[]`-like pairs). A non-finite value is an error, never
//! text: `inf`/`nan` are not usda.
//!
//! Every rule here was checked against the usda parser of usd-core 26.11 (asset paths are
//! escaped exactly as its `Sdf.Layer.ExportToString` writes them):
//! - identifiers (prim and property names): `_` or a Unicode `XID_Start` character, then
//!   `XID_Continue` characters (`Sdf.Path.IsValidIdentifier`; UTF-8 names are valid USD);
//! - strings: `"..."` with `\"`, `\\`, `\n`, `\r`, `\t` and `\xNN` for the other C0 controls,
//!   NUL and DEL; every other character is written as itself (there is no `\u` escape), so any
//!   Rust string reads back exactly, whatever its length;
//! - asset paths: `@path@`, or `@@@path@@@` with `@@@` escaped as `\@@@` when the path holds an
//!   `@`. Backslashes and every other character are literal in both forms. usd-core refuses an
//!   asset path that is empty or holds a control character (Unicode `Cc`: C0, DEL, C1); one that
//!   holds an `@` and ends in a backslash followed by at most two `@` has no usda form (the
//!   parser reads `\@@@` across the closing delimiter; usd-core's own writer emits such paths
//!   unreadable). Those are errors, never written.

use std::fmt::Write as _;

/// A USD identifier (a prim name, or one part of a namespaced property name): what
/// `Sdf.Path.IsValidIdentifier` accepts.
pub(super) fn valid_identifier(name: &str) -> bool {
    let mut c = name.chars();
    matches!(c.next(), Some(ch) if ch == '_' || unicode_ident::is_xid_start(ch))
        && c.all(unicode_ident::is_xid_continue)
}

/// A double-quoted usda string literal that reads back as exactly `x`.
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
            // Raw controls parse too, but would reach a terminal that prints the layer.
            c if c < ' ' || c == '\x7f' => {
                write!(o, "\\x{:02x}", c as u32).ok();
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// Errors on an asset path usd-core refuses (`SdfAssetPath`): empty, or holding a control
/// character. Shared by both writers.
pub(super) fn check_asset_path(p: &str) -> Result<(), String> {
    if p.is_empty() {
        return Err("an empty asset path".into());
    }
    if let Some((i, c)) = p.chars().enumerate().find(|(_, c)| c.is_control()) {
        return Err(format!(
            "asset path {p:?}: character {} is the control character {:#04x}, which USD refuses",
            i + 1,
            c as u32
        ));
    }
    Ok(())
}

/// A usda asset-path literal that reads back as exactly `p`, or why `p` cannot be written.
pub(super) fn asset(p: &str) -> Result<String, String> {
    check_asset_path(p)?;
    if !p.contains('@') {
        return Ok(format!("@{p}@"));
    }
    let body = p.replace("@@@", "\\@@@");
    let tail = body.trim_end_matches('@');
    if body.len() - tail.len() <= 2 && tail.ends_with('\\') {
        return Err(format!(
            "asset path {p:?}: a backslash before its trailing '@' has no usda form"
        ));
    }
    Ok(format!("@@@{body}@@@"))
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

/// A `color3f` value: `(r, g, b)`.
pub(super) fn color3(c: &[f32; 3]) -> Result<String, String> {
    let t = tuples(c, 3)?;
    Ok(t[1..t.len() - 1].to_string())
}

/// `float4[]` arrays: quadruples, flattened.
pub(super) fn floats4(v: &[f32]) -> Result<String, String> {
    tuples(v, 4)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact text of every string escape (what usd-core 26.11 reads back as the input).
    #[test]
    fn string_escapes() {
        assert_eq!(quote(r#"a"b\c"#), r#""a\"b\\c""#);
        assert_eq!(quote("l1\nl2\r\t"), r#""l1\nl2\r\t""#);
        // Other C0 controls, NUL and DEL as two-digit hex escapes: never raw.
        assert_eq!(
            quote("\0\x01\x1b[1m\x1f\x7f"),
            r#""\x00\x01\x1b[1m\x1f\x7f""#
        );
        // C1 controls, non-ASCII, astral and noncharacters are themselves (usda is UTF-8, no
        // `\u` escape: `"\u00e9"` reads as `u00e9`).
        let raw = "\u{85}\u{9f}é\u{2028}\u{feff}\u{fffe}\u{10ffff}😀 '#@";
        assert_eq!(quote(raw), format!("\"{raw}\""));
    }

    /// Asset paths: the plain form, the triple form with `@@@` escaped (usd-core's own text),
    /// backslashes literal, and the paths USD refuses or usda cannot hold.
    #[test]
    fn asset_path_literals() {
        assert_eq!(asset("./a b/x.usda").unwrap(), "@./a b/x.usda@");
        assert_eq!(
            asset(r##"..\dir\"q"#é.usd"##).unwrap(),
            r##"@..\dir\"q"#é.usd@"##
        );
        assert_eq!(
            asset("./src dir@x/scene.usda").unwrap(),
            "@@@./src dir@x/scene.usda@@@"
        );
        assert_eq!(asset("a@@@b").unwrap(), r"@@@a\@@@b@@@");
        assert_eq!(asset("@@@@").unwrap(), r"@@@\@@@@@@@");
        assert_eq!(asset("a@").unwrap(), "@@@a@@@@");
        assert_eq!(asset(r"a\@@@").unwrap(), r"@@@a\\@@@@@@");
        assert_eq!(asset(r"a\@b").unwrap(), r"@@@a\@b@@@");
        assert_eq!(asset(r"a\").unwrap(), r"@a\@");
        for p in [r"a@\", r"a\@", r"a\@@", r"@\\"] {
            let e = asset(p).unwrap_err();
            assert!(e.contains("no usda form"), "{p}: {e}");
        }
        for (p, at) in [
            ("a\tb", "character 2 is the control character 0x09"),
            ("\u{85}", "0x85"),
        ] {
            let e = asset(p).unwrap_err();
            assert!(e.contains(at), "{p:?}: {e}");
        }
        assert!(asset("").unwrap_err().contains("empty"));
    }

    /// Identifiers are Unicode XID (what `Sdf.Path.IsValidIdentifier` accepts), not
    /// `is_alphabetic`/`is_alphanumeric`.
    #[test]
    fn identifiers_are_xid() {
        for ok in [
            "x",
            "_",
            "_1",
            "Café",
            "Cafe\u{301}",
            "\u{2118}x",
            "x\u{b7}",
            "Ⅰx",
            "ａ",
            "x\u{200d}",
        ] {
            assert!(valid_identifier(ok), "{ok:?}");
        }
        for bad in [
            "",
            "1x",
            "a-b",
            "x:y",
            "x½",
            "\u{345}x",
            "\u{309b}x",
            "a b",
            "x\u{2028}",
        ] {
            assert!(!valid_identifier(bad), "{bad:?}");
        }
    }
}
