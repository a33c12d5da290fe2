//! Sampling a [`MaterialAlbedo`] (module docs of [`super`]: "Sampling"): the texture read once,
//! its value at a triangle's point or per mesh point.

use super::{MaterialAlbedo, MaterialColor, MaterialTexture};
use crate::texture::{read_texture_bytes, read_texture_image, TextureImage};
use crate::usd::{MeshUv, SourceMesh};
use crate::IoError;
use openusd::ar::{self, Resolver as _};

/// A [`MaterialAlbedo`] ready to sample (module docs: "Sampling").
#[derive(Debug, Clone)]
pub struct LoadedAlbedo {
    kind: Loaded,
}

#[derive(Debug, Clone)]
enum Loaded {
    Constant([f64; 3]),
    // Boxed: one per prim, and the constant variant is small.
    Texture {
        image: TextureImage,
        texture: Box<MaterialTexture>,
    },
}

impl LoadedAlbedo {
    /// Reads the texture, if any, once (errors name the texture file and the material).
    pub(super) fn read(m: &MaterialAlbedo) -> Result<LoadedAlbedo, IoError> {
        let kind = match &m.source {
            MaterialColor::Constant(c) => Loaded::Constant(*c),
            MaterialColor::Texture(t) => {
                let context = format!("the UsdUVTexture inputs:file of material {}", m.material);
                let image = read_image(t).map_err(|e| match e {
                    IoError::Input { path, msg } => IoError::Input {
                        path,
                        msg: format!("{msg} ({context})"),
                    },
                    IoError::Data { path, msg } => IoError::Data {
                        path,
                        msg: format!("{msg} ({context})"),
                    },
                    other => other,
                })?;
                Loaded::Texture {
                    image,
                    texture: Box::new(t.clone()),
                }
            }
        };
        Ok(LoadedAlbedo { kind })
    }

    /// True for a texture (per-point values), false for a constant.
    pub fn is_texture(&self) -> bool {
        matches!(self.kind, Loaded::Texture { .. })
    }

    /// The constant, for a constant `diffuseColor`.
    pub fn constant(&self) -> Option<[f64; 3]> {
        match self.kind {
            Loaded::Constant(c) => Some(c),
            Loaded::Texture { .. } => None,
        }
    }

    /// The albedo at barycentric coordinates `bary` of `mesh`'s triangle `triangle` (the mesh the
    /// material was read with), clamped to `[0, 1]`.
    pub fn at(&self, mesh: &SourceMesh, triangle: usize, bary: [f64; 3]) -> [f64; 3] {
        match &self.kind {
            Loaded::Constant(c) => *c,
            Loaded::Texture { image, texture } => {
                let uv = corner_uvs(mesh, &texture.uv, triangle);
                let mut p = [0.0; 2];
                for (w, c) in bary.iter().zip(uv) {
                    p[0] += w * f64::from(c[0]);
                    p[1] += w * f64::from(c[1]);
                }
                clamp01(sample(image, texture, p)).0
            }
        }
    }

    /// One albedo per point of `mesh` ([`Self::per_vertex_counted`] without the count).
    pub fn per_vertex(&self, mesh: &SourceMesh) -> Vec<[f64; 3]> {
        self.per_vertex_counted(mesh).0
    }

    /// One albedo per point of `mesh`, and how many channels were clamped to `[0, 1]`. Vertex
    /// UVs: the sample at the point's UV. Corner (faceVarying) UVs: the mean of the samples at
    /// the point's distinct face-vertices among the triangles' corners, because the bake takes
    /// one albedo per bake point and splitting points at UV seams would change the vertex count
    /// (and the layout of the output primvars); inside a UV island every corner of a point has
    /// the same UV, so the mean is the sample. A point no triangle uses takes the texture's
    /// `fallback` through the output selection. A constant gives the constant everywhere.
    pub fn per_vertex_counted(&self, mesh: &SourceMesh) -> (Vec<[f64; 3]>, usize) {
        let n = mesh.positions.len();
        let (image, texture) = match &self.kind {
            Loaded::Constant(c) => return (vec![*c; n], 0),
            Loaded::Texture { image, texture } => (image, texture),
        };
        let mut clamped = 0;
        let mut clamp = |v: [f64; 3]| {
            let (c, k) = clamp01(v);
            clamped += k;
            c
        };
        let out = match &texture.uv {
            MeshUv::Vertex(uv) => uv
                .iter()
                .map(|u| clamp(sample(image, texture, u.map(f64::from))))
                .collect(),
            MeshUv::Corner(uv) => {
                let mut sum = vec![[0.0; 3]; n];
                let mut count = vec![0u32; n];
                let mut seen = vec![false; uv.len()];
                for (tri, corners) in mesh.triangles.iter().zip(&mesh.triangle_corners) {
                    for (&v, &k) in tri.iter().zip(corners) {
                        if std::mem::replace(&mut seen[k as usize], true) {
                            continue;
                        }
                        let s = sample(image, texture, uv[k as usize].map(f64::from));
                        for j in 0..3 {
                            sum[v as usize][j] += s[j];
                        }
                        count[v as usize] += 1;
                    }
                }
                let fallback = select(texture, texture.fallback);
                sum.iter()
                    .zip(&count)
                    .map(|(s, &c)| {
                        clamp(if c == 0 {
                            fallback
                        } else {
                            s.map(|x| x / f64::from(c))
                        })
                    })
                    .collect()
            }
            // The reader never builds a texture albedo without UVs.
            MeshUv::None => vec![clamp(select(texture, texture.fallback)); n],
        };
        (out, clamped)
    }

