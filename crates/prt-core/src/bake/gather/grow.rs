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
//! the budget. Distances are first measured with rays cut a little beyond the distance that
//! would split the node asking, and uncut only where that bound cannot decide
//! (`gather/distance.rs`). Each distance is seeded by its probe or point id, so the mesh is the
//! one measuring every distance uncut would give, whatever the thread count and chunking; only
//! the rays, and the parts of rays, not needed for the answer are left out.

use crate::bake::gather::distance::{Bound, Meter, Verdict, Viewpoint, DISTANCE_RAYS};
use crate::bake::gather::mesh::{child_of, children_corners, GatherMesh, Node, NONE};
use crate::bake::{sampling, Bake};
use crate::tracer::Tracer;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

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

impl GrowContext<'_> {
    fn meter(&self) -> Meter<'_> {
        Meter {
            bake: self.bake,
            tracer: self.tracer,
        }
    }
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

/// Distances measured so far (`gather/distance.rs`): per solve point (bake points exact from
/// the pilot, hidden points as needed) and per probe.
struct Distances {
    point: Vec<Bound>,
    probe: Vec<Bound>,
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
        point: point_r.into_iter().map(Bound::exact).collect(),
        probe: vec![Bound::UNMEASURED; probes.len()],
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
                dist.point.resize(solve_points, Bound::UNMEASURED);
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

/// What the distances measured so far at node `o`'s corners and probes say about splitting it
/// (edge `l`): `Split` if one splits it, `Keep` if all keep it, else `Unknown`.
fn known(cx: &GrowContext, o: &Open, l: f64, grown: &Growing, dist: &Distances) -> Verdict {
    let k = cx.bake.settings.refine.edge_ratio;
    let corners = grown.mesh.nodes[o.node as usize].corners;
    let mut all_keep = true;
    let bounds = corners
        .iter()
        .map(|&q| dist.point[q as usize])
        .chain(o.probes.iter().map(|&(i, _)| dist.probe[i]));
    for b in bounds {
        match b.verdict(l, k) {
            Verdict::Split => return Verdict::Split,
            Verdict::Keep => {}
            Verdict::Unknown => all_keep = false,
        }
    }
    if all_keep {
        Verdict::Keep
    } else {
        Verdict::Unknown
    }
}

/// True if what is measured already splits node `o`.
fn known_split(cx: &GrowContext, o: &Open, grown: &Growing, dist: &Distances) -> bool {
    o.depth < cx.bake.settings.refine.max_depth
        && known(cx, o, node_edge(cx.bake, o), grown, dist) == Verdict::Split
}

/// A node's first look ([`decide`]): its answer from what is known and its probes (`None`: its
/// hidden corners tell), the probe distances measured for it, and its longest edge.
struct FirstLook {
    split: Option<bool>,
    measured: Vec<(usize, Bound)>,
    edge: f64,
}

/// Whether each node of `chunk` splits (see [`decide`]), with the distances measured for it
/// recorded in `dist`: first what is known and the nodes' own probes (each probe is in one node),
/// then, for the nodes still undecided, their hidden corners not measured yet, each once (the
/// chunk's nodes share them) with rays cut for the largest node asking, and last, uncut, the
/// corners whose bound leaves a node undecided.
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
    let k = cx.bake.settings.refine.edge_ratio;
    // Hidden corners never measured, with the largest distance that splits a node asking.
    let mut need: Vec<(u32, f64)> = Vec::new();
    for (o, f) in chunk.iter().zip(&first) {
        summary.rays += (f.measured.len() * DISTANCE_RAYS) as u64;
        for &(i, b) in &f.measured {
            dist.probe[i] = b;
        }
        if f.split.is_none() {
            let corners = grown.mesh.nodes[o.node as usize].corners;
            let unmeasured = corners
                .iter()
                .filter(|&&q| !dist.point[q as usize].is_measured());
            need.extend(unmeasured.map(|&q| (q, f.edge / k)));
        }
    }
    need.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)));
    need.dedup_by_key(|e| e.0);
    measure_corners(cx, grown, dist, &need, summary);
    // Corners whose bound leaves a node undecided: uncut.
    let mut exact: Vec<(u32, f64)> = Vec::new();
    for (o, f) in chunk.iter().zip(&first) {
        if f.split.is_some() || known(cx, o, f.edge, grown, dist) != Verdict::Unknown {
            continue;
        }
        let corners = grown.mesh.nodes[o.node as usize].corners;
        let open = corners
            .iter()
            .filter(|&&q| dist.point[q as usize].verdict(f.edge, k) == Verdict::Unknown);
        exact.extend(open.map(|&q| (q, f64::NAN)));
    }
    exact.sort_unstable_by_key(|e| e.0);
    exact.dedup_by_key(|e| e.0);
    measure_corners(cx, grown, dist, &exact, summary);
    chunk
        .iter()
        .zip(first)
        .map(|(o, f)| {
            f.split
                .unwrap_or_else(|| known(cx, o, f.edge, grown, dist) == Verdict::Split)
        })
        .collect()
}

