//! The containers: cup, large bowl with a lifting lip, narrow-necked bottle (revolved
//! profiles) and the open tank (a lofted box), each with its cavity.

use std::f64::consts::{FRAC_PI_2, PI};

use geometry::glam::DVec3;
use geometry::primitives::revolve;
use geometry::{COLLISION_SEGMENTS, Mesh, Primitive};
use serde::{Deserialize, Serialize};

use super::profile::{loft, revolved_volume, rounded_rect};
use super::{Asset, AssetResult, Cavity, Check, SEGMENTS};

/// An open cylindrical cup (fill_bottle's source, transport_water's target).
///
/// The defaults make a tall tumbler 0.076 m across, narrow enough for the Panda's 0.08 m
/// opening, whose cavity (r 0.035 m, 0.205 m deep: 0.789 L) holds fill_bottle's water
/// (9600 particles of (0.004 m)^3 = 0.614 L, a column 0.16 m high) with 28 % to spare.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CupDims {
    pub outer_radius: f64,
    pub height: f64,
    /// Side wall thickness.
    pub wall: f64,
    /// Floor thickness.
    pub bottom: f64,
}

impl Default for CupDims {
    fn default() -> Self {
        CupDims { outer_radius: 0.038, height: 0.21, wall: 0.003, bottom: 0.005 }
    }
}

impl CupDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("cup");
        c.positive("outer_radius", self.outer_radius)?;
        c.positive("height", self.height)?;
        c.positive("wall", self.wall)?;
        c.positive("bottom", self.bottom)?;
        c.less("wall", self.wall, self.outer_radius, "outer_radius")?;
        c.less("bottom", self.bottom, self.height, "height")
    }

    pub fn inner_radius(&self) -> f64 {
        self.outer_radius - self.wall
    }

    fn profile(&self) -> Vec<(f64, f64)> {
        let (r, h, ri, b) = (self.outer_radius, self.height, self.inner_radius(), self.bottom);
        vec![(0.0, 0.0), (r, 0.0), (r, h), (ri, h), (ri, b), (0.0, b)]
    }
}

pub fn cup(d: &CupDims) -> AssetResult<Asset> {
    d.validate()?;
    let profile = d.profile();
    let cavity = Cavity::Revolved {
        profile: vec![[d.bottom, d.inner_radius()], [d.height, d.inner_radius()]],
    };
    Ok(Asset {
        name: "cup",
        mesh: revolve(&profile, SEGMENTS),
        cavity: Some(cavity),
        volume: revolved_volume(&profile),
        hulls: cup_pieces(d),
    })
}

/// The cup's exact convex pieces: its floor, and its wall as wedges (a decomposition of the
/// mesh rounds the wall under the finger pads, and a grasp on it pivots).
fn cup_pieces(d: &CupDims) -> Vec<Mesh> {
    let wall_height = d.height - d.bottom;
    let wall =
        Primitive::Tube { outer_radius: d.outer_radius, length: wall_height, thickness: d.wall };
    let floor = Primitive::Cylinder { radius: d.outer_radius, height: d.bottom };
    let wedges = wall.convex_pieces(COLLISION_SEGMENTS).unwrap_or_default().into_iter();
    wedges
        .map(|m| m.translated(DVec3::Z * (d.bottom + wall_height / 2.0)))
        .chain(floor_sectors(
            &floor.mesh(COLLISION_SEGMENTS).translated(DVec3::Z * (d.bottom / 2.0)),
        ))
        .filter_map(|m| geometry::convex_hull(&m.vertices))
        .collect()
}

/// A round floor (a prism over a polygon about Z) as sectors of two of its sides each,
/// whose faces have at most four corners. parry's contacts take the first four corners of
/// a face and no more, so a cup standing on one 16-sided face was held up on one side
/// only and stood 5 degrees tilted, its far side 3 mm in the ground.
fn floor_sectors(prism: &Mesh) -> Vec<Mesh> {
    let aabb = prism.aabb();
    let (z0, z1) = (aabb.min.z, aabb.max.z);
    let mut corners: Vec<DVec3> = prism
        .vertices
        .iter()
        .copied()
        .filter(|v| v.z <= z0 + 1e-9 && v.truncate().length() > 1e-9)
        .collect();
    corners.sort_by(|a, b| a.y.atan2(a.x).total_cmp(&b.y.atan2(b.x)));
    let n = corners.len();
    let axis = [DVec3::new(0.0, 0.0, z0), DVec3::new(0.0, 0.0, z1)];
    (0..n)
        .step_by(2)
        .map(|k| {
            let mut vertices = axis.to_vec();
            for j in 0..=2 {
                let c = corners[(k + j) % n];
                vertices.extend([c, DVec3::new(c.x, c.y, z1)]);
            }
            Mesh::new(vertices, Vec::new())
        })
        .collect()
}