    /// One albedo per original face of `mesh` (faces of `face_vertex_counts`), and how many
    /// channels were clamped: the mean of the samples at the face's corners (per-face albedo, as
    /// a `GeomSubset` binding gives it; module docs of [`super`]). A constant gives the constant.
    pub fn per_face_counted(&self, mesh: &SourceMesh) -> (Vec<[f64; 3]>, usize) {
        let nf = mesh.face_vertex_counts.len();
        let (image, texture) = match &self.kind {
            Loaded::Constant(c) => return (vec![*c; nf], 0),
            Loaded::Texture { image, texture } => (image, texture),
        };
        let uv_of = |k: usize| -> Option<[f32; 2]> {
            match &texture.uv {
                MeshUv::Vertex(v) => Some(v[mesh.face_vertex_indices[k] as usize]),
                MeshUv::Corner(c) => Some(c[k]),
                MeshUv::None => None,
            }
        };
        let mut clamped = 0;
        let mut out = Vec::with_capacity(nf);
        let mut k0 = 0usize;
        for &n in &mesh.face_vertex_counts {
            let n = n as usize;
            let mut sum = [0.0; 3];
            for k in k0..k0 + n {
                let s = match uv_of(k) {
                    Some(uv) => sample(image, texture, uv.map(f64::from)),
                    None => select(texture, texture.fallback),
                };
                (0..3).for_each(|j| sum[j] += s[j]);
            }
            let mean = if n == 0 {
                select(texture, texture.fallback)
            } else {
                sum.map(|x| x / n as f64)
            };
            let (c, k) = clamp01(mean);
            clamped += k;
            out.push(c);
            k0 += n;
        }
        (out, clamped)
    }
}

/// The texture of `t`: a file, or an entry of a `.usdz` package (module docs: "Texture files").
fn read_image(t: &MaterialTexture) -> Result<TextureImage, IoError> {
    let name = t.file.to_string_lossy();
    if !ar::is_package_relative_path(&name) {
        if !t.file.is_file() {
            return Err(IoError::input(&t.file, "no such texture file"));
        }
        return read_texture_image(&t.file, t.color_space);
    }
    let resolved = ar::ResolvedPath::new(t.file.clone());
    let bytes = ar::DefaultResolver::new()
        .open_asset(&resolved)
        .and_then(|mut a| a.read_all())
        .map_err(|e| {
            IoError::input(
                &t.file,
                format!("no such texture in the usdz package ({e})"),
            )
        })?;
    read_texture_bytes(&t.file, &bytes, t.color_space)
}

/// The UVs of triangle `t`'s corners in the UV set `uv` of `mesh`.
fn corner_uvs(mesh: &SourceMesh, uv: &MeshUv, t: usize) -> [[f32; 2]; 3] {
    match uv {
        MeshUv::Vertex(v) => mesh.triangles[t].map(|i| v[i as usize]),
        MeshUv::Corner(c) => mesh.triangle_corners[t].map(|k| c[k as usize]),
        MeshUv::None => [[0.0; 2]; 3],
    }
}

/// `UsdUVTexture` at `uv`: bilinear sample, `value * scale + bias`, the connected output.
fn sample(image: &TextureImage, t: &MaterialTexture, uv: [f64; 2]) -> [f64; 3] {
    let s = image.sample_bilinear_st(uv, t.wrap[0], t.wrap[1]);
    select(t, std::array::from_fn(|c| s[c] * t.scale[c] + t.bias[c]))
}

/// The connected output of an RGBA value: `rgb`, or one channel as grey.
fn select(t: &MaterialTexture, v: [f64; 4]) -> [f64; 3] {
    match t.output.as_str() {
        "r" => [v[0]; 3],
        "g" => [v[1]; 3],
        "b" => [v[2]; 3],
        _ => [v[0], v[1], v[2]],
    }
}

/// Clamped to `[0, 1]` (non-finite to 0), with the number of channels changed.
pub(super) fn clamp01(v: [f64; 3]) -> ([f64; 3], usize) {
    let mut k = 0;
    let c = v.map(|x| {
        let y = if x.is_finite() {
            x.clamp(0.0, 1.0)
        } else {
            0.0
        };
        k += (y != x) as usize;
        y
    });
    (c, k)
}
