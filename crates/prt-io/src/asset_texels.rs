//! The texels of an asset's texture bake: from every prim's UV set to the surface points the
//! bake gathers at ([`texels`]), and from the bake's per-point results back to per-prim texel
//! planes with gutters ([`AssetTexels::planes`]).
//!
//! Conventions (those of [`prt_core::texture`]): a `width × height` texture per prim, texel
//! `(i, j)` (column, row; row 0 the top, `v = 1`) at index `j * width + i`, its centre at
//! `((i + ½)/width, 1 - (j + ½)/height)`. Every texel a UV triangle overlaps gets a surface
//! point on that triangle (the one covering most of it); the prim's triangles are those of the
//! merged bake mesh from its [`Span`]. Each prim has its own texture, baked in the prim's own UV
//! set (`primvars:<uv>`).
//!
//! Albedo: a texel on a face whose material (the prim's, or its `GeomSubset`'s) takes its
//! diffuse colour from a texture gets that texture's value at the texel
//! ([`AssetTexels::sample_material_albedo`]), the per-vertex bake its value at every vertex
//! (`crate::asset::merge_with`).
//!
//! Planes: the transfer of every covered texel, per coefficient and colour channel, then its
//! error (the L2 norm over coefficients of `sqrt(noise² + bias² + solve²)`, largest channel, as the
//! per-vertex `primvars:prt:transferError`), then the coverage mask (1 inside a chart, 0
//! elsewhere). Glossy matrices, when baked, are planes of their own ([`AssetTexels::glossy_planes`],
//! row-major: `glossy.<row>.<column>`, per colour channel `.R|G|B` when RGB). Texels outside every chart are filled, `gutter` texels deep, from their covered
//! neighbours ([`prt_core::texture::gutter`]), so that a bilinear lookup near a chart's border
//! never reads an unbaked texel; the mask stays 0 there.
//!
//! Memory: once a prim's surface points are made only its texel indices and mask are kept (not
//! the [`TexelMap`]'s per-texel records), the points go to the bake ([`AssetTexels::take_points`]),
//! and planes are dilated one at a time; [`crate::texel_memory`] models what each phase holds,
//! so the CLI checks `--max-memory` before calling [`texels`].

use crate::asset::Span;
use crate::usd::Scene;
use prt_core::bake::{SurfacePoint, SurfaceTransfer};
use prt_core::texture::{self, TexelMap, TexelStats};

/// The texels of one prim: what is kept of its [`TexelMap`] once its surface points are made
/// (the map's per-texel records are dropped: a texture holds millions of texels).
#[derive(Debug, Clone)]
pub struct PrimTexels {
    /// Index of the prim in the scene's meshes.
    pub prim: usize,
    /// Storage index of every covered texel, increasing; texel `t` of the prim is surface
    /// point `first + t`.
    pub indices: Vec<u32>,
    /// `width × height` flags: covered texels.
    pub mask: Vec<bool>,
    pub stats: TexelStats,
    /// Index of its first texel among the bake's surface points.
    pub first: usize,
    /// Its first triangle in the merged bake mesh (the surface points name merged triangles).
    pub triangle0: usize,
}

/// Every prim's texels, and the bake's surface points in prim order (handed to the bake by
/// [`AssetTexels::take_points`]).
#[derive(Debug, Clone)]
pub struct AssetTexels {
    pub width: u32,
    pub height: u32,
    /// The UV set (primvar name).
    pub uv: String,
    pub prims: Vec<PrimTexels>,
    pub points: Vec<SurfacePoint>,
}

/// The UV triangles of prim `m` in its UV set `uv`, or the error naming the prim.
pub(crate) fn prim_uvs(m: &crate::usd::SourceMesh, uv: &str) -> Result<Vec<[[f32; 2]; 3]>, String> {
    m.triangle_uvs().ok_or_else(|| {
        format!(
            "prim {} has no UV set primvars:{uv} (a texture bake needs one: --uv names another)",
            m.path
        )
    })
}

