//! The CSG voxel grid: the paper's empty_grid, add_mesh, sub_mesh, cut_grid and grid_to_mesh.
//!
//! A [`Grid`] is a cubic lattice of samples that a tool fits in (256^3 by default). Instead of
//! a boolean per sample it stores, for each of the three axes, the signed distance along that
//! axis to the nearest surface crossing, in cell units, clamped to a narrow band (`BAND`
//! cells) and positive outside; occupancy is the sign, shared by the three channels. Unions
//! are a per-channel minimum and subtraction `max(a, -b)`. Because the lattice edges along
//! an axis read that axis's channel, every edge crossing the surface extractor interpolates
//! is the exact ray crossing, so thin walls and sharp edges keep their volume.
//!
//! A mesh enters the grid by [`Grid::mesh_field`]: rays along each axis through every
//! sample column give the crossings of the surface; the winding number along a ray says
//! inside or outside (correct for concave, nested and overlapping multi-part meshes) and
//! the three axes vote on it.
//!
//! Fields live on the sub-box of the lattice their mesh covers, so cost follows the tool's
//! parts, not the empty space around them.

use glam::DVec3;

use crate::mesh::{Aabb, Mesh};

/// Half-width of the distance band, in cells; beyond it a sample only knows its side.
pub const BAND: f32 = 2.0;
/// Empty cells kept between the fitted bounds and the lattice edge on each side.
const PAD: usize = 2;
/// Fitted lattices are shifted by this fraction of a cell (1/phi^2), so that faces at
/// round coordinates (a part's bounds, an attach face) do not fall exactly on samples,
/// where the side a sample is on would be decided by rounding noise.
const SHIFT: f64 = 0.381_966_011_250_105;

/// A coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X = 0,
    Y = 1,
    Z = 2,
}

/// One lattice sample: per axis, the signed distance to the nearest surface crossing along
/// that axis and the surface element it crossed (an index into [`Field::normals`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Cells, positive outside; all three share the sign.
    pub d: [f32; 3],
    /// [`NO_NORMAL`] where no crossing lies within the band.
    pub id: [u32; 3],
}

/// The id of "no surface element".
pub const NO_NORMAL: u32 = u32::MAX;

/// The value of every sample outside a field's box: far outside along every axis.
pub const OUTSIDE: Sample = Sample { d: [BAND; 3], id: [NO_NORMAL; 3] };

impl Sample {
    pub fn is_inside(&self) -> bool {
        self.d[0] < 0.0
    }
}

/// The solid on a box of lattice samples `lo .. lo + dims`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Field {
    pub lo: [usize; 3],
    pub dims: [usize; 3],
    /// X fastest, then Y, then Z.
    pub values: Vec<Sample>,
    /// Unit normals of the surface elements samples refer to; the surface extractor uses
    /// them to put vertices on sharp edges and corners.
    pub normals: Vec<[f32; 3]>,
}

impl Field {
    pub fn empty() -> Field {
        Field::default()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    fn filled(lo: [usize; 3], dims: [usize; 3], value: Sample) -> Field {
        Field { lo, dims, values: vec![value; dims[0] * dims[1] * dims[2]], normals: Vec::new() }
    }

    fn hi(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.lo[a] + self.dims[a])
    }

    /// The value at a lattice sample; outside the box every sample is far outside.
    pub fn at(&self, p: [usize; 3]) -> Sample {
        let hi = self.hi();
        if (0..3).any(|a| p[a] < self.lo[a] || p[a] >= hi[a]) {
            return OUTSIDE;
        }
        let [x, y, z] = [0, 1, 2].map(|a| p[a] - self.lo[a]);
        self.values[x + self.dims[0] * (y + self.dims[1] * z)]
    }

    /// A copy of this field on a larger box.
    fn widened(&self, lo: [usize; 3], dims: [usize; 3]) -> Field {
        if self.lo == lo && self.dims == dims {
            return self.clone();
        }
        let mut out = Field::filled(lo, dims, OUTSIDE);
        out.normals = self.normals.clone();
        if self.is_empty() {
            return out;
        }
        let off = [0, 1, 2].map(|a| self.lo[a] - lo[a]);
        for z in 0..self.dims[2] {
            for y in 0..self.dims[1] {
                let src = self.dims[0] * (y + self.dims[1] * z);
                let dst = off[0] + dims[0] * (y + off[1] + dims[1] * (z + off[2]));
                out.values[dst..dst + self.dims[0]]
                    .copy_from_slice(&self.values[src..src + self.dims[0]]);
            }
        }
        out
    }

    /// The solid union: the box grows to cover both.
    pub fn union(self, other: Field) -> Field {
        Field::union_all(vec![self, other])
    }

