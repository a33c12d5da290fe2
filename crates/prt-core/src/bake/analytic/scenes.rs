//! Analytic test scenes: meshes generated in code whose transfer has a closed form (a convex
//! sphere, an open sphere, a well, boxes), for the tests and examples of the workspace. Not to be
//! confused with the USD scenes the CLI reads (`prt_io::usd_read::Scene`).
//!
//! Each returns a validated [`BakeMesh`]; the closed-form answers are given with each scene.

use crate::bake::points::mesh::{Albedo, BakeMesh, BakePoints, Normals};
use glam::DVec3;
use std::f64::consts::PI;

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// UV sphere positions and triangles: `segments` around, `rings` from pole to pole, a single
/// vertex at each pole. Triangles face outward (`(b-a)×(c-a)` along the outward normal) unless
/// `inward`. Vertex 0 is the north pole (+z), the last the south pole.
pub fn uv_sphere_parts(
    radius: f64,
    segments: usize,
    rings: usize,
    inward: bool,
) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut pos = vec![[0.0, 0.0, radius as f32]];
    for r in 1..rings {
        let th = PI * r as f64 / rings as f64;
        for s in 0..segments {
            let ph = 2.0 * PI * s as f64 / segments as f64;
            pos.push(f32x3([
                radius * th.sin() * ph.cos(),
                radius * th.sin() * ph.sin(),
                radius * th.cos(),
            ]));
        }
    }
    pos.push([0.0, 0.0, -radius as f32]);
    let south = (pos.len() - 1) as u32;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut idx = Vec::new();
    let mut tri = |a: u32, b: u32, c: u32| idx.push(if inward { [a, c, b] } else { [a, b, c] });
    for s in 0..segments {
        tri(0, ring(1, s), ring(1, s + 1));
        for r in 1..rings - 1 {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1),
            );
            tri(a, b, c);
            tri(a, c, d);
        }
        tri(south, ring(rings - 1, s + 1), ring(rings - 1, s));
    }
    (pos, idx)
}

/// A convex UV sphere (outward, area-weighted normals) of constant grey albedo `rho`.
/// Under uniform light its exit radiance is `rho` everywhere; no point sees other geometry.
pub fn convex_sphere(segments: usize, rings: usize, rho: f64) -> BakeMesh {
    let (p, i) = uv_sphere_parts(1.0, segments, rings, false);
    BakeMesh::from_parts(p, i, Normals::Computed, Albedo::grey(rho))
        .expect("generated mesh is valid")
}

/// The inside of a unit sphere with a polar opening: the triangles of the first `open_rings`
/// rings around the north pole are removed, and normals point inward (exact, `-p/|p|`). Returns
/// the mesh and the area fraction `f = (1 - cos θ₀)/2` of the spherical cap the opening cuts
/// (`θ₀ = π open_rings / rings`). Under a uniform sky of radiance 1 every wall point has
/// radiance `ρ f / (1 - ρ (1 - f))` (form factors inside a sphere are `A_j / 4πR²`).
pub fn open_sphere(segments: usize, rings: usize, open_rings: usize, rho: f64) -> (BakeMesh, f64) {
    let (pos, idx) = uv_sphere_parts(1.0, segments, rings, true);
    // Keep triangles whose vertices all lie on rings >= open_rings (the north pole is ring 0),
    // then drop the vertices no kept triangle uses.
    let ring_of = |v: u32| match v as usize {
        0 => 0,
        v if v == pos.len() - 1 => rings,
        v => (v - 1) / segments + 1,
    };
    let idx: Vec<[u32; 3]> = idx
        .into_iter()
        .filter(|t| t.iter().all(|&v| ring_of(v) >= open_rings))
        .collect();
    let mut remap = vec![u32::MAX; pos.len()];
    let mut kept = Vec::new();
    for t in &idx {
        for &v in t {
            if remap[v as usize] == u32::MAX {
                remap[v as usize] = kept.len() as u32;
                kept.push(pos[v as usize]);
            }
        }
    }
    let idx: Vec<[u32; 3]> = idx.iter().map(|t| t.map(|v| remap[v as usize])).collect();
    let pos = kept;
    let normals = pos
        .iter()
        .map(|p| {
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            [-p[0] / l, -p[1] / l, -p[2] / l]
        })
        .collect();
    let th0 = PI * open_rings as f64 / rings as f64;
    let f = (1.0 - th0.cos()) / 2.0;
    (
        BakeMesh::from_parts(pos, idx, Normals::PerVertex(normals), Albedo::grey(rho))
            .expect("valid"),
        f,
    )
}