/// Measures the hidden corners `need` (point index, split distance; NaN: uncut) into `dist`.
fn measure_corners(
    cx: &GrowContext,
    grown: &Growing,
    dist: &mut Distances,
    need: &[(u32, f64)],
    summary: &mut GrowStats,
) {
    let np = cx.bake.points.len();
    let meter = cx.meter();
    let r: Vec<Bound> = need
        .par_iter()
        .map(|&(q, split_at)| {
            let h = &grown.mesh.hidden[q as usize - np];
            let at = Viewpoint {
                stream: sampling::Stream::RefinePilot,
                id: q,
                origin: h.origin,
                normal: h.normal,
            };
            if split_at.is_nan() {
                meter.exact(&at)
            } else {
                meter.cut(&at, split_at)
            }
        })
        .collect();
    summary.rays += (need.len() * DISTANCE_RAYS) as u64;
    for (&(q, _), b) in need.iter().zip(r) {
        dist.point[q as usize] = b;
    }
}

/// Whether node `o` splits: its longest edge exceeds `edge_ratio` times a distance seen from a
/// corner or a probe. What is measured already is looked at first, then the probes not settled
/// yet in turn (cut rays, then uncut where the cut ones cannot tell), stopping at the first that
/// splits it; `None` when only its hidden corners can tell.
fn decide(
    cx: &GrowContext,
    o: &Open,
    grown: &Growing,
    dist: &Distances,
    probes: &[(u32, [f64; 3])],
) -> FirstLook {
    let rs = cx.bake.settings.refine;
    let edge = node_edge(cx.bake, o);
    let mut look = FirstLook {
        split: Some(false),
        measured: Vec::new(),
        edge,
    };
    if o.depth >= rs.max_depth {
        return look;
    }
    match known(cx, o, edge, grown, dist) {
        Verdict::Split => {
            look.split = Some(true);
            return look;
        }
        Verdict::Keep => return look,
        Verdict::Unknown => {}
    }
    let k = rs.edge_ratio;
    let meter = cx.meter();
    let open = o
        .probes
        .iter()
        .filter(|&&(i, _)| dist.probe[i].verdict(edge, k) == Verdict::Unknown);
    for &(i, _) in open {
        let (t, b) = probes[i];
        // (An infinite distance, nothing seen, keeps the node a leaf.)
        let mut r = dist.probe[i];
        match cx.bake.surface_point(t as usize, b) {
            Some(h) => {
                let at = Viewpoint {
                    stream: sampling::Stream::RefineProbe,
                    id: i as u32,
                    origin: h.origin,
                    normal: h.normal,
                };
                if !r.is_measured() {
                    r = meter.cut(&at, edge / k);
                    look.measured.push((i, r));
                }
                if r.verdict(edge, k) == Verdict::Unknown {
                    r = meter.exact(&at);
                    look.measured.push((i, r));
                }
            }
            None => {
                r = Bound::exact(f64::INFINITY);
                look.measured.push((i, r));
            }
        }
        if r.verdict(edge, k) == Verdict::Split {
            look.split = Some(true);
            return look;
        }
    }
    let corners = grown.mesh.nodes[o.node as usize].corners;
    if corners
        .iter()
        .any(|&q| dist.point[q as usize].verdict(edge, k) == Verdict::Unknown)
    {
        look.split = None;
    }
    look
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
