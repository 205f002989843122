//! The solid assets: the piggy bank (a CSG solid with a coin slot into a hollow), the phone (a lofted
//! rounded slab) and hold_phone's support block.

use std::f64::consts::{FRAC_PI_2, PI};

use geometry::grid::Grid;
use geometry::primitives::revolve;
use geometry::{Aabb, Primitive};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::profile::{loft, rounded_rect};
use super::{Asset, AssetResult, Check, MAX_FACES, Rule};

/// Samples along each axis of the piggy bank's CSG lattice.
pub const PIGGY_RESOLUTION: usize = 192;
/// The piggy bank's face budget after simplification.
const PIGGY_FACES: usize = 4000;
/// The slot's cutter stands this far above the back, so the cut is clean.
const SLOT_OVERSHOOT: f64 = 0.005;

/// lift_piggy's piggy bank: an ellipsoid body cut flat underneath so it stands, a snout at
/// +X, and a coin slot along X cut down through the top of the back into a box-shaped
/// hollow (the coin box), one solid. A key that goes in along the slot and turns a quarter
/// in the hollow hooks under the slot's edges.
///
/// Defaults: body 0.14 x 0.11 m and 0.12 m tall, wider than 0.09 m in every horizontal
/// direction from the base (0.12 x 0.095 m) up to 0.086 m, so the Panda's 0.08 m opening
/// cannot close on it below the upper dome; snout 0.04 m across standing out 0.01 m;
/// slot 0.04 x 0.005 m through a 0.02 m shell; the hollow under it 0.05 x 0.036 m and
/// 0.04 m tall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PiggyBankDims {
    /// Body along X (the snout adds to it).
    pub length: f64,
    /// Body along Y.
    pub width: f64,
    /// Base to the top of the back.
    pub height: f64,
    /// How far below the ellipsoid's centre the flat base is cut.
    pub base_below_centre: f64,
    pub snout_radius: f64,
    /// How far the snout stands out of the body.
    pub snout_length: f64,
    /// Along X.
    pub slot_length: f64,
    /// Along Y.
    pub slot_width: f64,
    /// From the top of the back down to the hollow: the shell the slot goes through.
    pub slot_depth: f64,
    /// The hollow under the slot, along X.
    pub chamber_length: f64,
    /// Along Y.
    pub chamber_width: f64,
    /// From its floor to its ceiling (the slot's bottom).
    pub chamber_height: f64,
}

impl Default for PiggyBankDims {
    fn default() -> Self {
        PiggyBankDims {
            length: 0.14,
            width: 0.11,
            height: 0.12,
            base_below_centre: 0.04,
            snout_radius: 0.02,
            snout_length: 0.01,
            slot_length: 0.04,
            slot_width: 0.005,
            slot_depth: 0.02,
            chamber_length: 0.05,
            chamber_width: 0.036,
            chamber_height: 0.04,
        }
    }
}

/// The thinnest the body's wall around the hollow may be, m.
const CHAMBER_WALL: f64 = 0.005;

