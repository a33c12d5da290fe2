//! The packet traversal's node layout: obvhs's CWBVH topology (same node indices, same leaf
//! primitive ranges) with our own 8-bit child boxes, 128 bytes a node.
//!
//! Why not obvhs's nodes: its child boxes are quantised in f32 without a check that decoding
//! gives a box that still holds the child, and decoding them for every ray (obvhs's node test)
//! costs more than the slab test itself. Here each child's box starts as the exact union of the
//! padded triangle boxes below it, is quantised against the node's box with a power-of-two step
//! per axis, and every quantised plane is decoded at build time exactly as the traversal decodes
//! it (`q * e + p`, the product exact, one rounding) and moved outwards until the decoded box
//! holds the child's box. The traversal decodes a node's planes once per packet, not per ray
//! ([`super::slab`]), which makes the compact layout nearly free; it beat f32 planes (256-byte
//! nodes) at 832k triangles, where the traversal mostly waits on memory.

use ::obvhs::aabb::Aabb;
use ::obvhs::cwbvh::CwBvh;

/// `kind` of an inner child.
pub(super) const INNER: u8 = 0x10;

/// One node. Child `c`'s box on axis `a` runs from `decode(q[2a][c])` to `decode(q[2a+1][c])`,
/// `decode(q) = q * e[a] + p[a]` in f32; it holds every triangle below the child (empty slots:
/// `kind` 0, planes 0, never read).
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(64))]
pub(super) struct WideNode {
    /// The node's box's low corner (decodes `q = 0`).
    pub p: [f32; 3],
    /// Per-axis step, a power of two (so `q * e` is exact).
    pub e: [f32; 3],
    /// Low (`2a`) and high (`2a + 1`) planes of axis `a`, per child.
    pub q: [[u8; 8]; 6],
    /// Inner child: its node index. Leaf child: its first primitive (BVH order, `tris[k]`).
    pub child: [u32; 8],
    /// 0: empty; 1..=3: a leaf of that many primitives; [`INNER`]: an inner node.
    pub kind: [u8; 8],
}

impl WideNode {
    const EMPTY: WideNode = WideNode {
        p: [0.0; 3],
        e: [1.0; 3],
        q: [[0; 8]; 6],
        child: [0; 8],
        kind: [0; 8],
    };

    /// Plane `q` of axis `a`, as the traversal computes it.
    #[inline(always)]
    pub fn decode(&self, a: usize, q: u8) -> f32 {
        f32::from(q) * self.e[a] + self.p[a]
    }
}

/// The CWBVH's nodes in our layout, index for index.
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

/// Fills node `i` and everything below it (depth < 32, checked at build); returns its exact box.
fn fill(bvh: &CwBvh, boxes: &[Aabb], out: &mut [WideNode], i: usize) -> Aabb {
    let node = &bvh.nodes[i];
    let mut wide = WideNode::EMPTY;
    let mut child_boxes = [None; 8];
    let mut total = Aabb::empty();
    for (c, slot) in child_boxes.iter_mut().enumerate() {
        let meta = node.child_meta[c];
        if meta == 0 {
            continue;
        }
        let b = if meta & 0b1_1000 == 0b1_1000 {
            let j = node.child_node_index(c);
            wide.child[c] = j;
            wide.kind[c] = INNER;
            fill(bvh, boxes, out, j as usize)
        } else {
            let (start, count) = node.child_primitives(c);
            wide.child[c] = start;
            wide.kind[c] = count as u8;
            (start..start + count).fold(Aabb::empty(), |b, k| {
                b.union(&boxes[bvh.primitive_indices[k as usize] as usize])
            })
        };
        total = total.union(&b);
        *slot = Some(b);
    }
    for a in 0..3 {
        quantise_axis(&mut wide, a, (total.min[a], total.max[a]), &child_boxes);
    }
    out[i] = wide;
    total
}