/// One prim's texel planes: `names[k]` is the channel whose values are `values[k]`
/// (`width × height` each, texel index order).
#[derive(Debug, Clone)]
pub struct TexelPlanes {
    pub names: Vec<String>,
    pub values: Vec<Vec<f32>>,
}

/// The channel name of coefficient `i`, colour channel `c` of `channels` (1: grey).
pub fn transfer_channel(i: usize, c: usize, channels: usize) -> String {
    if channels == 1 {
        format!("transfer.{i}")
    } else {
        format!("transfer.{i}.{}", ["R", "G", "B"][c])
    }
}

/// The channel name of glossy matrix entry `(row, column)`, matrix `c` of `channels` (1: grey).
pub fn glossy_channel(row: usize, column: usize, c: usize, channels: usize) -> String {
    if channels == 1 {
        format!("glossy.{row}.{column}")
    } else {
        format!("glossy.{row}.{column}.{}", ["R", "G", "B"][c])
    }
}

/// The error and mask channel names.
pub const ERROR_CHANNEL: &str = "error";
pub const MASK_CHANNEL: &str = "mask";

/// The texels of every prim of `scene` (merged as `spans`) that a bake gathers at: a `width ×
/// height` texture per prim in its UV set `uv`. Fails naming the prim when a prim lacks the UV
/// set, and on a bad size or non-finite UVs ([`TexelMap::build`]). Prims whose transfer goes
/// nowhere (instance proxies in an override layer, `skip`) get no texels.
pub fn texels(
    scene: &Scene,
    spans: &[Span],
    width: u32,
    height: u32,
    uv: &str,
    skip: impl Fn(usize) -> bool,
) -> Result<AssetTexels, String> {
    let mut prims = Vec::new();
    let mut points = Vec::new();
    for (k, (m, span)) in scene.meshes.iter().zip(spans).enumerate() {
        if skip(k) {
            continue;
        }
        let uvs = prim_uvs(m, uv)?;
        let map =
            TexelMap::build(width, height, &uvs).map_err(|e| format!("prim {}: {e}", m.path))?;
        drop(uvs);
        let first = points.len();
        points.extend(map.texels.iter().map(|t| SurfacePoint {
            triangle: (span.triangle0 + t.triangle as usize) as u32,
            bary: t.bary,
            albedo: None,
        }));
        prims.push(PrimTexels {
            prim: k,
            indices: map.texels.iter().map(|t| t.index).collect(),
            mask: map.mask,
            stats: map.stats,
            first,
            triangle0: span.triangle0,
        });
    }
    Ok(AssetTexels {
        width,
        height,
        uv: uv.to_string(),
        prims,
        points,
    })
}

impl AssetTexels {
    /// Gives every texel on a face whose material takes its diffuse colour from a texture (the
    /// prim's bound material, or that of the `GeomSubset` holding the face) that texture's albedo
    /// at the texel's surface point (sampled in the material's own UV set,
    /// [`crate::usd::material::LoadedAlbedo::at`]); other texels keep the interpolation of the
    /// corners' albedo. Fails naming the texture and material when it cannot be read.
    pub fn sample_material_albedo(&mut self, scene: &Scene) -> Result<(), crate::IoError> {
        for p in &self.prims {
            let mesh = &scene.meshes[p.prim];
            let own = match &mesh.material {
                Some(m) => Some(m.load()?),
                None => None,
            };
            let subsets = mesh
                .subsets
                .iter()
                .map(|s| s.material.load())
                .collect::<Result<Vec<_>, _>>()?;
            if own.as_ref().is_none_or(|l| !l.is_texture())
                && !subsets.iter().any(|l| l.is_texture())
            {
                continue;
            }
            let (faces, face_subset) = (mesh.triangle_faces(), mesh.face_subsets());
            for sp in &mut self.points[p.first..p.first + p.indices.len()] {
                let tri = sp.triangle as usize - p.triangle0;
                let loaded = match face_subset[faces[tri] as usize] {
                    Some(k) => Some(&subsets[k]),
                    None => own.as_ref(),
                };
                if let Some(l) = loaded.filter(|l| l.is_texture()) {
                    sp.albedo = Some(l.at(mesh, tri, sp.bary));
                }
            }
        }
        Ok(())
    }

