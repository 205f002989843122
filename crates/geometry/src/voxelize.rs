//! Mesh to narrow-band signed distance field on a grid, by axis-aligned ray crossings.
//!
//! For each axis, every lattice column in the mesh's box is intersected with the triangles
//! (a 2-D point-in-triangle test per column with the top-left rule, so a column through a
//! shared edge or vertex is counted exactly once). The sorted crossings give the winding
//! number (inside or outside) and the distance to the surface along that axis at each sample.
//! The three axes vote on inside; each keeps its own distance channel.

use crate::grid::{BAND, Field, Grid, NO_NORMAL, Sample};
use crate::mesh::Mesh;

pub(crate) fn mesh_field(grid: &Grid, mesh: &Mesh) -> Field {
    if mesh.is_empty() {
        return Field::empty();
    }
    let q: Vec<[f64; 3]> =
        mesh.vertices.iter().map(|v| ((*v - grid.origin) / grid.spacing).to_array()).collect();
    let b = mesh.aabb();
    let (qmin, qmax) = ((b.min - grid.origin) / grid.spacing, (b.max - grid.origin) / grid.spacing);
    let n = grid.resolution as f64;
    let band = f64::from(BAND);
    let lo = [0, 1, 2].map(|a| (qmin[a] - band).floor().clamp(0.0, n) as usize);
    let hi = [0, 1, 2].map(|a| ((qmax[a] + band).ceil() + 1.0).clamp(0.0, n) as usize);
    if (0..3).any(|a| lo[a] >= hi[a]) {
        return Field::empty();
    }
    let dims = [0, 1, 2].map(|a| hi[a] - lo[a]);
    let len = dims[0] * dims[1] * dims[2];
    let mut samples = vec![Sample { d: [BAND; 3], id: [NO_NORMAL; 3] }; len];
    let mut votes = vec![0u8; len];
    let strides = [1, dims[0], dims[0] * dims[1]];

    let mut crossings: Vec<Crossing> = Vec::new();
    for a in 0..3 {
        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
        crossings.clear();
        for (k, t) in mesh.triangles.iter().enumerate() {
            collect_crossings(
                t.map(|i| q[i as usize]),
                k as u32,
                a,
                u,
                v,
                lo,
                hi,
                dims,
                &mut crossings,
            );
        }
        crossings.sort_unstable_by(|x, y| x.column.cmp(&y.column).then(x.t.total_cmp(&y.t)));
        let mut start = 0;
        while start < crossings.len() {
            let column = crossings[start].column as usize;
            let mut end = start;
            while end < crossings.len() && crossings[end].column as usize == column {
                end += 1;
            }
            let (cu, cv) = (column % dims[u], column / dims[u]);
            let base = cu * strides[u] + cv * strides[v];
            sweep_column(
                &crossings[start..end],
                a,
                lo[a],
                dims[a],
                base,
                strides[a],
                &mut samples,
                &mut votes,
            );
            start = end;
        }
    }
    for (s, &vote) in samples.iter_mut().zip(&votes) {
        if vote >= 2 {
            s.d = s.d.map(|v| -v);
        }
    }
    let normals = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.triangle(t);
            let n = (b - a).cross(c - a).normalize_or_zero();
            [n.x as f32, n.y as f32, n.z as f32]
        })
        .collect();
    Field { lo, dims, values: samples, normals }
}

/// Where a ray along one axis crosses the surface: the column, the position along the ray
/// (cells), +1 entering or -1 leaving, and the triangle crossed.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    column: u32,
    t: f64,
    delta: i8,
    triangle: u32,
}

/// Orientation of `p` against the edge `a -> b`, computed the same way whichever of the two
/// triangles sharing the edge asks, so that neighbours agree exactly on which side `p` is.
fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let orient =
        |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    if (a[0], a[1]) <= (b[0], b[1]) { orient(a, b) } else { -orient(b, a) }
}