/// lift_bowl's large bowl: a flat base, an outer wall curving out as a quarter ellipse up to
/// the lip, and the lip, a flange standing out from the top of the wall, that a tool can
/// lift it by. The inner surface follows the outer one a wall's thickness in (an ellipse
/// with both semi-axes shortened), then rises straight inside the lip.
///
/// Defaults: 0.2 m across the lip, 0.09 m tall, the wall 0.176 m across under a lip 12 mm
/// wide and 8 mm thick; cavity 1.59 L.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BowlDims {
    /// Outer radius of the lip, the widest point.
    pub rim_radius: f64,
    pub height: f64,
    /// Radius of the flat base the bowl stands on.
    pub base_radius: f64,
    pub wall: f64,
    /// Floor thickness.
    pub bottom: f64,
    /// How far the lip stands out from the wall.
    pub lip_width: f64,
    pub lip_thickness: f64,
}

impl Default for BowlDims {
    fn default() -> Self {
        BowlDims {
            rim_radius: 0.1,
            height: 0.09,
            base_radius: 0.05,
            wall: 0.004,
            bottom: 0.006,
            lip_width: 0.012,
            lip_thickness: 0.008,
        }
    }
}

/// Steps along each quarter ellipse of the bowl's profile.
const BOWL_ARC_STEPS: usize = 12;

impl BowlDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("bowl");
        c.positive("rim_radius", self.rim_radius)?;
        c.positive("height", self.height)?;
        c.positive("base_radius", self.base_radius)?;
        c.positive("wall", self.wall)?;
        c.positive("bottom", self.bottom)?;
        c.positive("lip_width", self.lip_width)?;
        c.positive("lip_thickness", self.lip_thickness)?;
        c.less("lip_width", self.lip_width, self.rim_radius, "rim_radius")?;
        c.less("base_radius", self.base_radius, self.wall_radius(), "rim_radius - lip_width")?;
        c.less(
            "wall",
            self.wall,
            self.wall_radius() - self.base_radius,
            "rim_radius - lip_width - base_radius",
        )?;
        c.less("lip_thickness", self.lip_thickness, self.height, "height")?;
        c.less("bottom", self.bottom, self.lip_base(), "height - lip_thickness")
    }

    /// Outer radius of the wall at the top, under the lip.
    pub fn wall_radius(&self) -> f64 {
        self.rim_radius - self.lip_width
    }

    /// Height of the lip's underside, where a lifting tool pushes.
    pub fn lip_base(&self) -> f64 {
        self.height - self.lip_thickness
    }

    /// Radius of the cavity at its mouth.
    pub fn mouth_radius(&self) -> f64 {
        self.wall_radius() - self.wall
    }

    /// Points of a quarter ellipse from the base's edge (angle 0) up to the lip (angle pi/2).
    fn arc(&self, inner: bool) -> impl DoubleEndedIterator<Item = (f64, f64)> + use<> {
        let (a, z0, b) = if inner {
            (self.mouth_radius() - self.base_radius, self.bottom, self.lip_base() - self.bottom)
        } else {
            (self.wall_radius() - self.base_radius, 0.0, self.lip_base())
        };
        let base = self.base_radius;
        (0..=BOWL_ARC_STEPS).map(move |i| {
            let (s, c) = (FRAC_PI_2 * i as f64 / BOWL_ARC_STEPS as f64).sin_cos();
            (base + a * s, z0 + b * (1.0 - c))
        })
    }

    fn profile(&self) -> Vec<(f64, f64)> {
        let mut p = vec![(0.0, 0.0)];
        p.extend(self.arc(false));
        p.extend([
            (self.rim_radius, self.lip_base()),
            (self.rim_radius, self.height),
            (self.mouth_radius(), self.height),
        ]);
        p.extend(self.arc(true).rev());
        p.push((0.0, self.bottom));
        p
    }

    /// The exact volume of the bowl with true elliptical walls (the mesh's profile samples
    /// them): under a quarter ellipse of semi-axes (a, b) from base radius r0, a solid of
    /// revolution holds `pi b (r0^2 + pi r0 a / 2 + 2 a^2 / 3)`.
    pub fn volume(&self) -> f64 {
        let under = |a: f64, b: f64| {
            let r0 = self.base_radius;
            PI * b * (r0 * r0 + PI * r0 * a / 2.0 + 2.0 * a * a / 3.0)
        };
        let outer = under(self.wall_radius() - self.base_radius, self.lip_base());
        let lip = PI * self.rim_radius.powi(2) * self.lip_thickness;
        outer + lip - self.cavity_volume()
    }

    /// The exact volume of the cavity with true elliptical walls.
    pub fn cavity_volume(&self) -> f64 {
        let (r0, a) = (self.base_radius, self.mouth_radius() - self.base_radius);
        let b = self.lip_base() - self.bottom;
        let below_lip = PI * b * (r0 * r0 + PI * r0 * a / 2.0 + 2.0 * a * a / 3.0);
        below_lip + PI * self.mouth_radius().powi(2) * self.lip_thickness
    }
}

