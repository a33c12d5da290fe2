//! Growing the gather mesh (`gather/mesh.rs`) over the candidate triangles the refinement's pilot
//! found (`gather/refine.rs`): nodes split level by level while their longest edge `L` exceeds
//! `edge_ratio` times the harmonic-mean distance `R` seen from one of their corners or probes.
//!
//! # Lazy distances
//! A node splits as soon as *one* of its distances is short enough (`L > edge_ratio · R`), so the
//! distances are measured only until the answer is known: first what is measured already (bake
//! corners carry theirs from the pilot), then the node's probes one at a time, stopping at the
//! first that splits it, then its hidden corners (each measured once, for all the nodes that
//! share it). Nodes at the depth limit, and every node once the hidden-point budget is spent,
//! measure nothing; nodes are decided in order, a chunk at a time, so none is measured far past
//! the budget. Each distance is seeded by its probe or point id, so the mesh is the one measuring
//! every distance would give, whatever the thread count and chunking; only the rays not needed
//! for the answer are left out.

use crate::bake::gather::mesh::{child_of, children_corners, GatherMesh, Node, NONE};
use crate::bake::{sampling, Bake};
use crate::tracer::{Hit, Ray, Tracer};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// Rays per harmonic-mean distance measurement (probes and hidden points).
pub const DISTANCE_RAYS: usize = 16;

/// What growing the mesh did.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct GrowStats {
    /// Distance rays traced.
    pub rays: u64,
    /// Deepest level reached.
    pub depth: u32,
    /// True if the hidden-point budget stopped a split.
    pub budget_reached: bool,
    pub refined_triangles: usize,
}

/// A triangle that may need refinement, with the barycentrics of its probes (pilot hits on it).
pub(crate) struct Candidate {
    pub tri: u32,
    pub probes: Vec<[f64; 3]>,
}

/// What growing the mesh works with.
pub(crate) struct GrowContext<'a> {
    pub bake: &'a Bake<'a>,
    pub tracer: &'a dyn Tracer,
    /// Hidden points at most.
    pub budget: usize,
}

/// Harmonic mean of the distances of `hits` (escaping rays count as infinitely far): `∞` when
/// every ray escapes.
pub(crate) fn harmonic_mean(hits: &[Option<Hit>]) -> f64 {
    let inv: f64 = hits
        .iter()
        .flatten()
        .map(|h| 1.0 / (h.t as f64).max(1e-30))
        .sum();
    if inv > 0.0 {
        hits.len() as f64 / inv
    } else {
        f64::INFINITY
    }
}

/// `n` cosine-weighted rays from `origin` around `normal`, scrambled by `seeds`.
pub(crate) fn cosine_rays(
    strategy: sampling::Strategy,
    seeds: [u32; 2],
    origin: Vec3,
    normal: DVec3,
    n: usize,
) -> Vec<Ray> {
    let (t, b) = normal.any_orthonormal_pair();
    (0..n)
        .map(|i| {
            let l = sampling::cosine_hemisphere(strategy.point(i as u32, seeds));
            Ray::new(origin, (t * l.x + b * l.y + normal * l.z).as_vec3())
        })
        .collect()
}

/// The harmonic-mean distance seen from `origin` over `normal` with [`DISTANCE_RAYS`] rays of
/// the stream `stream`, id `id`.
fn distance(
    cx: &GrowContext,
    stream: sampling::Stream,
    id: u32,
    origin: Vec3,
    normal: DVec3,
) -> f64 {
    let s = &cx.bake.settings;
    let seeds = sampling::scramble_seeds(s.seed, id, 0, stream);
    let rays = cosine_rays(s.strategy, seeds, origin, normal, DISTANCE_RAYS);
    let mut hits = vec![None; rays.len()];
    cx.tracer.intersect_batch(&rays, &mut hits);
    harmonic_mean(&hits)
}

/// The longest edge of a triangle.
pub(crate) fn longest(p: [DVec3; 3]) -> f64 {
    (p[1] - p[0])
        .length()
        .max((p[2] - p[1]).length())
        .max((p[0] - p[2]).length())
}

/// A node being refined.
struct Open {
    tri: u32,
    node: u32,
    depth: u32,
    /// Original-triangle barycentrics of its corners.
    bc: [[f64; 3]; 3],
    /// Indices of its probes, with their barycentrics in the node.
    probes: Vec<(usize, [f64; 3])>,
}

/// Nodes decided in parallel at a time.
const DECIDE_CHUNK: usize = 4096;

/// Distances measured so far: per solve point (bake points from the pilot, hidden points as
/// needed) and per probe; NaN where not measured.
struct Distances {
    point: Vec<f64>,
    probe: Vec<f64>,
}