impl PiggyBankDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("piggy_bank");
        c.positive("length", self.length)?;
        c.positive("width", self.width)?;
        c.positive("height", self.height)?;
        c.positive("base_below_centre", self.base_below_centre)?;
        c.positive("snout_radius", self.snout_radius)?;
        c.positive("snout_length", self.snout_length)?;
        c.positive("slot_length", self.slot_length)?;
        c.positive("slot_width", self.slot_width)?;
        c.positive("slot_depth", self.slot_depth)?;
        c.positive("chamber_length", self.chamber_length)?;
        c.positive("chamber_width", self.chamber_width)?;
        c.positive("chamber_height", self.chamber_height)?;
        c.less("base_below_centre", self.base_below_centre, self.height / 2.0, "height / 2")?;
        let [a, b, cz] = self.semi_axes();
        c.less(
            "snout_radius",
            self.snout_radius,
            b.min(cz) / 2.0,
            "min(width / 2, height - base_below_centre) / 2",
        )?;
        c.less("snout_radius", self.snout_radius, self.base_below_centre, "base_below_centre")?;
        c.less("snout_length", self.snout_length, self.length / 2.0, "length / 2")?;
        c.less("slot_length", self.slot_length, self.length / 2.0, "length / 2")?;
        c.less("slot_width", self.slot_width, self.width / 2.0, "width / 2")?;
        c.less("slot_depth", self.slot_depth, self.height / 2.0, "height / 2")?;
        // Narrower than three lattice cells, the slot would not survive the CSG.
        let cell = self.lattice_spacing();
        c.greater("slot_width", self.slot_width, 3.0 * cell, "3 cells of the csg lattice")?;
        c.greater("chamber_length", self.chamber_length, self.slot_length, "slot_length")?;
        c.greater("chamber_width", self.chamber_width, self.slot_width, "slot_width")?;
        c.less(
            "chamber_height",
            self.chamber_height,
            self.height - self.slot_depth - 2.0 * CHAMBER_WALL,
            "height - slot_depth - 1 cm",
        )?;
        // The hollow's corners, top and bottom, a wall inside the body: at height z the
        // body's section is an ellipse of semi-axes (a, b) * sqrt(1 - ((z - zc) / c)^2).
        let chamber = self.chamber();
        let (hl, hw) = (chamber.max.x + CHAMBER_WALL, chamber.max.y + CHAMBER_WALL);
        let fits = [chamber.min.z, chamber.max.z].iter().all(|&z| {
            let s2 = 1.0 - ((z - self.base_below_centre) / cz).powi(2);
            s2 > 0.0 && (hl / a).powi(2) + (hw / b).powi(2) < s2
        });
        if !fits {
            return Err(c.fail(
                "chamber_width",
                self.chamber_width,
                Rule::LessThan("the body's section at the hollow's top and bottom less 5 mm walls"),
            ));
        }
        Ok(())
    }

    /// The body ellipsoid's semi-axes.
    fn semi_axes(&self) -> [f64; 3] {
        [self.length / 2.0, self.width / 2.0, self.height - self.base_below_centre]
    }

    fn snout_span(&self) -> (f64, f64) {
        let [a, b, c] = self.semi_axes();
        let reach = (1.0 - (self.snout_radius / b.min(c)).powi(2)).max(0.0).sqrt();
        // Start well inside the body so the union is one piece.
        (0.8 * a * reach, a + self.snout_length)
    }

    /// The coin slot's box in the asset's frame, from the hollow's ceiling to the top of
    /// the back.
    pub fn slot(&self) -> Aabb {
        let (l, w) = (self.slot_length / 2.0, self.slot_width / 2.0);
        Aabb::new(DVec3::new(-l, -w, self.height - self.slot_depth), DVec3::new(l, w, self.height))
    }

    /// The hollow under the slot, in the asset's frame.
    pub fn chamber(&self) -> Aabb {
        let (l, w) = (self.chamber_length / 2.0, self.chamber_width / 2.0);
        let top = self.height - self.slot_depth;
        Aabb::new(DVec3::new(-l, -w, top - self.chamber_height), DVec3::new(l, w, top))
    }

    fn bounds(&self) -> Aabb {
        let [a, b, _] = self.semi_axes();
        let (_, snout_end) = self.snout_span();
        Aabb::new(DVec3::new(-a, -b, 0.0), DVec3::new(snout_end, b, self.height + SLOT_OVERSHOOT))
    }

    fn lattice_spacing(&self) -> f64 {
        // As `Grid::empty` fits its lattice: two cells of padding each side.
        self.bounds().extents().max_element() / (PIGGY_RESOLUTION - 5) as f64
    }

    /// The exact solid's volume, integrated column by column: along each vertical line the
    /// body, the snout, the slot and the hollow are intervals known in closed form, so only
    /// the footprint is sampled (a 0.25 mm midpoint grid).
    pub fn volume(&self) -> f64 {
        let [a, b, c] = self.semi_axes();
        let (zc, rs) = (self.base_below_centre, self.snout_radius);
        let (snout_start, snout_end) = self.snout_span();
        let (slot, chamber) = (self.slot(), self.chamber());
        let h = 0.000_25;
        let (nx, ny) = (((snout_end + a) / h).ceil() as usize, ((2.0 * b) / h).ceil() as usize);
        let mut total = 0.0;
        for i in 0..nx {
            let x = -a + (i as f64 + 0.5) * h;
            for j in 0..ny {
                let y = -b + (j as f64 + 0.5) * h;
                let q = 1.0 - (x / a).powi(2) - (y / b).powi(2);
                let body = (q > 0.0).then(|| {
                    let s = c * q.sqrt();
                    ((zc - s).max(0.0), zc + s)
                });
                let snout = (x > snout_start && x < snout_end && y.abs() < rs).then(|| {
                    let s = (rs * rs - y * y).sqrt();
                    (zc - s, zc + s)
                });
                let in_slot = x.abs() < slot.max.x && y.abs() < slot.max.y;
                let top = if in_slot { slot.min.z } else { f64::INFINITY };
                let in_chamber = x.abs() < chamber.max.x && y.abs() < chamber.max.y;
                let hole = in_chamber.then_some((chamber.min.z, chamber.max.z));
                total += covered([body, snout], top, hole);
            }
        }
        total * h * h
    }

    /// The solid as exact convex pieces, for a collider: the body (as `body`, the revolved
    /// mesh) cut by the planes of the slot and the hollow into ten boxes' worth of it, and
    /// the snout.
    fn hulls(&self, body: &geometry::Mesh, snout: &geometry::Mesh) -> Vec<geometry::Mesh> {
        let (s, k) = (self.slot(), self.chamber());
        let inf = f64::INFINITY;
        let v = DVec3::new;
        let boxes = [
            // Either side of the hollow, across its whole length.
            (v(-inf, -inf, -inf), v(inf, k.min.y, inf)),
            (v(-inf, k.max.y, -inf), v(inf, inf, inf)),
            // Its two ends.
            (v(-inf, k.min.y, -inf), v(k.min.x, k.max.y, inf)),
            (v(k.max.x, k.min.y, -inf), v(inf, k.max.y, inf)),
            // Its floor.
            (v(k.min.x, k.min.y, -inf), v(k.max.x, k.max.y, k.min.z)),
            // Its ceiling, either side of the slot and beyond the slot's two ends.
            (v(k.min.x, k.min.y, k.max.z), v(k.max.x, s.min.y, inf)),
            (v(k.min.x, s.max.y, k.max.z), v(k.max.x, k.max.y, inf)),
            (v(k.min.x, s.min.y, k.max.z), v(s.min.x, s.max.y, inf)),
            (v(s.max.x, s.min.y, k.max.z), v(k.max.x, s.max.y, inf)),
        ];
        let mut hulls: Vec<_> =
            boxes.iter().filter_map(|&(lo, hi)| geometry::clip_convex(body, lo, hi)).collect();
        hulls.extend(geometry::convex_hull(&snout.vertices));
        hulls
    }
}

