//! The bake points: the mesh and the points transfer lives on (`mesh`), what each point traces
//! (`work`), where its rays start (`origins`), and the Morton order the solve walks (`morton`).

pub mod mesh;
pub(crate) mod morton;
pub(crate) mod origins;
pub(crate) mod work;