/// A cylindrical well of radius `r` and depth `h` (z from 0 up to `h`), `segments` around: a
/// bottom disk (a fan around vertex 0 at the origin, normal +z) and the inner wall (normals
/// pointing to the axis, `rows` rows of quads), with separate vertices for the two so that normals stay exact. Seen
/// from vertex 0 the sky is the top opening, a cone of half-angle `α = atan(r/h)` (for the
/// inscribed polygon, see [`polygon_form_factor`]); the cosine-weighted visible fraction is
/// `sin²α`. Albedo `rho`.
pub fn well(r: f64, h: f64, segments: usize, rows: usize, rho: f64) -> BakeMesh {
    let mut pos = vec![[0.0f32; 3]];
    let mut nrm = vec![[0.0f32, 0.0, 1.0]];
    let mut idx = Vec::new();
    let ang = |s: usize| 2.0 * PI * s as f64 / segments as f64;
    for s in 0..segments {
        pos.push(f32x3([r * ang(s).cos(), r * ang(s).sin(), 0.0]));
        nrm.push([0.0, 0.0, 1.0]);
    }
    for s in 0..segments {
        idx.push([0, 1 + s as u32, 1 + ((s + 1) % segments) as u32]);
    }
    // Wall: rings at z = 0 and z = h (several rows keep the triangles well shaped).
    let rows = rows.max(1);
    let base = pos.len() as u32;
    for k in 0..=rows {
        let z = h * k as f64 / rows as f64;
        for s in 0..segments {
            let (c, sn) = (ang(s).cos(), ang(s).sin());
            pos.push(f32x3([r * c, r * sn, z]));
            nrm.push(f32x3([-c, -sn, 0.0]));
        }
    }
    let at = |k: usize, s: usize| base + (k * segments + s % segments) as u32;
    for k in 0..rows {
        for s in 0..segments {
            // Wound to face the axis, consistent with the normals.
            idx.push([at(k, s), at(k + 1, s + 1), at(k, s + 1)]);
            idx.push([at(k, s), at(k + 1, s), at(k + 1, s + 1)]);
        }
    }
    BakeMesh::from_parts(pos, idx, Normals::PerVertex(nrm), Albedo::grey(rho)).expect("valid")
}

/// Exact escape fraction of every point of [`open_sphere`]: the form factor to the
/// rim polygon (Lambert), or `(1 + n_z)/2` on the rim itself (everything above the rim plane).
/// Returns the escape fractions and each point's vertex area (a third of its triangles').
pub fn open_sphere_escape(mesh: &BakeMesh, pts: &BakePoints) -> (Vec<f64>, Vec<f64>) {
    let pos = mesh.positions();
    let rim_z = pos.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
    let mut rim: Vec<[f64; 3]> = pos
        .iter()
        .filter(|p| p[2] == rim_z)
        .map(|p| p.map(|x| x as f64))
        .collect();
    rim.sort_by(|a, b| a[1].atan2(a[0]).partial_cmp(&b[1].atan2(b[0])).unwrap());
    // Vertex areas: a third of the adjacent triangle areas (the hit distribution over points).
    let mut area = vec![0.0; pos.len()];
    for t in mesh.indices() {
        let [a, b, c] = t.map(|i| DVec3::from_array(pos[i as usize].map(|x| x as f64)));
        let ar = (b - a).cross(c - a).length() / 2.0;
        for &i in t {
            area[i as usize] += ar / 3.0;
        }
    }
    let mut f = Vec::new();
    let mut w = Vec::new();
    for p in 0..pts.len() {
        let v = pts.vertex[p] as usize;
        let n = pts.normal[p]
            .expect("open_sphere has vertex normals")
            .to_array();
        let x = pos[v].map(|x| x as f64);
        f.push(if pos[v][2] == rim_z {
            (1.0 + n[2]) / 2.0
        } else {
            polygon_form_factor(x, n, &rim).abs()
        });
        w.push(area[v]);
    }
    (f, w)
}

