//! The crate file (binary `.usdc`) layout, built in memory: tables of tokens, strings, fields,
//! field sets, paths and specs, the values they point at, and the sections that hold them.
//!
//! Format facts this code relies on (crate-file version 0.8.0; all integers little-endian):
//! - **Bootstrap**, 88 bytes at offset 0: `PXR-USDC`, the version as bytes `[0, 8, 0, 0, 0, 0,
//!   0, 0]`, the TOC's offset (`u64`), 64 reserved zero bytes. Values follow it directly.
//! - **Tables.** A *token* is an interned string (`u32` index); a *string* is a `u32` index into
//!   the token table. A *field* is a (name token, value rep) pair; a *field set* is a run of
//!   field indices ended by `u32::MAX`; a *spec* is (path index, index of its field set's first
//!   entry, spec type: 1 attribute, 6 prim, 7 pseudo-root).
//! - **Value rep** (`u64`): bit 63 array, bit 62 inlined, bit 61 compressed, bits 48..56 the
//!   type, bits 0..48 the payload: the value itself when inlined (bool, `i32`, token index,
//!   string index, specifier, variability), else the file offset of its data. Out-of-line data:
//!   `i64`/`f64` as 8 bytes; arrays (`float[]` 8, `float3[]` 24 (`Vec3f`), `float4[]` 28 (`Vec4f`), `int[]` 3; a single `Vec3f` as its
//!   three floats) as a `u64`
//!   element count then the elements (from version 0.7.0 on, array counts are 64-bit);
//!   compressed `int[]` (16 elements or more here) as the count, then a `u64` byte size and the
//!   integer-coded, LZ4-framed elements ([`super::coding`]); `TfTokenVector` (41) and the string
//!   vector (50) as a `u64` count then `u32` token or string indices, with the array bit
//!   *clear* (they are not `VtArray`s; `primChildren`, `properties` and `subLayers` must have
//!   these types, a `token[]` there is ignored); the layer-offset vector (49) as a count then
//!   (offset, scale) `f64` pairs; a dictionary (31) as a `u64` count then per entry the key's
//!   string index (`u32`), an `i64` offset from that slot to the entry's value rep (the value's
//!   own out-of-line data sits between), and the rep.
//! - **Shading values.** An asset path (12) is inlined as a token index (the table the reader
//!   picks for an inlined asset path); `int2` (`Vec2i`, 22) as two `i32` out of line;
//!   `texCoord2f[]` (`Vec2f` array, 20) as a `u64` count then the pairs; a list op (token 32,
//!   path 34) out of line as a header byte (bit 0 explicit, 1 has explicit items, 2 added,
//!   3 deleted, 4 ordered, 5 prepended, 6 appended), then each present list in the order
//!   explicit, added, prepended, appended, deleted, ordered, as a `u64` count and `u32` token
//!   or path indices. `apiSchemas` is a token list op, a relationship's `targetPaths` and an
//!   attribute's `connectionPaths` path list ops; a relationship spec has type 8. A path used
//!   as a target gets its entry in the path table like any spec's (one entry per path).
//! - **Sections**, in order `TOKENS` (count, uncompressed byte size, then the NUL-terminated
//!   tokens LZ4-framed behind their compressed size), `STRINGS` (count, `u32` token indices),
//!   `FIELDS` (count; the name tokens integer-coded; the reps' bytes LZ4-framed), `FIELDSETS`
//!   (count; integer-coded), `PATHS` (count; the count again; three integer-coded arrays, see
//!   [`CrateFile::finish`]), `SPECS` (count; path indices, field-set indices and spec types,
//!   each integer-coded). Every integer-coded array is written as its compressed byte size
//!   (`u64`) and its LZ4-framed bytes. Then the **TOC**: a `u64` count and per section a
//!   16-byte NUL-padded name, `u64` start and `u64` size.
//!
//! Version 0.8.0 is what usd-core itself writes by default and what every usd-core from 20.x on
//! reads; version 0.4.0 made the compressed structural sections the required form.

