//! The packet traversal's node layout: obvhs's CWBVH with each node's 8 child boxes in f32, the
//! exact union of the padded triangle boxes below each child (not the CWBVH's 8-bit quantised
//! boxes, which are up to one quantisation step larger per side).
//!
//! Why a second copy of the tree: the CWBVH packs a node in 80 bytes, and its node test has to
//! decode the planes (`u8 -> f32`, times the node's extent, plus its origin) for every ray. A
//! packet's rays share their origin, so with f32 planes the box planes relative to the origin
//! are computed once per node for the whole packet, and each ray is left with one multiply per
//! plane ([`super::slab`]). The tighter boxes also cull more. Same topology, same node indices
//! and the same leaf primitive ranges as the CWBVH: 256 bytes per node.

use ::obvhs::aabb::Aabb;
use ::obvhs::cwbvh::CwBvh;

/// `kind` of an inner child: this bit plus its CWBVH slot (its traversal priority is
/// `slot ^ octant`, obvhs's near-to-far order).
pub(super) const INNER: u8 = 0x10;

/// One node: child `c`'s box is `lo[a][c] ..= hi[a][c]` on axis `a`; empty slots have both
/// planes at `+inf`, which every ray misses (see `slab.rs`).
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(64))]
pub(super) struct WideNode {
    pub lo: [[f32; 8]; 3],
    pub hi: [[f32; 8]; 3],
    /// Inner child: its node index. Leaf child: its first primitive (BVH order, `tris[k]`).
    pub child: [u32; 8],
    /// 0: empty; 1..=3: a leaf of that many primitives; [`INNER`] `| slot`: an inner node.
    pub kind: [u8; 8],
}

impl WideNode {
    const EMPTY: WideNode = WideNode {
        lo: [[f32::INFINITY; 8]; 3],
        hi: [[f32::INFINITY; 8]; 3],
        child: [0; 8],
        kind: [0; 8],
    };
}

/// The CWBVH's nodes in f32, index for index.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct WideBvh {
    pub nodes: Vec<WideNode>,
}

impl WideBvh {
    /// From the CWBVH and the padded triangle boxes it was built on (`boxes[i]` for input `i`;
    /// BVH position `k` holds `bvh.primitive_indices[k]`).
    pub fn new(bvh: &CwBvh, boxes: &[Aabb]) -> Self {
        let mut nodes = vec![WideNode::EMPTY; bvh.nodes.len()];
        if !nodes.is_empty() {
            fill(bvh, boxes, &mut nodes, 0);
        }
        WideBvh { nodes }
    }
}

/// Fills node `i` and everything below it (depth < 32, checked at build); returns its box.
fn fill(bvh: &CwBvh, boxes: &[Aabb], out: &mut [WideNode], i: usize) -> Aabb {
    let node = &bvh.nodes[i];
    let mut wide = WideNode::EMPTY;
    let mut total = Aabb::empty();
    for c in 0..8 {
        let meta = node.child_meta[c];
        if meta == 0 {
            continue;
        }
        let b = if meta & 0b1_1000 == 0b1_1000 {
            let j = node.child_node_index(c);
            wide.child[c] = j;
            wide.kind[c] = INNER | (meta & 0b111);
            fill(bvh, boxes, out, j as usize)
        } else {
            let (start, count) = node.child_primitives(c);
            wide.child[c] = start;
            wide.kind[c] = count as u8;
            (start..start + count).fold(Aabb::empty(), |b, k| {
                b.union(&boxes[bvh.primitive_indices[k as usize] as usize])
            })
        };
        for a in 0..3 {
            wide.lo[a][c] = b.min[a];
            wide.hi[a][c] = b.max[a];
        }
        total = total.union(&b);
    }
    out[i] = wide;
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::obvhs::cwbvh::builder::build_cwbvh;
    use ::obvhs::BvhBuildParams;
    use glam::Vec3A;
    use std::time::Duration;

    #[test]
    fn boxes_hold_their_primitives_and_are_within_the_quantised_ones() {
        // Random small boxes: every leaf box is the union of its primitives' boxes, every child
        // box lies inside the CWBVH's quantised box, and every primitive is in exactly one leaf.
        let mut rng = prt_test_support::Rng::new(5);
        let boxes: Vec<Aabb> = (0..5000)
            .map(|_| {
                let c = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * 10.0;
                let h = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * 0.05;
                Aabb::new(c - h, c + h)
            })
            .collect();
        let bvh = build_cwbvh(
            &boxes,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let wide = WideBvh::new(&bvh, &boxes);
        let mut seen = vec![0u32; bvh.primitive_indices.len()];
        for (n, w) in bvh.nodes.iter().zip(&wide.nodes) {
            for c in 0..8 {
                if w.kind[c] == 0 {
                    assert_eq!(n.child_meta[c], 0);
                    continue;
                }
                let q = n.child_aabb(c);
                for a in 0..3 {
                    // Quantised boxes are rounded outwards; one ulp of slack for the decode.
                    let slack = 1e-5 * q.max[a].abs().max(1.0);
                    assert!(w.lo[a][c] >= q.min[a] - slack && w.hi[a][c] <= q.max[a] + slack);
                }
                if w.kind[c] & INNER == 0 {
                    for k in w.child[c]..w.child[c] + u32::from(w.kind[c]) {
                        seen[k as usize] += 1;
                        let b = &boxes[bvh.primitive_indices[k as usize] as usize];
                        for a in 0..3 {
                            assert!(w.lo[a][c] <= b.min[a] && w.hi[a][c] >= b.max[a]);
                        }
                    }
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }
}
