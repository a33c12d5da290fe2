//! The shading network's data, as [`super::shading`] builds it and both writers print it: its
//! prims (`ShadePrim`), their properties (`Prop`, `Val`), the materials and bindings of a layer
//! (`Shading`), and the relationship that binds a prim to its transfer material.

use super::primvars::BINDING_PURPOSE;

/// The relationship that binds a prim to its transfer material (material purpose `prtbake`).
pub(super) fn binding_rel() -> String {
    format!("material:binding:{BINDING_PURPOSE}")
}

/// A property's value.
#[derive(Debug, Clone)]
pub(super) enum Val {
    Token(String),
    String(String),
    Asset(String),
    Int(i32),
    Int2([i32; 2]),
    /// `color3f`.
    Color3([f32; 3]),
    /// A value block (`= None`): hides a weaker layer's value ([`super::supersede`]).
    Block,
}

/// One attribute of a shading prim: a value, a connection, or neither (an output).
#[derive(Debug, Clone)]
pub(super) struct Prop {
    pub(super) name: String,
    pub(super) type_name: String,
    pub(super) uniform: bool,
    pub(super) value: Option<Val>,
    /// Absolute path of the connected output.
    pub(super) connect: Option<String>,
    /// Explicitly no connections (`.connect = None`): hides a weaker layer's
    /// ([`super::supersede`]).
    pub(super) disconnect: bool,
}

/// A `def` prim of the network (`Material` or `Shader`) with its properties and children.
#[derive(Debug, Clone)]
pub(super) struct ShadePrim {
    pub(super) name: String,
    pub(super) type_name: &'static str,
    /// An `over` with `active = false` (an earlier bake's prim this one does not author,
    /// [`super::supersede`]); `type_name` is then not written.
    pub(super) inactive: bool,
    pub(super) props: Vec<Prop>,
    pub(super) children: Vec<ShadePrim>,
}

/// The materials of a layer and the binding of each prim.
#[derive(Debug, Default)]
pub(super) struct Shading {
    /// The children of the `PrtBakeMaterials` scope, in prim order.
    pub(super) materials: Vec<ShadePrim>,
    /// Per prim (index into the prims): the absolute path of its material.
    pub(super) bindings: Vec<Option<String>>,
}

/// A property with a value (or none: an output), neither uniform nor connected.
pub(super) fn prop(name: &str, type_name: &str, value: Option<Val>) -> Prop {
    Prop {
        name: name.to_string(),
        type_name: type_name.to_string(),
        uniform: false,
        value,
        connect: None,
        disconnect: false,
    }
}