/// The gather mesh over `candidates` (see the module docs), with `point_r` the pilot's distance
/// at every bake point, and what growing it did.
pub(crate) fn grow(
    cx: &GrowContext,
    candidates: &[Candidate],
    point_r: Vec<f64>,
) -> (GatherMesh, GrowStats) {
    let mut summary = GrowStats::default();
    let ntri = cx.bake.mesh.indices().len();
    let probes: Vec<(u32, [f64; 3])> = candidates
        .iter()
        .flat_map(|c| c.probes.iter().map(|b| (c.tri, *b)))
        .collect();
    let mut dist = Distances {
        point: point_r,
        probe: vec![f64::NAN; probes.len()],
    };
    let mut grown = Growing {
        mesh: GatherMesh {
            root: vec![NONE; ntri],
            ..Default::default()
        },
        midpoint: HashMap::new(),
        refined: vec![false; ntri],
    };
    let mut open = grown.roots(cx.bake, candidates);
    while !open.is_empty() {
        let mut next = Vec::new();
        let mut rest = open.into_iter().peekable();
        // In chunks, in order, so that nothing is measured past the budget.
        while rest.peek().is_some() {
            if grown.mesh.hidden.len() + 3 > cx.budget {
                // No node can split: say so if one is known to need it without measuring more.
                summary.budget_reached |= rest.any(|o| known_split(cx, &o, &grown, &dist));
                break;
            }
            let chunk: Vec<Open> = rest.by_ref().take(DECIDE_CHUNK).collect();
            let splits = decide_chunk(cx, &chunk, &grown, &mut dist, &probes, &mut summary);
            for (o, split) in chunk.into_iter().zip(splits) {
                if !split {
                    continue;
                }
                if grown.mesh.hidden.len() + 3 > cx.budget {
                    summary.budget_reached = true;
                    continue;
                }
                summary.depth = summary.depth.max(o.depth + 1);
                next.extend(grown.split(cx.bake, o));
                let solve_points = cx.bake.points.len() + grown.mesh.hidden.len();
                dist.point.resize(solve_points, f64::NAN);
            }
        }
        open = next;
    }
    summary.refined_triangles = grown.refined.iter().filter(|&&r| r).count();
    (grown.mesh, summary)
}

/// The longest edge of node `o` in space.
fn node_edge(bake: &Bake, o: &Open) -> f64 {
    let p = bake.tri_positions(o.tri as usize).map(|p| p.as_dvec3());
    let at = |b: [f64; 3]| p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
    longest(o.bc.map(at))
}

/// True if what is measured already splits node `o`.
fn known_split(cx: &GrowContext, o: &Open, grown: &Growing, dist: &Distances) -> bool {
    let rs = cx.bake.settings.refine;
    if o.depth >= rs.max_depth {
        return false;
    }
    let l = node_edge(cx.bake, o);
    let corners = grown.mesh.nodes[o.node as usize].corners;
    corners
        .iter()
        .map(|&q| dist.point[q as usize])
        .chain(o.probes.iter().map(|&(i, _)| dist.probe[i]))
        .any(|r| l > rs.edge_ratio * r)
}

/// A node's answer from what is known and its probes (`None`: its hidden corners tell), and the
/// probe distances measured for it.
type FirstLook = (Option<bool>, Vec<(usize, f64)>);

/// Whether each node of `chunk` splits (see [`decide`]), with the distances measured for it
/// recorded in `dist`: first what is known and the nodes' own probes (each probe is in one node),
/// then, for the nodes still undecided, their hidden corners not measured yet, each once (the
/// chunk's nodes share them).
fn decide_chunk(
    cx: &GrowContext,
    chunk: &[Open],
    grown: &Growing,
    dist: &mut Distances,
    probes: &[(u32, [f64; 3])],
    summary: &mut GrowStats,
) -> Vec<bool> {
    let first: Vec<FirstLook> = chunk
        .par_iter()
        .map(|o| decide(cx, o, grown, dist, probes))
        .collect();
    let mut need: Vec<u32> = Vec::new();
    for (o, (split, measured)) in chunk.iter().zip(&first) {
        summary.rays += (measured.len() * DISTANCE_RAYS) as u64;
        for &(i, r) in measured {
            dist.probe[i] = r;
        }
        if split.is_none() {
            let corners = grown.mesh.nodes[o.node as usize].corners;
            need.extend(corners.iter().filter(|&&q| dist.point[q as usize].is_nan()));
        }
    }
    need.sort_unstable();
    need.dedup();
    let np = cx.bake.points.len();
    let r: Vec<f64> = need
        .par_iter()
        .map(|&q| {
            let h = &grown.mesh.hidden[q as usize - np];
            distance(cx, sampling::Stream::RefinePilot, q, h.origin, h.normal)
        })
        .collect();
    summary.rays += (need.len() * DISTANCE_RAYS) as u64;
    for (q, r) in need.into_iter().zip(r) {
        dist.point[q as usize] = r;
    }
    chunk
        .iter()
        .zip(first)
        .map(|(o, (split, _))| split.unwrap_or_else(|| known_split(cx, o, grown, dist)))
        .collect()
}