/// The length of the union of intervals, each clipped to below `top` and with `hole` taken
/// out of it.
fn covered(intervals: [Option<(f64, f64)>; 2], top: f64, hole: Option<(f64, f64)>) -> f64 {
    let mut pieces: Vec<(f64, f64)> = Vec::with_capacity(4);
    for (lo, hi) in intervals.into_iter().flatten() {
        let hi = hi.min(top);
        match hole {
            Some((h0, h1)) => {
                pieces.push((lo, hi.min(h0)));
                pieces.push((lo.max(h1), hi));
            }
            None => pieces.push((lo, hi)),
        }
    }
    pieces.retain(|p| p.1 > p.0);
    pieces.sort_by(|p, q| p.0.total_cmp(&q.0));
    let (mut total, mut reach) = (0.0, f64::NEG_INFINITY);
    for (lo, hi) in pieces {
        let lo = lo.max(reach);
        if hi > lo {
            total += hi - lo;
            reach = hi;
        }
    }
    total
}

pub fn piggy_bank(d: &PiggyBankDims) -> AssetResult<Asset> {
    d.validate()?;
    let [a, b, c] = d.semi_axes();
    let zc = d.base_below_centre;
    // The body: a revolved, flat-bottomed circle of radius b and height c, stretched to a
    // along X.
    let steps = 48;
    let phi0 = (-zc / c).asin();
    let mut profile = vec![(0.0, 0.0)];
    profile.extend((0..steps).map(|i| {
        let phi = phi0 + (FRAC_PI_2 - phi0) * i as f64 / steps as f64;
        (b * phi.cos(), zc + c * phi.sin())
    }));
    profile.push((0.0, d.height));
    let body = revolve(&profile, 96).scaled(DVec3::new(a / b, 1.0, 1.0));

    let (snout_start, snout_end) = d.snout_span();
    let snout = Primitive::Cylinder { radius: d.snout_radius, height: snout_end - snout_start }
        .mesh(64)
        .rotated(DQuat::from_rotation_y(FRAC_PI_2))
        .translated(DVec3::new((snout_start + snout_end) / 2.0, 0.0, zc));

    let slot = d.slot();
    let cut = slot.extents() + DVec3::new(0.0, 0.0, SLOT_OVERSHOOT);
    let cutter = Primitive::Cube { size: cut.to_array() }.mesh(8).translated(DVec3::new(
        0.0,
        0.0,
        slot.min.z + cut.z / 2.0,
    ));
    let chamber = d.chamber();
    let hollow =
        Primitive::Cube { size: chamber.extents().to_array() }.mesh(8).translated(chamber.center());

    let mut grid = Grid::empty(d.bounds(), PIGGY_RESOLUTION);
    grid.add_mesh(&body);
    grid.add_mesh(&snout);
    grid.sub_mesh(&cutter);
    grid.sub_mesh(&hollow);
    let mesh = grid.to_mesh(Some(PIGGY_FACES.min(MAX_FACES)));
    // The extracted base lies within a hair of z = 0; put it exactly there, on the ground.
    let lift = DVec3::new(0.0, 0.0, -mesh.aabb().min.z);
    let mesh = mesh.translated(lift);
    let hulls = d.hulls(&body, &snout).into_iter().map(|h| h.translated(lift)).collect();
    Ok(Asset { name: "piggy_bank", mesh, cavity: None, volume: d.volume(), hulls })
}