    /// The union of many fields, on one box allocated once (the largest field is reused
    /// when its box already covers the rest).
    pub fn union_all(fields: Vec<Field>) -> Field {
        let mut fields: Vec<Field> = fields.into_iter().filter(|f| !f.is_empty()).collect();
        if fields.is_empty() {
            return Field::empty();
        }
        let lo = [0, 1, 2].map(|a| fields.iter().map(|f| f.lo[a]).min().unwrap_or(0));
        let hi = [0, 1, 2].map(|a| fields.iter().map(|f| f.hi()[a]).max().unwrap_or(0));
        let dims = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let largest = (0..fields.len()).max_by_key(|&i| fields[i].values.len()).unwrap_or(0);
        let first = fields.swap_remove(largest);
        let mut out =
            if first.lo == lo && first.dims == dims { first } else { first.widened(lo, dims) };
        for f in &fields {
            out.combine(f, |a, b| if b < a { (b, true) } else { (a, false) });
        }
        out
    }

    /// The solid difference `self - other`; the box stays this field's.
    pub fn subtract(mut self, other: &Field) -> Field {
        self.combine(other, |a, b| if -b > a { (-b, true) } else { (a, false) });
        self
    }

    /// Per sample and channel, `pick(mine, theirs)` gives the new distance and whether it
    /// came from `other` (whose surface element ids are then carried over). Only the overlap
    /// of the boxes is visited: elsewhere `other` is [`OUTSIDE`], which neither a union nor
    /// a difference lets change a sample.
    fn combine(&mut self, other: &Field, pick: impl Fn(f32, f32) -> (f32, bool)) {
        let offset = self.normals.len() as u32;
        self.normals.extend_from_slice(&other.normals);
        let lo = [0, 1, 2].map(|a| self.lo[a].max(other.lo[a]));
        let hi = [0, 1, 2].map(|a| self.hi()[a].min(other.hi()[a]));
        if (0..3).any(|a| lo[a] >= hi[a]) {
            return;
        }
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                let mine_row = (y - self.lo[1]) * self.dims[0]
                    + (z - self.lo[2]) * self.dims[0] * self.dims[1];
                let theirs_row = (y - other.lo[1]) * other.dims[0]
                    + (z - other.lo[2]) * other.dims[0] * other.dims[1];
                for x in lo[0]..hi[0] {
                    let theirs = other.values[theirs_row + x - other.lo[0]];
                    let mine = &mut self.values[mine_row + x - self.lo[0]];
                    for k in 0..3 {
                        let (d, from_other) = pick(mine.d[k], theirs.d[k]);
                        mine.d[k] = d;
                        if from_other {
                            let id = theirs.id[k];
                            mine.id[k] = if id == NO_NORMAL { NO_NORMAL } else { id + offset };
                        }
                    }
                }
            }
        }
    }

    /// Samples inside the solid.
    pub fn occupied(&self) -> usize {
        self.values.iter().filter(|v| v.is_inside()).count()
    }
}

/// A cubic lattice of `resolution^3` samples and the solid on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// World position of sample (0, 0, 0).
    pub origin: DVec3,
    /// Distance between neighbouring samples, metres.
    pub spacing: f64,
    pub resolution: usize,
    pub field: Field,
}

impl Grid {
    /// The paper's `empty_grid`: an empty cube of `resolution^3` samples that `bounds` fits in,
    /// with a margin of empty cells so the extracted surface is closed.
    pub fn empty(bounds: Aabb, resolution: usize) -> Grid {
        let resolution = resolution.max(2 * PAD + 4);
        let side = bounds.extents().max_element().max(1e-6);
        let spacing = side / (resolution - 1 - 2 * PAD) as f64;
        let centre = if bounds.is_empty() { DVec3::ZERO } else { bounds.center() };
        let origin = centre - DVec3::splat(spacing * ((resolution - 1) as f64 / 2.0 - SHIFT));
        Grid { origin, spacing, resolution, field: Field::empty() }
    }

    /// The paper's fixed grid: 256^3 over [-0.5, 0.5]^3 metres (shifted by a thousandth of a
    /// cell, for the reason given at `SHIFT`).
    pub fn unit_cube() -> Grid {
        let resolution = 256;
        let spacing = 1.0 / (resolution - 1) as f64;
        let origin = DVec3::splat(-0.5 + 1e-3 * spacing);
        Grid { origin, spacing, resolution, field: Field::empty() }
    }

    pub fn bounds(&self) -> Aabb {
        Aabb::new(
            self.origin,
            self.origin + DVec3::splat(self.spacing * (self.resolution - 1) as f64),
        )
    }

    /// World position of a lattice sample.
    pub fn point(&self, p: [usize; 3]) -> DVec3 {
        self.origin + DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * self.spacing
    }