pub fn bowl(d: &BowlDims) -> AssetResult<Asset> {
    d.validate()?;
    let mut cavity: Vec<[f64; 2]> = d.arc(true).map(|(r, z)| [z, r]).collect();
    cavity.push([d.height, d.mouth_radius()]);
    Ok(Asset {
        name: "bowl",
        mesh: revolve(&d.profile(), SEGMENTS),
        cavity: Some(Cavity::Revolved { profile: cavity }),
        volume: d.volume(),
        hulls: Vec::new(),
    })
}

/// fill_bottle's bottle: a cylindrical body, a conical shoulder and a narrow cylindrical
/// neck open at the top. The shoulder's inner surface is its outer one moved a wall's
/// thickness in along its normal, so the wall is as thick there as elsewhere.
///
/// Defaults: body 0.09 m across, 0.25 m tall, neck 0.024 m across (mouth 0.018 m, well
/// under the default cup's 0.07 m); cavity 0.96 L, more than the cup's water.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BottleDims {
    pub body_radius: f64,
    /// Total height, base to mouth.
    pub height: f64,
    /// Height of the cone from the body to the neck.
    pub shoulder_height: f64,
    /// Outer radius of the neck.
    pub neck_radius: f64,
    pub neck_height: f64,
    pub wall: f64,
    /// Floor thickness.
    pub bottom: f64,
}

impl Default for BottleDims {
    fn default() -> Self {
        BottleDims {
            body_radius: 0.045,
            height: 0.25,
            shoulder_height: 0.04,
            neck_radius: 0.012,
            neck_height: 0.05,
            wall: 0.003,
            bottom: 0.005,
        }
    }
}

impl BottleDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("bottle");
        c.positive("body_radius", self.body_radius)?;
        c.positive("height", self.height)?;
        c.positive("shoulder_height", self.shoulder_height)?;
        c.positive("neck_radius", self.neck_radius)?;
        c.positive("neck_height", self.neck_height)?;
        c.positive("wall", self.wall)?;
        c.positive("bottom", self.bottom)?;
        c.less("neck_radius", self.neck_radius, self.body_radius, "body_radius")?;
        c.less("wall", self.wall, self.neck_radius, "neck_radius")?;
        // The inner shoulder starts at most a wall below the outer one and ends at most
        // 0.3 walls above it; these keep the inner profile between the floor and the mouth.
        c.less("wall", self.wall, self.neck_height, "neck_height")?;
        c.greater(
            "height",
            self.height,
            self.shoulder_height + self.neck_height + self.bottom + self.wall,
            "shoulder_height + neck_height + bottom + wall",
        )
    }

    /// Radius of the opening at the top.
    pub fn mouth_radius(&self) -> f64 {
        self.neck_radius - self.wall
    }

    fn body_top(&self) -> f64 {
        self.height - self.neck_height - self.shoulder_height
    }

    /// Heights where the inner shoulder meets the inner body and the inner neck: the outer
    /// shoulder line offset inward by the wall along its normal.
    fn inner_shoulder(&self) -> (f64, f64) {
        let (t, hs) = (self.wall, self.shoulder_height);
        let dr = self.body_radius - self.neck_radius;
        let len = dr.hypot(hs);
        // The offset line: (R, zb) + t n + s (-dr, hs), n = -(hs, dr) / len.
        let z_at = |s: f64| self.body_top() - t * dr / len + s * hs;
        let s_body = t * (1.0 - hs / len) / dr;
        let s_neck = (dr + t * (1.0 - hs / len)) / dr;
        (z_at(s_body), z_at(s_neck))
    }

    fn profile(&self) -> Vec<(f64, f64)> {
        let (r, rn, t) = (self.body_radius, self.neck_radius, self.wall);
        let (z_body, z_neck) = self.inner_shoulder();
        vec![
            (0.0, 0.0),
            (r, 0.0),
            (r, self.body_top()),
            (rn, self.body_top() + self.shoulder_height),
            (rn, self.height),
            (rn - t, self.height),
            (rn - t, z_neck),
            (r - t, z_body),
            (r - t, self.bottom),
            (0.0, self.bottom),
        ]
    }
}