use super::coding::{encode_ints, lz4};
use std::collections::HashMap;

const BOOTSTRAP_SIZE: usize = 88;
const VERSION: [u8; 3] = [0, 8, 0];
/// `int[]` values with at least this many elements are written compressed.
const MIN_COMPRESSED_INTS: usize = 16;

// Value types.
const BOOL: u64 = 1;
const INT: u64 = 3;
const INT64: u64 = 5;
const FLOAT: u64 = 8;
const DOUBLE: u64 = 9;
const STRING: u64 = 10;
const TOKEN: u64 = 11;
const ASSET_PATH: u64 = 12;
const VEC2F: u64 = 20;
const VEC2I: u64 = 22;
const VEC3F: u64 = 24;
const VEC4F: u64 = 28;
const DICTIONARY: u64 = 31;
const TOKEN_LIST_OP: u64 = 32;
const PATH_LIST_OP: u64 = 34;
const TOKEN_VECTOR: u64 = 41;
const SPECIFIER: u64 = 42;
const VARIABILITY: u64 = 44;
const LAYER_OFFSET_VECTOR: u64 = 49;
const STRING_VECTOR: u64 = 50;
const VALUE_BLOCK: u64 = 51;

const ARRAY: u64 = 1 << 63;
const INLINED: u64 = 1 << 62;
const COMPRESSED: u64 = 1 << 61;