/// Whether node `o` splits: its longest edge exceeds `edge_ratio` times a distance seen from a
/// corner or a probe. What is measured already is looked at first, then the probes not measured
/// yet in turn, stopping at the first that splits it; `None` when only its hidden corners not
/// measured yet can tell. With the probe distances it measured.
fn decide(
    cx: &GrowContext,
    o: &Open,
    grown: &Growing,
    dist: &Distances,
    probes: &[(u32, [f64; 3])],
) -> FirstLook {
    let rs = cx.bake.settings.refine;
    let mut measured = Vec::new();
    if o.depth >= rs.max_depth {
        return (Some(false), measured);
    }
    if known_split(cx, o, grown, dist) {
        return (Some(true), measured);
    }
    // (r may be infinite: nothing seen; l > inf is false and keeps the node a leaf.)
    let l = node_edge(cx.bake, o);
    for &(i, _) in o.probes.iter().filter(|&&(i, _)| dist.probe[i].is_nan()) {
        let (t, b) = probes[i];
        let r = match cx.bake.surface_point(t as usize, b) {
            Some(h) => distance(
                cx,
                sampling::Stream::RefineProbe,
                i as u32,
                h.origin,
                h.normal,
            ),
            None => f64::INFINITY,
        };
        measured.push((i, r));
        if l > rs.edge_ratio * r {
            return (Some(true), measured);
        }
    }
    let corners = grown.mesh.nodes[o.node as usize].corners;
    let unknown = corners.iter().any(|&q| dist.point[q as usize].is_nan());
    (if unknown { None } else { Some(false) }, measured)
}

/// The gather mesh as it grows level by level.
struct Growing {
    mesh: GatherMesh,
    /// The hidden point of every edge midpoint made so far, by triangle and quantised
    /// barycentrics (neighbouring nodes share it).
    midpoint: HashMap<(u32, u32, u32), u32>,
    /// Per triangle: split at least once.
    refined: Vec<bool>,
}

impl Growing {
    /// A root node per candidate triangle, open, with its probes (numbered in candidate order).
    fn roots(&mut self, bake: &Bake, candidates: &[Candidate]) -> Vec<Open> {
        let ident = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut open: Vec<Open> = Vec::new();
        let mut next_probe = 0;
        for c in candidates {
            self.mesh.root[c.tri as usize] = self.mesh.nodes.len() as u32;
            self.mesh.nodes.push(Node {
                corners: bake.points.corner_points[c.tri as usize],
                children: NONE,
            });
            let idx = c
                .probes
                .iter()
                .enumerate()
                .map(|(k, b)| (next_probe + k, *b))
                .collect();
            next_probe += c.probes.len();
            open.push(Open {
                tri: c.tri,
                node: self.mesh.nodes.len() as u32 - 1,
                depth: 0,
                bc: ident,
                probes: idx,
            });
        }
        open
    }

    /// Splits node `o` into four at its edge midpoints (hidden points, made once per edge) and
    /// hands its probes to the children: the children, open.
    fn split(&mut self, bake: &Bake, o: Open) -> Vec<Open> {
        let np = bake.points.len();
        let key_scale = (1u64 << 24) as f64;
        let corners = self.mesh.nodes[o.node as usize].corners;
        let [b0, b1, b2] = o.bc;
        let mid = |a: [f64; 3], b: [f64; 3]| {
            [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ]
        };
        let mb = [mid(b0, b1), mid(b1, b2), mid(b2, b0)];
        let mut m = [0u32; 3];
        for (k, b) in mb.iter().enumerate() {
            let key = (
                o.tri,
                (b[1] * key_scale).round() as u32,
                (b[2] * key_scale).round() as u32,
            );
            let mesh = &mut self.mesh;
            m[k] = *self.midpoint.entry(key).or_insert_with(|| {
                let h = bake
                    .surface_point(o.tri as usize, *b)
                    .expect("candidates are not degenerate");
                mesh.hidden.push(h);
                (np + mesh.hidden.len() - 1) as u32
            });
        }
        self.refined[o.tri as usize] = true;
        let first = self.mesh.nodes.len() as u32;
        self.mesh.nodes[o.node as usize].children = first;
        let cc = children_corners(corners, m);
        let cb = [
            [b0, mb[0], mb[2]],
            [mb[0], b1, mb[1]],
            [mb[2], mb[1], b2],
            [mb[1], mb[2], mb[0]],
        ];
        let mut kids: Vec<Open> = (0..4)
            .map(|k| Open {
                tri: o.tri,
                node: first + k as u32,
                depth: o.depth + 1,
                bc: cb[k],
                probes: Vec::new(),
            })
            .collect();
        for c in cc {
            self.mesh.nodes.push(Node {
                corners: c,
                children: NONE,
            });
        }
        for (i, b) in o.probes {
            let (k, c) = child_of(b);
            kids[k].probes.push((i, c));
        }
        kids
    }
}
