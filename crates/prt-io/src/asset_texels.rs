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

use crate::asset::Span;
use crate::usd::Scene;
use prt_core::bake::{SurfacePoint, SurfaceTransfer};
use prt_core::texture::{self, TexelMap};

/// The texels of one prim.
#[derive(Debug, Clone)]
pub struct PrimTexels {
    /// Index of the prim in the scene's meshes.
    pub prim: usize,
    pub map: TexelMap,
    /// Index of its first texel among the bake's surface points.
    pub first: usize,
}

/// Every prim's texels, and the bake's surface points in prim order.
#[derive(Debug, Clone)]
pub struct AssetTexels {
    pub width: u32,
    pub height: u32,
    /// The UV set (primvar name).
    pub uv: String,
    pub prims: Vec<PrimTexels>,
    pub points: Vec<SurfacePoint>,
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
        let uvs = m.triangle_uvs().ok_or_else(|| {
            format!(
                "prim {} has no UV set primvars:{uv} (a texture bake needs one: --uv names another)",
                m.path
            )
        })?;
        let map =
            TexelMap::build(width, height, &uvs).map_err(|e| format!("prim {}: {e}", m.path))?;
        let first = points.len();
        points.extend(map.texels.iter().map(|t| SurfacePoint {
            triangle: (span.triangle0 + t.triangle as usize) as u32,
            bary: t.bary,
            albedo: None,
        }));
        prims.push(PrimTexels {
            prim: k,
            map,
            first,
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
            for (t, texel) in p.map.texels.iter().enumerate() {
                let tri = texel.triangle as usize;
                let loaded = match face_subset[faces[tri] as usize] {
                    Some(k) => Some(&subsets[k]),
                    None => own.as_ref(),
                };
                if let Some(l) = loaded.filter(|l| l.is_texture()) {
                    self.points[p.first + t].albedo = Some(l.at(mesh, tri, texel.bary));
                }
            }
        }
        Ok(())
    }

    /// The planes of prim entry `k` (an index into [`AssetTexels::prims`]) from the bake's
    /// surface transfer, with `gutter` texels of gutter (module docs).
    pub fn planes(
        &self,
        k: usize,
        surface: &SurfaceTransfer,
        gutter: u32,
    ) -> Result<TexelPlanes, String> {
        let (ch, nc) = (surface.channels, surface.coefficients);
        // Per texel: every coefficient of every channel, then the error (the planes' order).
        let mut values = self.dilated(k, ch * nc + 1, gutter, |sp, v| {
            for c in 0..ch {
                v[c * nc..(c + 1) * nc].copy_from_slice(surface.transfer_of(sp, c));
            }
            v[ch * nc] = surface.transfer_error(sp) as f32;
        })?;
        let mut names: Vec<String> = (0..ch)
            .flat_map(|c| (0..nc).map(move |i| transfer_channel(i, c, ch)))
            .collect();
        names.push(ERROR_CHANNEL.into());
        names.push(MASK_CHANNEL.into());
        let mask = &self.prims[k].map.mask;
        values.push(mask.iter().map(|&m| f32::from(u8::from(m))).collect());
        Ok(TexelPlanes { names, values })
    }

    /// The glossy matrices of prim entry `k` as planes (channel names [`glossy_channel`]), with
    /// `gutter` texels of gutter; `None` when the bake has no glossy matrices.
    pub fn glossy_planes(
        &self,
        k: usize,
        surface: &SurfaceTransfer,
        gutter: u32,
    ) -> Result<Option<TexelPlanes>, String> {
        let Some(glossy) = &surface.glossy else {
            return Ok(None);
        };
        let nc = surface.coefficients;
        let per = surface.glossy_channels * nc * nc;
        let values = self.dilated(k, per, gutter, |sp, v| {
            v.copy_from_slice(&glossy[sp * per..(sp + 1) * per]);
        })?;
        let gc = surface.glossy_channels;
        let names = (0..gc)
            .flat_map(|c| {
                (0..nc).flat_map(move |row| (0..nc).map(move |col| glossy_channel(row, col, c, gc)))
            })
            .collect();
        Ok(Some(TexelPlanes { names, values }))
    }

    /// `per` planes of prim entry `k`: `fill(point, values)` writes each covered texel's `per`
    /// values (its surface point's index), then the gutter fills `gutter` texels beyond the
    /// charts (it works on texel-major values); returned one plane per value.
    fn dilated(
        &self,
        k: usize,
        per: usize,
        gutter: u32,
        fill: impl Fn(usize, &mut [f32]),
    ) -> Result<Vec<Vec<f32>>, String> {
        let p = &self.prims[k];
        let n = texture::texel_count(self.width, self.height).map_err(|e| e.to_string())?;
        let mut values = vec![0f32; n * per];
        for (t, texel) in p.map.texels.iter().enumerate() {
            let o = texel.index as usize * per;
            fill(p.first + t, &mut values[o..o + per]);
        }
        texture::gutter::dilate(
            self.width,
            self.height,
            &p.map.mask,
            &mut values,
            per,
            gutter,
        )
        .map_err(|e| e.to_string())?;
        Ok((0..per)
            .map(|e| (0..n).map(|t| values[t * per + e]).collect())
            .collect())
    }
}