#[derive(Debug, Clone, Copy)]
pub(super) enum SpecType {
    Attribute = 1,
    Prim = 6,
    PseudoRoot = 7,
    Relationship = 8,
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Specifier {
    Def = 0,
    Over = 1,
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Variability {
    Varying = 0,
    Uniform = 1,
}

/// A field's value.
pub(super) enum Value<'a> {
    Bool(bool),
    Int(i32),
    Int64(i64),
    Double(f64),
    Token(&'a str),
    String(&'a str),
    Specifier(Specifier),
    Variability(Variability),
    TokenVector(Vec<&'a str>),
    StringVector(Vec<&'a str>),
    /// `n` identity layer offsets (offset 0, scale 1).
    IdentityLayerOffsets(usize),
    Dictionary(Vec<(&'a str, Value<'a>)>),
    /// `float[]`.
    Floats(&'a [f32]),
    /// `float3[]` (and `point3f[]`, `normal3f[]`): RGB or xyz triples, flattened.
    Float3s(&'a [f32]),
    /// `float4[]`: quadruples, flattened.
    Float4s(&'a [f32]),
    /// `color3f` (a single `Vec3f`).
    Vec3f([f32; 3]),
    /// `int[]`.
    Ints(&'a [u32]),
    /// `asset`.
    Asset(&'a str),
    /// `int2`.
    Int2([i32; 2]),
    /// `texCoord2f[]` (and `float2[]`): pairs, flattened.
    Float2s(&'a [f32]),
    /// A token list op with only prepended items (`prepend apiSchemas = [...]`).
    PrependedTokens(Vec<&'a str>),
    /// A path list op with explicit items (`rel x = <...>`, `.connect = <...>`): path indices
    /// from [`CrateFile::path`]. Empty: explicitly none (`rel x = None`, `.connect = None`).
    ExplicitPaths(Vec<u32>),
    /// A value block (`= None`), inlined with payload 0.
    Blocked,
}

const LIST_OP_EXPLICIT: u8 = 1;
const LIST_OP_HAS_EXPLICIT: u8 = 1 << 1;
const LIST_OP_HAS_PREPENDED: u8 = 1 << 5;

struct PathEntry {
    token: u32,
    property: bool,
    children: Vec<u32>,
}

/// A crate file under construction: values are appended as specs are added, the tables at
/// [`CrateFile::finish`].
pub(super) struct CrateFile {
    out: Vec<u8>,
    tokens: Vec<String>,
    token_index: HashMap<String, u32>,
    strings: Vec<u32>,
    string_index: HashMap<u32, u32>,
    fields: Vec<(u32, u64)>,
    fieldsets: Vec<u32>,
    specs: Vec<[u32; 3]>,
    paths: Vec<PathEntry>,
    /// (parent, element token, property) to path index.
    path_index: HashMap<(u32, u32, bool), u32>,
}

/// The root path's index.
pub(super) const ROOT: u32 = 0;

impl CrateFile {
    /// An empty file with the root path `/`. `capacity`: the expected size in bytes.
    pub(super) fn new(capacity: usize) -> Self {
        let mut f = CrateFile {
            out: Vec::with_capacity(capacity),
            tokens: Vec::new(),
            token_index: HashMap::new(),
            strings: Vec::new(),
            string_index: HashMap::new(),
            fields: Vec::new(),
            fieldsets: Vec::new(),
            specs: Vec::new(),
            paths: Vec::new(),
            path_index: HashMap::new(),
        };
        f.out.resize(BOOTSTRAP_SIZE, 0);
        // Token 0 is a field name: a property's element token is stored negated, so a property
        // name must never be token 0.
        f.token("primChildren");
        f.paths.push(PathEntry {
            token: 0,
            property: false,
            children: Vec::new(),
        });
        f
    }

    fn token(&mut self, s: &str) -> u32 {
        if let Some(&i) = self.token_index.get(s) {
            return i;
        }
        let i = self.tokens.len() as u32;
        self.tokens.push(s.to_string());
        self.token_index.insert(s.to_string(), i);
        i
    }

    fn string(&mut self, s: &str) -> u32 {
        let t = self.token(s);
        let n = self.strings.len() as u32;
        *self.string_index.entry(t).or_insert_with(|| {
            self.strings.push(t);
            n
        })
    }

    /// Adds the path `parent` + `name` (a prim child, or a property when `property`); its
    /// index (the existing one when the path is already there, e.g. as a relationship target).
    /// Children keep the order they are added in.
    pub(super) fn add_path(&mut self, parent: u32, name: &str, property: bool) -> u32 {
        let token = self.token(name);
        if let Some(&i) = self.path_index.get(&(parent, token, property)) {
            return i;
        }
        let i = self.paths.len() as u32;
        self.path_index.insert((parent, token, property), i);
        self.paths.push(PathEntry {
            token,
            property,
            children: Vec::new(),
        });
        self.paths[parent as usize].children.push(i);
        i
    }

    /// The index of the absolute path `p` (`/A/B` or `/A/B.prop:name`), added with its
    /// ancestors when not there yet.
    pub(super) fn path(&mut self, p: &str) -> Result<u32, String> {
        let bad = || format!("'{p}' is not an absolute path");
        let rest = p.strip_prefix('/').ok_or_else(bad)?;
        let (prims, prop) = match rest.split_once('.') {
            Some((a, b)) => (a, Some(b)),
            None => (rest, None),
        };
        let mut at = ROOT;
        for name in prims.split('/') {
            if name.is_empty() {
                return Err(bad());
            }
            at = self.add_path(at, name, false);
        }
        if let Some(prop) = prop {
            at = self.add_path(at, prop, true);
        }
        Ok(at)
    }

    /// Adds the spec of `path` with `fields` (written in that order). Errors on a value that
    /// cannot be written (non-finite, a NUL in a string, an `int[]` element beyond `i32`).
    pub(super) fn add_spec(
        &mut self,
        path: u32,
        ty: SpecType,
        fields: Vec<(&str, Value)>,
    ) -> Result<(), String> {
        let start = self.fieldsets.len() as u32;
        for (name, v) in &fields {
            let rep = self.value(v).map_err(|e| format!("{name}: {e}"))?;
            let t = self.token(name);
            self.fieldsets.push(self.fields.len() as u32);
            self.fields.push((t, rep));
        }
        self.fieldsets.push(u32::MAX);
        self.specs.push([path, start, ty as u32]);
        Ok(())
    }

    fn pos(&self) -> u64 {
        self.out.len() as u64
    }

    fn put(&mut self, b: &[u8]) {
        self.out.extend_from_slice(b);
    }

    fn put_u64(&mut self, x: u64) {
        self.put(&x.to_le_bytes());
    }

    /// An integer-coded array: its compressed byte size, then the LZ4-framed coding.
    fn put_ints(&mut self, v: &[i32]) -> Result<(), String> {
        let c = lz4(&encode_ints(v))?;
        self.put_u64(c.len() as u64);
        self.put(&c);
        Ok(())
    }

    fn put_floats(&mut self, v: &[f32], per_element: usize) -> Result<(), String> {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!(
                "element {}: non-finite value {}",
                i / per_element,
                v[i]
            ));
        }
        let start = self.out.len();
        self.out.resize(start + 4 * v.len(), 0);
        for (b, x) in self.out[start..].chunks_exact_mut(4).zip(v) {
            b.copy_from_slice(&x.to_le_bytes());
        }
        Ok(())
    }

    /// The value's representation in a field: small values inlined in it, others written at
    /// the current position with the representation pointing there (type in bits 48..).
    fn value(&mut self, v: &Value) -> Result<u64, String> {
        let inline = |ty: u64, payload: u64| INLINED | ty << 48 | payload;
        let at = self.pos();
        let heap = |ty: u64| ty << 48 | at;
        Ok(match v {
            Value::Bool(b) => inline(BOOL, *b as u64),
            Value::Blocked => inline(VALUE_BLOCK, 0),
            Value::Int(x) => inline(INT, *x as u32 as u64),
            Value::Specifier(s) => inline(SPECIFIER, *s as u64),
            Value::Variability(s) => inline(VARIABILITY, *s as u64),
            Value::Token(s) => inline(TOKEN, self.token(no_nul(s)?) as u64),
            Value::String(s) => inline(STRING, self.string(no_nul(s)?) as u64),
            Value::Asset(s) => inline(ASSET_PATH, self.token(no_nul(s)?) as u64),
            Value::Int64(x) => {
                self.put(&x.to_le_bytes());
                heap(INT64)
            }
            Value::Double(x) => {
                if !x.is_finite() {
                    return Err(format!("non-finite value {x}"));
                }
                self.put(&x.to_le_bytes());
                heap(DOUBLE)
            }
            Value::Int2(v) => {
                for x in v {
                    self.put(&x.to_le_bytes());
                }
                heap(VEC2I)
            }
            Value::TokenVector(v) => {
                let ix = self.tokens(v)?;
                self.put_indices(&ix);
                heap(TOKEN_VECTOR)
            }
            Value::StringVector(v) => {
                let ix = v
                    .iter()
                    .map(|s| no_nul(s).map(|s| self.string(s)))
                    .collect::<Result<Vec<_>, _>>()?;
                self.put_indices(&ix);
                heap(STRING_VECTOR)
            }
            Value::PrependedTokens(v) => {
                let ix = self.tokens(v)?;
                self.put(&[LIST_OP_HAS_PREPENDED]);
                self.put_indices(&ix);
                heap(TOKEN_LIST_OP)
            }
            Value::ExplicitPaths(v) => {
                self.put(&[LIST_OP_EXPLICIT | LIST_OP_HAS_EXPLICIT]);
                self.put_indices(v);
                heap(PATH_LIST_OP)
            }
            Value::IdentityLayerOffsets(n) => {
                self.put_u64(*n as u64);
                for _ in 0..*n {
                    self.put(&0f64.to_le_bytes());
                    self.put(&1f64.to_le_bytes());
                }
                heap(LAYER_OFFSET_VECTOR)
            }
            Value::Dictionary(entries) => {
                self.put_dictionary(entries)?;
                heap(DICTIONARY)
            }
            Value::Floats(v) => {
                self.put_float_array(v, 1, "values")?;
                ARRAY | heap(FLOAT)
            }
            Value::Float2s(v) => {
                self.put_float_array(v, 2, "pairs")?;
                ARRAY | heap(VEC2F)
            }
            Value::Float3s(v) => {
                self.put_float_array(v, 3, "triples")?;
                ARRAY | heap(VEC3F)
            }
            Value::Float4s(v) => {
                self.put_float_array(v, 4, "quadruples")?;
                ARRAY | heap(VEC4F)
            }
            Value::Vec3f(v) => {
                self.put_floats(v, 3)?;
                heap(VEC3F)
            }
            Value::Ints(v) => match self.put_int_array(v)? {
                true => ARRAY | COMPRESSED | heap(INT),
                false => ARRAY | heap(INT),
            },
        })
    }

    /// The tokens' indices, each checked for NUL characters and interned.
    fn tokens(&mut self, v: &[&str]) -> Result<Vec<u32>, String> {
        v.iter().map(|s| no_nul(s).map(|s| self.token(s))).collect()
    }

    /// A dictionary: its entry count, then per entry the key's string index, an `i64` offset
    /// from that slot to the value's representation, the value's payload and its
    /// representation (the offset is patched once the payload's size is known).
    fn put_dictionary(&mut self, entries: &[(&str, Value)]) -> Result<(), String> {
        self.put_u64(entries.len() as u64);
        for (k, v) in entries {
            let key = self.string(no_nul(k)?);
            self.put(&key.to_le_bytes());
            let slot = self.pos();
            self.put(&0i64.to_le_bytes());
            let rep = self.value(v).map_err(|e| format!("{k}: {e}"))?;
            let rep_at = self.pos();
            self.put_u64(rep);
            let off = (rep_at - slot) as i64;
            self.out[slot as usize..slot as usize + 8].copy_from_slice(&off.to_le_bytes());
        }
        Ok(())
    }

    /// A float array of `width`-wide elements (`unit` names them in the error when the floats
    /// do not fill whole elements): the element count, then the floats.
    fn put_float_array(&mut self, v: &[f32], width: usize, unit: &str) -> Result<(), String> {
        if v.len() % width != 0 {
            return Err(format!("{} values are not whole {unit}", v.len()));
        }
        self.put_u64((v.len() / width) as u64);
        self.put_floats(v, width)
    }

    /// An `int[]`: the count, then the values, integer-coded when there are enough of them to
    /// gain from it (then `true`: the representation is marked compressed).
    fn put_int_array(&mut self, v: &[u32]) -> Result<bool, String> {
        let ints = v
            .iter()
            .enumerate()
            .map(|(i, &x)| i32::try_from(x).map_err(|_| format!("element {i}: {x} exceeds int")))
            .collect::<Result<Vec<i32>, _>>()?;
        self.put_u64(ints.len() as u64);
        if ints.len() >= MIN_COMPRESSED_INTS {
            self.put_ints(&ints)?;
            Ok(true)
        } else {
            for x in ints {
                self.put(&x.to_le_bytes());
            }
            Ok(false)
        }
    }

    /// A `u64` count, then the `u32` indices.
    fn put_indices(&mut self, ix: &[u32]) {
        self.put_u64(ix.len() as u64);
        for i in ix {
            self.put(&i.to_le_bytes());
        }
    }

    /// The three arrays of the `PATHS` section, from a depth-first walk of the path tree (a
    /// node, then its children in order): each entry's path index; its element token (negated
    /// for a property, 0 and unused for the root); and its jump: -2 a leaf with no next
    /// sibling, -1 a node whose first child follows and that has no next sibling, 0 a leaf
    /// whose next sibling follows, n > 0 a node with children whose next sibling is n entries
    /// on.
    fn encode_paths(&self) -> [Vec<i32>; 3] {
        let mut e = [Vec::new(), Vec::new(), Vec::new()];
        self.walk(ROOT, false, &mut e);
        e
    }

    fn walk(&self, node: u32, has_sibling: bool, e: &mut [Vec<i32>; 3]) {
        let me = e[0].len();
        let p = &self.paths[node as usize];
        e[0].push(node as i32);
        e[1].push(if p.property {
            -(p.token as i32)
        } else {
            p.token as i32
        });
        e[2].push(0);
        for (k, &c) in p.children.iter().enumerate() {
            self.walk(c, k + 1 < p.children.len(), e);
        }
        e[2][me] = match (!p.children.is_empty(), has_sibling) {
            (true, true) => (e[0].len() - me) as i32,
            (true, false) => -1,
            (false, true) => 0,
            (false, false) => -2,
        };
    }

    /// Appends the sections and the TOC, fills in the bootstrap; the file's bytes.
    pub(super) fn finish(mut self) -> Result<Vec<u8>, String> {
        let mut toc: Vec<(&str, u64, u64)> = Vec::new();
        let mut section = |f: &mut Self, name: &'static str, start: u64| {
            toc.push((name, start, f.pos() - start));
        };

        let start = self.pos();
        let mut chars = Vec::new();
        for t in &self.tokens {
            chars.extend_from_slice(t.as_bytes());
            chars.push(0);
        }
        self.put_u64(self.tokens.len() as u64);
        self.put_u64(chars.len() as u64);
        let c = lz4(&chars)?;
        self.put_u64(c.len() as u64);
        self.put(&c);
        section(&mut self, "TOKENS", start);

        let start = self.pos();
        let strings = std::mem::take(&mut self.strings);
        self.put_indices(&strings);
        section(&mut self, "STRINGS", start);

        let start = self.pos();
        let fields = std::mem::take(&mut self.fields);
        self.put_u64(fields.len() as u64);
        self.put_ints(&fields.iter().map(|f| f.0 as i32).collect::<Vec<_>>())?;
        let reps: Vec<u8> = fields.iter().flat_map(|f| f.1.to_le_bytes()).collect();
        let c = lz4(&reps)?;
        self.put_u64(c.len() as u64);
        self.put(&c);
        section(&mut self, "FIELDS", start);

        let start = self.pos();
        let sets: Vec<i32> = self.fieldsets.iter().map(|&i| i as i32).collect();
        self.put_u64(sets.len() as u64);
        self.put_ints(&sets)?;
        section(&mut self, "FIELDSETS", start);

        let start = self.pos();
        let [indices, tokens, jumps] = self.encode_paths();
        self.put_u64(self.paths.len() as u64);
        self.put_u64(indices.len() as u64);
        self.put_ints(&indices)?;
        self.put_ints(&tokens)?;
        self.put_ints(&jumps)?;
        section(&mut self, "PATHS", start);

        let start = self.pos();
        let specs = std::mem::take(&mut self.specs);
        self.put_u64(specs.len() as u64);
        for k in 0..3 {
            self.put_ints(&specs.iter().map(|s| s[k] as i32).collect::<Vec<_>>())?;
        }
        section(&mut self, "SPECS", start);

        let toc_at = self.pos();
        self.put_u64(toc.len() as u64);
        for (name, start, size) in toc {
            let mut n = [0u8; 16];
            n[..name.len()].copy_from_slice(name.as_bytes());
            self.put(&n);
            self.put_u64(start);
            self.put_u64(size);
        }
        self.out[..8].copy_from_slice(b"PXR-USDC");
        self.out[8..11].copy_from_slice(&VERSION);
        self.out[16..24].copy_from_slice(&toc_at.to_le_bytes());
        Ok(self.out)
    }
}

/// `s`, refused if it holds a NUL character (the crate file's strings are NUL-terminated).
fn no_nul(s: &str) -> Result<&str, String> {
    if s.contains('\0') {
        return Err(format!("{s:?} contains a NUL character"));
    }
    Ok(s)
}
