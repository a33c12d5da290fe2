//! The tree both writers walk: the new bake's prims and shading ([`super::shading`]) with the
//! blocks of an earlier bake's opinions it replaces merged in ([`super::supersede`]).

use super::layer_model::{LayerInfo, Node, PrimTransfer, TransferMeta};
use super::shade_model::Shading;
use super::shading::new_tree;
use super::supersede;

/// The prim tree of the layer (`prim_tree`) with the `PrtBakeMaterials` scope inserted where
/// the contract puts it, and the shading, with the blocks of an earlier bake's opinions the
/// layer replaces merged in ([`super::supersede`]). Errors (naming the prim) on a bad texture
/// binding.
pub(super) fn layer_tree(
    layer: &LayerInfo,
    prims: &[PrimTransfer],
    meta: &TransferMeta,
) -> Result<(Node, Shading), String> {
    let (mut root, mut shading) = new_tree(layer, prims, meta)?;
    if layer.sublayer.is_some() {
        let nc = meta.bands * meta.bands;
        supersede::apply(&layer.replaces, prims, nc, &mut root, &mut shading)?;
    }
    Ok((root, shading))
}
