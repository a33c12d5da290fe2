//! The bounce operator: the hits of the direct pass's rays, located on the gather mesh, as the
//! rows `H` of the interreflection system, and their Morton-ordered block form for the solve.

pub(crate) mod block_product;
#[cfg(test)]
pub(crate) mod hit_matrix;
pub(crate) mod hits;