/// Sets `p[a]`, `e[a]` and the children's planes on axis `a` so that each decoded interval holds
/// the child's `[lo, hi]` (`node`: the union of the children's).
fn quantise_axis(w: &mut WideNode, a: usize, node: (f32, f32), children: &[Option<Aabb>; 8]) {
    let (lo, hi) = node;
    w.p[a] = lo;
    // The smallest power of two with 255 steps reaching `hi` once decoded (a normal f32).
    let step = (f64::from(hi) - f64::from(lo)) / 255.0;
    let mut e = 2f64.powi(step.max(1e-300).log2().ceil() as i32) as f32;
    e = e.max(f32::MIN_POSITIVE);
    for _ in 0..300 {
        w.e[a] = e;
        if w.decode(a, 255) >= hi || !e.is_finite() {
            break;
        }
        e *= 2.0;
    }
    let (p, e) = (f64::from(w.p[a]), f64::from(w.e[a]));
    for (c, b) in children.iter().enumerate() {
        let Some(b) = b else { continue };
        let (clo, chi) = (b.min[a], b.max[a]);
        let mut ql = ((f64::from(clo) - p) / e).floor().clamp(0.0, 255.0) as u8;
        while ql > 0 && w.decode(a, ql) > clo {
            ql -= 1;
        }
        let mut qh = ((f64::from(chi) - p) / e).ceil().clamp(0.0, 255.0) as u8;
        while qh < 255 && w.decode(a, qh) < chi {
            qh += 1;
        }
        w.q[2 * a][c] = ql;
        w.q[2 * a + 1][c] = qh;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::obvhs::cwbvh::builder::build_cwbvh;
    use ::obvhs::BvhBuildParams;
    use glam::Vec3A;
    use std::time::Duration;

    #[test]
    fn decoded_boxes_hold_their_primitives_and_are_tight() {
        // Random small boxes: every decoded child box holds the boxes of all primitives below
        // it, is at most two steps wider per side than their union, and every primitive is in
        // exactly one leaf.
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
        let decoded = |w: &WideNode, c: usize| -> [(f32, f32); 3] {
            [0, 1, 2].map(|a| (w.decode(a, w.q[2 * a][c]), w.decode(a, w.q[2 * a + 1][c])))
        };
        for (n, w) in bvh.nodes.iter().zip(&wide.nodes) {
            for c in 0..8 {
                if w.kind[c] == 0 {
                    assert_eq!(n.child_meta[c], 0);
                    continue;
                }
                let d = decoded(w, c);
                let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                if w.kind[c] & INNER == 0 {
                    for k in w.child[c]..w.child[c] + u32::from(w.kind[c]) {
                        seen[k as usize] += 1;
                        let b = &boxes[bvh.primitive_indices[k as usize] as usize];
                        for a in 0..3 {
                            lo[a] = lo[a].min(b.min[a]);
                            hi[a] = hi[a].max(b.max[a]);
                        }
                    }
                } else {
                    let b = exact(&wide, &bvh, &boxes, w.child[c] as usize);
                    for a in 0..3 {
                        (lo[a], hi[a]) = (b.min[a], b.max[a]);
                    }
                }
                for a in 0..3 {
                    assert!(d[a].0 <= lo[a] && d[a].1 >= hi[a], "slot {c} axis {a}");
                    let slack = 2.0 * w.e[a] + 1e-6 * hi[a].abs();
                    assert!(d[a].0 >= lo[a] - slack && d[a].1 <= hi[a] + slack);
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    /// The union of the primitive boxes below node `i`.
    fn exact(wide: &WideBvh, bvh: &CwBvh, boxes: &[Aabb], i: usize) -> Aabb {
        let w = &wide.nodes[i];
        (0..8).fold(Aabb::empty(), |b, c| match w.kind[c] {
            0 => b,
            k if k & INNER != 0 => b.union(&exact(wide, bvh, boxes, w.child[c] as usize)),
            k => (w.child[c]..w.child[c] + u32::from(k)).fold(b, |b, p| {
                b.union(&boxes[bvh.primitive_indices[p as usize] as usize])
            }),
        })
    }
}