/// Cosine-weighted fraction of the hemisphere of `n` at `p` covered by the planar polygon
/// `verts` (Lambert's formula for the point-to-polygon form factor:
/// `F = (1/2π) Σ_i angle(a_i, a_{i+1}) n·(a_i × a_{i+1})/|a_i × a_{i+1}|`, with `a_i` the unit
/// directions to the vertices, polygon wound counter-clockwise as seen from `p`).
pub fn polygon_form_factor(p: [f64; 3], n: [f64; 3], verts: &[[f64; 3]]) -> f64 {
    let unit = |v: [f64; 3]| {
        let d = [v[0] - p[0], v[1] - p[1], v[2] - p[2]];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|x| x / l)
    };
    let mut f = 0.0;
    for i in 0..verts.len() {
        let a = unit(verts[i]);
        let b = unit(verts[(i + 1) % verts.len()]);
        let c = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        let cl = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let ang = cl.atan2(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
        f += ang * (n[0] * c[0] + n[1] * c[1] + n[2] * c[2]) / cl;
    }
    f / (2.0 * PI)
}

/// An open box (a cup): the bottom and four walls of the cube `[0, 1]³`, no top, each face a
/// `k × k` grid with its own vertices, all facing inward. Every point sees both sky and walls.
/// White furnace: with albedo 1 under uniform light 1 the exit radiance is 1 everywhere.
/// A per-face albedo may be given per box face (5 values, bottom first).
pub fn open_box(k: usize, albedo: Albedo) -> BakeMesh {
    box_interior(k, albedo, false)
}

/// The inside of the cube `[0, 1]³` as [`open_box`], with the top face too when `closed`. A
/// closed box lets no light in: its exit radiance is 0 whatever the albedo (and at albedo 1 the
/// bounce operator is singular, `q = 1`).
pub fn box_interior(k: usize, albedo: Albedo, closed: bool) -> BakeMesh {
    let mut pos = Vec::new();
    let mut idx = Vec::new();
    // (origin, du, dv) with du × dv pointing into the box.
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([0., 0., 0.], [1., 0., 0.], [0., 1., 0.]), // bottom, +z
        ([0., 0., 0.], [0., 0., 1.], [1., 0., 0.]), // y = 0, +y
        ([0., 1., 0.], [1., 0., 0.], [0., 0., 1.]), // y = 1, -y
        ([0., 0., 0.], [0., 1., 0.], [0., 0., 1.]), // x = 0, +x
        ([1., 0., 0.], [0., 0., 1.], [0., 1., 0.]), // x = 1, -x
        ([0., 0., 1.], [0., 1., 0.], [1., 0., 0.]), // top, -z
    ];
    let nf = if closed { 6 } else { 5 };
    for &(o, du, dv) in &faces[..nf] {
        let b = pos.len() as u32;
        for j in 0..=k {
            for i in 0..=k {
                let (s, t) = (i as f64 / k as f64, j as f64 / k as f64);
                pos.push(f32x3([0, 1, 2].map(|a| o[a] + s * du[a] + t * dv[a])));
            }
        }
        let at = |i: usize, j: usize| b + (j * (k + 1) + i) as u32;
        for j in 0..k {
            for i in 0..k {
                idx.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                idx.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }
    let albedo = match albedo {
        Albedo::PerFace(v) if v.len() == nf => Albedo::PerFace(
            v.iter()
                .flat_map(|a| std::iter::repeat_n(*a, 2 * k * k))
                .collect(),
        ),
        a => a,
    };
    BakeMesh::from_parts(pos, idx, Normals::Computed, albedo).expect("valid")
}