    /// The surface points, handed to the bake (which owns them while it runs); they are not
    /// needed to write the planes, so none are left here (a texture's points are its largest
    /// per-texel data). Call after [`AssetTexels::sample_material_albedo`].
    pub fn take_points(&mut self) -> Vec<SurfacePoint> {
        std::mem::take(&mut self.points)
    }

    /// The planes of prim entry `k` (an index into [`AssetTexels::prims`]) from the bake's
    /// surface transfer, with `gutter` texels of gutter (module docs).
    pub fn planes(
        &self,
        k: usize,
        surface: &SurfaceTransfer,
        gutter: u32,
    ) -> Result<TexelPlanes, String> {
        let (ch, nc) = (surface.channels(), surface.coefficients());
        // Per texel: every coefficient of every channel, then the error (the planes' order).
        let mut values = self.dilated(k, ch * nc + 1, gutter, |sp, v| {
            v[..ch * nc].copy_from_slice(surface.transfer.point(sp));
            v[ch * nc] = surface.transfer_error(sp) as f32;
        })?;
        let mut names: Vec<String> = (0..ch)
            .flat_map(|c| (0..nc).map(move |i| transfer_channel(i, c, ch)))
            .collect();
        names.push(ERROR_CHANNEL.into());
        names.push(MASK_CHANNEL.into());
        let mask = &self.prims[k].mask;
        values.push(mask.iter().map(|&m| f32::from(u8::from(m))).collect());
        Ok(TexelPlanes { names, values })
    }

    /// The glossy matrices of prim entry `k` as planes (channel names [`glossy_channel`]) and
    /// their noise ([`ERROR_CHANNEL`]: the Frobenius norm of the 1-sigma noise of the largest
    /// channel's matrix), with `gutter` texels of gutter; `None` when the bake has no glossy
    /// matrices.
    pub fn glossy_planes(
        &self,
        k: usize,
        surface: &SurfaceTransfer,
        gutter: u32,
    ) -> Result<Option<TexelPlanes>, String> {
        let Some(glossy) = &surface.glossy else {
            return Ok(None);
        };
        let (nc, gc) = (glossy.coefficients(), glossy.channels());
        // Per texel: every entry of every matrix, then the noise (the planes' order).
        let stride = glossy.layout().stride();
        let values = self.dilated(k, stride + 1, gutter, |sp, v| {
            v[..stride].copy_from_slice(glossy.point(sp));
            v[stride] = surface.glossy_error(sp) as f32;
        })?;
        let mut names: Vec<String> = (0..gc)
            .flat_map(|c| {
                (0..nc).flat_map(move |row| (0..nc).map(move |col| glossy_channel(row, col, c, gc)))
            })
            .collect();
        names.push(ERROR_CHANNEL.into());
        Ok(Some(TexelPlanes { names, values }))
    }

    /// `per` planes of prim entry `k`: `fill(point, values)` writes each covered texel's `per`
    /// values (its surface point's index) into the planes, then the gutter fills `gutter` texels
    /// beyond the charts, one plane at a time (the same values as on texel-major data: each
    /// channel's means are its own), so no texel-major copy of the planes is ever alive.
    fn dilated(
        &self,
        k: usize,
        per: usize,
        gutter: u32,
        fill: impl Fn(usize, &mut [f32]),
    ) -> Result<Vec<Vec<f32>>, String> {
        let p = &self.prims[k];
        let n = texture::texel_count(self.width, self.height).map_err(|e| e.to_string())?;
        let mut planes = vec![vec![0f32; n]; per];
        let mut v = vec![0f32; per];
        for (t, &index) in p.indices.iter().enumerate() {
            fill(p.first + t, &mut v);
            for (plane, &x) in planes.iter_mut().zip(&v) {
                plane[index as usize] = x;
            }
        }
        for plane in &mut planes {
            texture::gutter::dilate(self.width, self.height, &p.mask, plane, 1, gutter)
                .map_err(|e| e.to_string())?;
        }
        Ok(planes)
    }
}