/// Whether a point exactly on edge `a -> b` of a counter-clockwise triangle belongs to it.
fn top_left(a: [f64; 2], b: [f64; 2]) -> bool {
    let (du, dv) = (b[0] - a[0], b[1] - a[1]);
    dv < 0.0 || (dv == 0.0 && du < 0.0)
}

#[allow(clippy::too_many_arguments)]
fn collect_crossings(
    tri: [[f64; 3]; 3],
    triangle: u32,
    a: usize,
    u: usize,
    v: usize,
    lo: [usize; 3],
    hi: [usize; 3],
    dims: [usize; 3],
    out: &mut Vec<Crossing>,
) {
    let mut p = tri.map(|c| [c[u], c[v]]);
    let mut h = tri.map(|c| c[a]);
    let area =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    // The projected area has the sign of the normal's component along the ray; a face
    // that looks back along the ray is where the ray enters the solid.
    let delta = if area > 0.0 {
        -1
    } else {
        p.swap(1, 2);
        h.swap(1, 2);
        1
    };
    let min_u = p.iter().map(|c| c[0]).fold(f64::INFINITY, f64::min).ceil().max(lo[u] as f64);
    let max_u =
        p.iter().map(|c| c[0]).fold(f64::NEG_INFINITY, f64::max).floor().min((hi[u] - 1) as f64);
    let min_v = p.iter().map(|c| c[1]).fold(f64::INFINITY, f64::min).ceil().max(lo[v] as f64);
    let max_v =
        p.iter().map(|c| c[1]).fold(f64::NEG_INFINITY, f64::max).floor().min((hi[v] - 1) as f64);
    if min_u > max_u || min_v > max_v {
        return;
    }
    let edges = [(p[1], p[2]), (p[2], p[0]), (p[0], p[1])];
    let owns = edges.map(|(a, b)| top_left(a, b));
    for cv in min_v as usize..=max_v as usize {
        for cu in min_u as usize..=max_u as usize {
            let pt = [cu as f64, cv as f64];
            let w = edges.map(|(a, b)| edge(a, b, pt));
            if !(0..3).all(|k| w[k] > 0.0 || (w[k] == 0.0 && owns[k])) {
                continue;
            }
            // w[k] is the barycentric weight of vertex k (opposite edge k).
            let sum = w[0] + w[1] + w[2];
            let t = (w[0] * h[0] + w[1] * h[1] + w[2] * h[2]) / sum;
            let column = (cu - lo[u]) + dims[u] * (cv - lo[v]);
            out.push(Crossing { column: column as u32, t, delta, triangle });
        }
    }
}

/// Walk one column's samples with its sorted crossings: winding number and axis distance.
#[allow(clippy::too_many_arguments)]
fn sweep_column(
    crossings: &[Crossing],
    axis: usize,
    lo: usize,
    len: usize,
    base: usize,
    stride: usize,
    samples: &mut [Sample],
    votes: &mut [u8],
) {
    let mut winding: i32 = 0;
    let mut next = 0;
    for s in 0..len {
        let pos = (lo + s) as f64;
        while next < crossings.len() && crossings[next].t <= pos {
            winding += i32::from(crossings[next].delta);
            next += 1;
        }
        let behind = if next > 0 { Some(&crossings[next - 1]) } else { None };
        let ahead = crossings.get(next);
        let nearest = match (behind, ahead) {
            (Some(b), Some(a)) => {
                Some(if pos - b.t <= a.t - pos { (pos - b.t, b) } else { (a.t - pos, a) })
            }
            (Some(b), None) => Some((pos - b.t, b)),
            (None, Some(a)) => Some((a.t - pos, a)),
            (None, None) => None,
        };
        let i = base + s * stride;
        if let Some((d, c)) = nearest
            && d < f64::from(BAND)
        {
            // Never exactly zero, so the sign alone says which side a sample is on.
            samples[i].d[axis] = d.max(1e-3) as f32;
            samples[i].id[axis] = c.triangle;
        }
        votes[i] += u8::from(winding != 0);
    }
}
