//! Checks that protect openusd 0.6.0 from usda text it does not survive, made before it sees the
//! file: a pre-lexer that skips comments and strings, tracks bracket nesting and reads the name
//! after each prim specifier (`def`, `over`, `class`).
//!
//! `catch_unwind` ([`crate::guarded`]) cannot catch a stack overflow (an abort): these are the
//! fuzzer findings that overflowed openusd's recursive parser, refused up front as input errors.

/// Deepest `(`/`[`/`{` nesting accepted in a usda file (real layers stay below 20).
const MAX_USDA_NESTING: usize = 256;

/// Checks of usda text that openusd 0.6.0 does not survive, made before it sees the file: a prim
/// name that is not an identifier (`def Xform "Ro}"` overflows its stack: a fuzzer finding, which
/// no `catch_unwind` can catch) and nesting deep enough to exhaust a recursive parser. USD itself
/// requires prim names to be identifiers: since USD 24 UTF-8 ones (a letter or `_`, then
/// letters, digits or `_`: `Würfel`, `立方体`; Rust's Unicode `alphabetic`/`alphanumeric`, the
/// test openusd's `sdf::Path` applies, standing in for XID_Start/XID_Continue).
pub fn check_usda_text(bytes: &[u8]) -> Result<(), String> {
    let ident = |s: &[u8]| {
        let Ok(s) = std::str::from_utf8(s) else {
            return false;
        };
        let mut c = s.chars();
        matches!(c.next(), Some(ch) if ch == '_' || ch.is_alphabetic())
            && c.all(|ch| ch == '_' || ch.is_alphanumeric())
    };
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let line_of = |i: usize| bytes[..i].iter().filter(|&&c| c == b'\n').count() + 1;
    let (mut i, mut depth) = (0, 0usize);
    // Skip the `#usda 1.0` line.
    while i < bytes.len() && bytes[i] != b'\n' {
        i += 1;
    }
    // The end of a string starting at `i` (single or triple quoted, ' or ").
    let string_end = |i: usize| -> usize {
        let q = bytes[i];
        let triple = bytes[i..].starts_with(&[q, q, q]);
        let mut j = i + if triple { 3 } else { 1 };
        while j < bytes.len() {
            if bytes[j] == b'\\' {
                j += 2;
                continue;
            }
            if triple && bytes[j..].starts_with(&[q, q, q]) {
                return j + 3;
            }
            if !triple && bytes[j] == q {
                return j + 1;
            }
            j += 1;
        }
        j
    };
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'"' | b'\'' => i = string_end(i),
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_USDA_NESTING {
                    return Err(format!(
                        "line {}: nesting deeper than {MAX_USDA_NESTING} levels",
                        line_of(i)
                    ));
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                i += 1;
            }
            _ if word(c) => {
                let start = i;
                while i < bytes.len() && word(bytes[i]) {
                    i += 1;
                }
                let w = &bytes[start..i];
                if !(w == b"def" || w == b"over" || w == b"class")
                    || (start > 0 && bytes[start - 1] == b'.')
                {
                    continue;
                }
                // specifier [TypeName] "name"
                let skip_ws = |mut k: usize| {
                    while k < bytes.len() && bytes[k].is_ascii_whitespace() {
                        k += 1;
                    }
                    k
                };
                let mut k = skip_ws(i);
                while k < bytes.len() && (word(bytes[k]) || bytes[k] == b'.') {
                    k += 1;
                }
                k = skip_ws(k);
                if k < bytes.len() && bytes[k] == b'"' {
                    let end = string_end(k);
                    let name = &bytes[k + 1..end.saturating_sub(1).max(k + 1)];
                    if !ident(name) {
                        return Err(format!(
                            "line {}: prim name \"{}\" is not an identifier (a letter or _, then letters, digits or _)",
                            line_of(start),
                            String::from_utf8_lossy(name).escape_debug()
                        ));
                    }
                    i = end;
                }
            }
            _ => i += 1,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::IoError;

    #[test]
    fn usda_prim_names_and_nesting_are_checked_before_openusd() {
        // Fuzzer findings: these overflowed openusd 0.6.0's stack (an abort, not a panic).
        let layer = |name: &str| {
            format!("#usda 1.0\n(\n    defaultPrim = \"Root\"\n)\ndef Xform \"{name}\"\n{{\n    def Mesh \"Tri\" {{}}\n}}\n")
        };
        for bad in ["Ro}", "Root\0\0 x", "TexIndices = [0, 1, 7]"] {
            let e = check_usda_text(layer(bad).as_bytes()).unwrap_err();
            assert!(
                e.contains("is not an identifier") && e.contains("line 5"),
                "{e}"
            );
        }
        check_usda_text(layer("Root_1").as_bytes()).unwrap();
        // Strings and comments may hold anything; `class` and `def` inside words are not specifiers.
        let ok = "#usda 1.0\n(\n doc = \"\"\"def X \"a}\" \"\"\"\n)\n# def Xform \"b}\"\ndef Xform \"R\" { custom string default = \"def\" }\n";
        check_usda_text(ok.as_bytes()).unwrap();
        let deep = format!("#usda 1.0\n{}", "[".repeat(300));
        assert!(check_usda_text(deep.as_bytes())
            .unwrap_err()
            .contains("nesting deeper than 256"));
        // Through read_scene: an input error naming the file.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.usda");
        std::fs::write(&p, layer("Ro}")).unwrap();
        let e = super::super::read_scene(&p, None).unwrap_err();
        assert!(
            matches!(e, IoError::Input { .. }) && e.to_string().contains("bad.usda"),
            "{e}"
        );
    }

    #[test]
    fn utf8_prim_names_are_identifiers_and_read() {
        let text = "#usda 1.0\ndef Xform \"World\"\n{\n    def Mesh \"Würfel\"\n    {\n        \
                    int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n        \
                    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    }\n    \
                    def Mesh \"立方体_2\"\n    {\n        int[] faceVertexCounts = [3]\n        \
                    int[] faceVertexIndices = [0, 1, 2]\n        \
                    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    }\n}\n";
        check_usda_text(text.as_bytes()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("utf8.usda");
        std::fs::write(&p, text).unwrap();
        let s = super::super::read_scene(&p, None).unwrap();
        let paths: Vec<&str> = s.meshes.iter().map(|m| m.path.as_str()).collect();
        assert_eq!(paths, ["/World/Würfel", "/World/立方体_2"]);
        // Still not identifiers: a leading digit, punctuation, a space.
        for bad in ["2Würfel", "Wür-fel", "Wür fel"] {
            let t = text.replace("Würfel", bad);
            assert!(check_usda_text(t.as_bytes())
                .unwrap_err()
                .contains("is not an identifier"));
        }
    }
}