    /// Whether the nearest sample to `p` is inside the solid.
    pub fn is_occupied(&self, p: DVec3) -> bool {
        let q = ((p - self.origin) / self.spacing).round();
        if q.min_element() < 0.0 || q.max_element() > (self.resolution - 1) as f64 {
            return false;
        }
        self.field.at([q.x as usize, q.y as usize, q.z as usize]).is_inside()
    }

    /// The paper's `add_mesh`: union the solid bounded by `mesh` into the grid.
    pub fn add_mesh(&mut self, mesh: &Mesh) {
        let f = self.mesh_field(mesh);
        self.field = std::mem::take(&mut self.field).union(f);
    }

    /// The paper's `sub_mesh`: remove the solid bounded by `mesh` from the grid.
    pub fn sub_mesh(&mut self, mesh: &Mesh) {
        let f = self.mesh_field(mesh);
        self.field = std::mem::take(&mut self.field).subtract(&f);
    }

    /// The paper's `cut_grid`, along any axis: `(below, above)`, split at the plane
    /// `axis = at` (the paper cuts Z at 0). The cut face is exact, not rounded to a cell.
    pub fn cut(&self, axis: Axis, at: f64) -> (Grid, Grid) {
        let a = axis as usize;
        let plane = ((at - self.origin[a]) / self.spacing) as f32;
        let mut below = self.clone();
        let mut above = self.clone();
        let f = &self.field;
        // The cut face's normal joins each half's table of surface elements.
        let id = f.normals.len() as u32;
        let mut n = [0.0f32; 3];
        n[a] = 1.0;
        below.field.normals.push(n);
        above.field.normals.push(n);
        for z in 0..f.dims[2] {
            for y in 0..f.dims[1] {
                for x in 0..f.dims[0] {
                    let i = x + f.dims[0] * (y + f.dims[1] * z);
                    let c = ([x, y, z][a] + f.lo[a]) as f32;
                    below.field.values[i] = intersect_half_space(f.values[i], a, c - plane, id);
                    above.field.values[i] = intersect_half_space(f.values[i], a, plane - c, id);
                }
            }
        }
        (below, above)
    }

    /// The solid bounded by a closed mesh, as a field on the box of samples it covers.
    pub fn mesh_field(&self, mesh: &Mesh) -> Field {
        crate::voxelize::mesh_field(self, mesh)
    }

    /// The paper's `grid_to_mesh`: surface nets, then simplification to at most
    /// `target_faces` triangles (the paper's default is 3000) when given.
    pub fn to_mesh(&self, target_faces: Option<usize>) -> Mesh {
        let mesh = crate::surface::extract(self, &self.field);
        match target_faces {
            Some(target) => crate::surface::simplify(mesh, target),
            None => mesh,
        }
    }
}

/// A sample intersected with the half-space `s < 0`, where `s` is the signed distance along
/// axis `a` to the cutting plane (which the other two axes never cross), surface element `id`.
fn intersect_half_space(mut v: Sample, a: usize, s: f32, id: u32) -> Sample {
    // A sample exactly on the plane counts as outside, on every channel alike.
    let outside = s >= 0.0;
    for k in 0..3 {
        let plane = if k == a {
            if outside { s.max(1e-3) } else { s }
        } else if outside {
            BAND
        } else {
            -BAND
        };
        let plane = plane.clamp(-BAND, BAND);
        if plane > v.d[k] {
            v.d[k] = plane;
            v.id[k] = if k == a && plane.abs() < BAND { id } else { NO_NORMAL };
        }
    }
    v
}

/// Boolean union of closed meshes through a grid of `resolution^3`.
pub fn union(meshes: &[Mesh], resolution: usize, target_faces: Option<usize>) -> Mesh {
    let bounds = meshes.iter().fold(Aabb::EMPTY, |b, m| b.union(&m.aabb()));
    let mut grid = Grid::empty(bounds, resolution);
    meshes.iter().for_each(|m| grid.add_mesh(m));
    grid.to_mesh(target_faces)
}

/// Boolean difference `a - b` of closed meshes through a grid of `resolution^3`.
pub fn subtract(a: &Mesh, b: &Mesh, resolution: usize, target_faces: Option<usize>) -> Mesh {
    let mut grid = Grid::empty(a.aabb(), resolution);
    grid.add_mesh(a);
    grid.sub_mesh(b);
    grid.to_mesh(target_faces)
}

/// Quadric-error simplification of a closed mesh to at most `target_faces` triangles,
/// keeping it closed (the last step of [`Grid::to_mesh`]).
pub fn simplify(mesh: Mesh, target_faces: usize) -> Mesh {
    crate::surface::simplify(mesh, target_faces)
}