/// hold_phone's phone: a slab with rounded corners (in plan) and rounded edges (in section).
///
/// Defaults: 0.15 x 0.07 x 0.008 m, corners of radius 8 mm, edges of radius 3 mm; lying
/// flat, long side along X.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhoneDims {
    /// Along X.
    pub length: f64,
    /// Along Y.
    pub width: f64,
    pub thickness: f64,
    /// Radius of the corners seen from above.
    pub corner_radius: f64,
    /// Radius of the rounding of the top and bottom edges.
    pub edge_radius: f64,
}

impl Default for PhoneDims {
    fn default() -> Self {
        PhoneDims {
            length: 0.15,
            width: 0.07,
            thickness: 0.008,
            corner_radius: 0.008,
            edge_radius: 0.003,
        }
    }
}

/// Steps along each rounded corner and each rounded edge of the phone.
const PHONE_CORNER_STEPS: usize = 8;
const PHONE_EDGE_STEPS: usize = 6;

impl PhoneDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("phone");
        c.positive("length", self.length)?;
        c.positive("width", self.width)?;
        c.positive("thickness", self.thickness)?;
        c.positive("corner_radius", self.corner_radius)?;
        c.positive("edge_radius", self.edge_radius)?;
        c.less(
            "corner_radius",
            self.corner_radius,
            self.length.min(self.width) / 2.0,
            "min(length, width) / 2",
        )?;
        c.at_most("edge_radius", self.edge_radius, self.thickness / 2.0, "thickness / 2")?;
        c.less("edge_radius", self.edge_radius, self.corner_radius, "corner_radius")
    }

    /// The exact volume: the plan's area inset by d is `A - P d + pi d^2` (A and P the
    /// rounded rectangle's area and perimeter), integrated over the quarter-circle edges.
    pub fn volume(&self) -> f64 {
        let (a, b, c, e) =
            (self.length / 2.0, self.width / 2.0, self.corner_radius, self.edge_radius);
        let area = 4.0 * a * b - (4.0 - PI) * c * c;
        let perimeter = 4.0 * (a + b) - 2.0 * (4.0 - PI) * c;
        area * self.thickness - 2.0 * perimeter * e * e * (1.0 - PI / 4.0)
            + 2.0 * PI * e.powi(3) * (5.0 / 3.0 - PI / 2.0)
    }
}

pub fn phone(d: &PhoneDims) -> AssetResult<Asset> {
    d.validate()?;
    let (e, h) = (d.edge_radius, d.thickness);
    // (inset, z) along the section: round the bottom edge out, up the side, round the top in.
    let mut section = Vec::with_capacity(2 * (PHONE_EDGE_STEPS + 1));
    for i in 0..=PHONE_EDGE_STEPS {
        let (s, c) = (FRAC_PI_2 * i as f64 / PHONE_EDGE_STEPS as f64).sin_cos();
        section.push((e - e * s, e - e * c));
    }
    for i in 0..=PHONE_EDGE_STEPS {
        let (s, c) = (FRAC_PI_2 * i as f64 / PHONE_EDGE_STEPS as f64).sin_cos();
        section.push((e - e * c, h - e + e * s));
    }
    let rings: Vec<_> = section
        .into_iter()
        .map(|(inset, z)| {
            let half = (d.length / 2.0 - inset, d.width / 2.0 - inset);
            rounded_rect(half, d.corner_radius - inset, PHONE_CORNER_STEPS, z)
        })
        .collect();
    Ok(Asset {
        name: "phone",
        mesh: loft(&rings),
        cavity: None,
        volume: d.volume(),
        hulls: Vec::new(),
    })
}

/// hold_phone's fixed support block, a plain box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlockDims {
    /// Along X.
    pub length: f64,
    /// Along Y.
    pub width: f64,
    pub height: f64,
}

impl Default for BlockDims {
    fn default() -> Self {
        BlockDims { length: 0.045, width: 0.25, height: 0.05 }
    }
}

impl BlockDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("block");
        c.positive("length", self.length)?;
        c.positive("width", self.width)?;
        c.positive("height", self.height)
    }
}

pub fn block(d: &BlockDims) -> AssetResult<Asset> {
    d.validate()?;
    let mesh = Primitive::Cube { size: [d.length, d.width, d.height] }
        .mesh(8)
        .translated(DVec3::new(0.0, 0.0, d.height / 2.0));
    Ok(Asset {
        name: "block",
        mesh,
        cavity: None,
        volume: d.length * d.width * d.height,
        hulls: Vec::new(),
    })
}
