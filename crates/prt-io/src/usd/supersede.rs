//! A rebake's override layer hides what an earlier bake authored: given the earlier opinions of
//! the composed input ([`PriorBake`], read by [`super::prior_bake`]) and the layer this bake
//! writes (its prim tree and shading), every earlier opinion is either *replaced* (the layer
//! authors the same property again, with everything the contract puts on it: value, type,
//! `elementSize`, `interpolation` and every `customData` key the writers ever write, so nothing
//! of the earlier one composes through) or *blocked* by what [`apply`] merges into the layer:
//!
//! - an earlier attribute the layer does not author: a value block (`= None`) where it had a
//!   value, and no connections (`.connect = None`) where it had connections (a Transfer
//!   shader's `inputs:c9.connect` to a texture reader this bake does not write);
//! - an earlier relationship (`material:binding:prtbake` of a prim this bake does not bake per
//!   texel, or does not bake at all): no targets (`rel ... = None`);
//! - an earlier prim of the material scope the layer does not define (a texture reader `Tex5`
//!   when this bake writes `Tex0`..`Tex2`, a material of a prim baked per vertex now, a scope
//!   somewhere else): an `over` with `active = false`, which takes it and everything under it
//!   out of the composed stage.
//!
//! The composed stage then shows this bake's prtbake data and nothing else. Only override
//! layers need it: a self-contained stage (`--flatten`, non-USD input) is written from the
//! geometry alone and carries no prtbake opinion of its input.

use super::layer_model::{primvars, Node, PrimTransfer, Stale};
use super::prior_bake::{PriorBake, PriorProp};
use super::shade_model::{binding_rel, prop, Prop, ShadePrim, Shading, Val};

/// Merges into the layer (`root`, `shading`; `nc` coefficients per element) the blocks of every
/// opinion of `prior` the layer does not author again (module docs).
pub(super) fn apply(
    prior: &PriorBake,
    prims: &[PrimTransfer],
    nc: usize,
    root: &mut Node,
    shading: &mut Shading,
) -> Result<(), String> {
    let scope = scope_path(root, "");
    let mut off: Vec<&str> = Vec::new();
    for pp in &prior.prims {
        let path = pp.path.as_str();
        if off.iter().any(|d| under(path, d)) {
            continue;
        }
        let authored = Layer {
            root,
            shading,
            prims,
            nc,
            scope: scope.as_deref(),
        }
        .authored(path);
        let inactive = pp.shading && authored.is_none();
        let keep = authored.unwrap_or_default();
        let gone: Vec<&PriorProp> = pp
            .props
            .iter()
            .filter(|q| !keep.contains(&q.name))
            .collect();
        if inactive {
            off.push(path);
        } else if gone.is_empty() {
            continue;
        }
        let mut stale = Stale {
            inactive,
            ..Stale::default()
        };
        for q in gone.into_iter().filter(|_| !inactive) {
            if q.relationship {
                stale.rels.push(q.name.clone());
            } else if q.type_name.is_empty() {
                return Err(format!(
                    "{path}.{}: an earlier opinion without a type",
                    q.name
                ));
            } else {
                stale.props.push(Prop {
                    value: q.value.then_some(Val::Block),
                    disconnect: q.connected,
                    ..prop(&q.name, &q.type_name, None)
                });
            }
        }
        match scope
            .as_deref()
            .and_then(|s| path.strip_prefix(s)?.strip_prefix('/'))
        {
            Some(rest) => place_shading(shading, rest, stale),
            None if Some(path) == scope.as_deref() => {}
            None => place_node(root, path, stale),
        }
    }
    Ok(())
}

/// `path` is strictly under the prim path `dir`.
fn under(path: &str, dir: &str) -> bool {
    path.strip_prefix(dir).is_some_and(|r| r.starts_with('/'))
}

/// The path of the layer's material scope (a [`Node::scope`] node), if it has one.
fn scope_path(node: &Node, at: &str) -> Option<String> {
    node.children.iter().find_map(|(name, c)| {
        let p = format!("{at}/{name}");
        if c.scope {
            Some(p)
        } else {
            scope_path(c, &p)
        }
    })
}

/// The layer as written, to ask what it authors.
struct Layer<'a> {
    root: &'a Node,
    shading: &'a Shading,
    prims: &'a [PrimTransfer],
    nc: usize,
    scope: Option<&'a str>,
}

impl Layer<'_> {
    /// The property names the layer authors on the prim at `path`, `None` when it has no prim
    /// there (ancestors written as `over` count as prims with no properties).
    fn authored(&self, path: &str) -> Option<Vec<String>> {
        if Some(path) == self.scope {
            return Some(Vec::new());
        }
        if let Some(rest) = self
            .scope
            .and_then(|s| path.strip_prefix(s)?.strip_prefix('/'))
        {
            let mut names = rest.split('/');
            let first = names.next()?;
            let mut p = self
                .shading
                .materials
                .iter()
                .find(|m| m.name == first && !m.inactive)?;
            for n in names {
                p = p.children.iter().find(|c| c.name == n && !c.inactive)?;
            }
            return Some(p.props.iter().map(|a| a.name.clone()).collect());
        }
        let mut n = self.root;
        for name in path.split('/').filter(|x| !x.is_empty()) {
            n = &n.children.iter().find(|(c, _)| c == name)?.1;
        }
        let Some(i) = n.prim else {
            return Some(Vec::new());
        };
        let mut names: Vec<String> = primvars(&self.prims[i], self.nc)
            .iter()
            .map(|p| p.name.to_string())
            .collect();
        if self.shading.bindings[i].is_some() {
            names.push(binding_rel());
        }
        Some(names)
    }
}

/// Puts `stale` at `rest` (the prim path below the scope) in the shading network: on the
/// prim the layer defines there, or as an inactive `over` child of its parent.
fn place_shading(shading: &mut Shading, rest: &str, stale: Stale) {
    let names: Vec<&str> = rest.split('/').collect();
    let (last, parents) = names.split_last().expect("split yields one name");
    let mut list = &mut shading.materials;
    for n in parents {
        // The parent is defined by the layer: an earlier prim under a prim the layer does not
        // define was skipped with its deactivated ancestor.
        let Some(k) = list.iter().position(|c| c.name == *n && !c.inactive) else {
            return;
        };
        list = &mut list[k].children;
    }
    match list.iter_mut().find(|c| c.name == *last && !c.inactive) {
        Some(p) => p.props.extend(stale.props),
        None => list.push(ShadePrim {
            name: last.to_string(),
            type_name: "Shader",
            inactive: true,
            props: Vec::new(),
            children: Vec::new(),
        }),
    }
}

/// Puts `stale` on the node at `path`, adding `over` nodes down to it.
fn place_node(root: &mut Node, path: &str, stale: Stale) {
    let mut n = root;
    for name in path.split('/').filter(|x| !x.is_empty()) {
        n = n.child(name);
    }
    n.stale.props.extend(stale.props);
    n.stale.rels.extend(stale.rels);
    n.stale.inactive |= stale.inactive;
}