pub fn bottle(d: &BottleDims) -> AssetResult<Asset> {
    d.validate()?;
    let (z_body, z_neck) = d.inner_shoulder();
    let (ri, rm) = (d.body_radius - d.wall, d.mouth_radius());
    let cavity = vec![[d.bottom, ri], [z_body, ri], [z_neck, rm], [d.height, rm]];
    let profile = d.profile();
    Ok(Asset {
        name: "bottle",
        mesh: revolve(&profile, SEGMENTS),
        cavity: Some(Cavity::Revolved { profile: cavity }),
        volume: revolved_volume(&profile),
        hulls: Vec::new(),
    })
}

/// transport_water's open tank, a box with walls and a floor.
///
/// Defaults: 0.29 x 0.23 x 0.14 m outside, walls 0.03 m (thicker than a cell of a 2 cm
/// grid, which a thinner wall lets water sink into), floor 0.04 m, so that standing on
/// the ground with its origin at (0.4, 0.2, 0) (its box centred on the reference's tank
/// position (0.4, 0.2, 0.07)) its cavity (0.285, 0.115, 0.04)..(0.515, 0.285, 0.14), 3.91 L,
/// holds the task's water box (0.29, 0.12, 0.04)..(0.51, 0.28, 0.10) resting on its floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TankDims {
    /// Outer size along X.
    pub length: f64,
    /// Outer size along Y.
    pub width: f64,
    pub height: f64,
    pub wall: f64,
    /// Floor thickness.
    pub floor: f64,
}

impl Default for TankDims {
    fn default() -> Self {
        TankDims { length: 0.29, width: 0.23, height: 0.14, wall: 0.03, floor: 0.04 }
    }
}

impl TankDims {
    pub fn validate(&self) -> AssetResult<()> {
        let c = Check("tank");
        c.positive("length", self.length)?;
        c.positive("width", self.width)?;
        c.positive("height", self.height)?;
        c.positive("wall", self.wall)?;
        c.positive("floor", self.floor)?;
        c.less("wall", self.wall, self.length.min(self.width) / 2.0, "min(length, width) / 2")?;
        c.less("floor", self.floor, self.height, "height")
    }
}

pub fn tank(d: &TankDims) -> AssetResult<Asset> {
    d.validate()?;
    let (hx, hy, t) = (d.length / 2.0, d.width / 2.0, d.wall);
    let rings = [
        rounded_rect((hx, hy), 0.0, 0, 0.0),
        rounded_rect((hx, hy), 0.0, 0, d.height),
        rounded_rect((hx - t, hy - t), 0.0, 0, d.height),
        rounded_rect((hx - t, hy - t), 0.0, 0, d.floor),
    ];
    let inner = (d.length - 2.0 * t) * (d.width - 2.0 * t) * (d.height - d.floor);
    let cavity = Cavity::Box {
        min: DVec3::new(-(hx - t), -(hy - t), d.floor),
        max: DVec3::new(hx - t, hy - t, d.height),
    };
    Ok(Asset {
        name: "tank",
        mesh: loft(&rings),
        cavity: Some(cavity),
        volume: d.length * d.width * d.height - inner,
        hulls: Vec::new(),
    })
}
