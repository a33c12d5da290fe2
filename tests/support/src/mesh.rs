//! Test and bench geometry: icospheres, planes, a reference closest-hit.

use std::collections::HashMap;

use glam::{DVec3, Vec3};

/// An indexed triangle mesh.
#[derive(Clone, Default)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
}

impl Mesh {
    pub fn tris(&self) -> prt_core::tracer::Triangles<'_> {
        prt_core::tracer::Triangles {
            positions: &self.positions,
            indices: &self.indices,
        }
    }
    pub fn vertex(&self, i: u32) -> Vec3 {
        Vec3::from_array(self.positions[i as usize])
    }
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        self.indices[t].map(|i| self.vertex(i))
    }
    /// Unique undirected edges.
    pub fn edges(&self) -> Vec<[u32; 2]> {
        let mut e: Vec<[u32; 2]> = self
            .indices
            .iter()
            .flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]])
            .map(|[a, b]| [a.min(b), a.max(b)])
            .collect();
        e.sort_unstable();
        e.dedup();
        e
    }
    /// Appends `other`.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.indices
            .extend(other.indices.iter().map(|t| t.map(|i| i + base)));
    }
}

/// Unit icosphere with `subdiv` midpoint subdivisions (20 * 4^subdiv triangles, outward CCW),
/// vertices projected to the sphere in f64, then mapped to `center + radius * v` in f32, with an
/// optional radial displacement `disp(unit) -> scale`.
pub fn icosphere_with(subdiv: u32, center: Vec3, radius: f32, disp: &dyn Fn(DVec3) -> f64) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdiv {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut m = |a: u32, b: u32, v: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push((v[a as usize] + v[b as usize]).normalize());
                v.len() as u32 - 1
            })
        };
        let mut g = Vec::with_capacity(f.len() * 4);
        for &[a, b, c] in &f {
            let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
            g.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = g;
    }
    // Orient every face outward (CCW seen from outside), whatever the table's winding.
    for t in &mut f {
        let [a, b, c] = t.map(|i| v[i as usize]);
        if (b - a).cross(c - a).dot(a + b + c) < 0.0 {
            t.swap(1, 2);
        }
    }
    let c = center.as_dvec3();
    Mesh {
        positions: v
            .iter()
            .map(|&u| (c + radius as f64 * disp(u) * u).as_vec3().to_array())
            .collect(),
        indices: f,
    }
}

pub fn icosphere(subdiv: u32, center: Vec3, radius: f32) -> Mesh {
    icosphere_with(subdiv, center, radius, &|_| 1.0)
}

/// A square grid of `n x n` cells (2 triangles each), side `2 h`, centred at `c`, in the plane
/// spanned by the unit tangents of `normal`; CCW seen from `normal`.
pub fn plane(c: Vec3, normal: Vec3, h: f64, n: u32) -> Mesh {
    let (t, b) = normal.as_dvec3().normalize().any_orthonormal_pair();
    let cc = c.as_dvec3();
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let x = -h + 2.0 * h * i as f64 / n as f64;
            let y = -h + 2.0 * h * j as f64 / n as f64;
            m.positions.push((cc + x * t + y * b).as_vec3().to_array());
        }
    }
    for j in 0..n {
        for i in 0..n {
            let k = j * (n + 1) + i;
            m.indices.push([k, k + 1, k + n + 2]);
            m.indices.push([k, k + n + 2, k + n + 1]);
        }
    }
    m
}

/// Closest hit by f64 Moeller-Trumbore over all triangles: `(tri, t, u, v, margin)` where
/// `margin = min(b0, b1, b2)`, an independent oracle for the f32 watertight kernel.
pub fn closest_hit_f64(
    mesh: &Mesh,
    o: Vec3,
    d: Vec3,
    tmin: f64,
    tmax: f64,
) -> Option<(usize, f64, f64, f64, f64)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<(usize, f64, f64, f64, f64)> = None;
    for (k, tri) in mesh.indices.iter().enumerate() {
        let p = tri.map(|i| Vec3::from_array(mesh.positions[i as usize]).as_dvec3());
        let e1 = p[1] - p[0];
        let e2 = p[2] - p[0];
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 || !det.is_finite() {
            continue;
        }
        let inv = 1.0 / det;
        let s = o - p[0];
        let u = s.dot(pv) * inv;
        let q = s.cross(e1);
        let v = d.dot(q) * inv;
        let t = e2.dot(q) * inv;
        let margin = u.min(v).min(1.0 - u - v);
        if margin >= 0.0 && t >= tmin && t <= tmax && best.is_none_or(|b| t < b.1) {
            best = Some((k, t, u, v, margin));
        }
    }
    best
}
