//! The benchmark's procedural assets: each a pure function of a small serde dimensions
//! struct (SI units, Z up, origin at the bottom centre), giving a watertight mesh and, for
//! containers, the cavity the task metrics count particles in.
//!
//! Round containers are surfaces of revolution (`geometry::primitives::revolve`), boxes and
//! the phone are lofts of (rounded) rectangles, and the piggy bank is the one CSG solid
//! (body and snout united, coin slot and hollow subtracted, on `geometry`'s voxel grid). Every builder
//! validates its dimensions first and names the field and the rule it broke; none panics.
//! The same dimensions give the same mesh, bit for bit.

mod cavity;
mod containers;
mod profile;
mod solids;

use std::fmt;

use geometry::Mesh;
use glam::DVec3;
use serde::{Deserialize, Serialize};

pub use cavity::Cavity;
pub use containers::{BottleDims, BowlDims, CupDims, TankDims, bottle, bowl, cup, tank};
pub use solids::{BlockDims, PhoneDims, PiggyBankDims, block, phone, piggy_bank};

/// Steps around the axis of every revolved asset.
pub const SEGMENTS: usize = 64;

/// The most triangles any asset has (the piggy bank is simplified to stay under it).
pub const MAX_FACES: usize = 5000;

/// A built asset in its own frame (Z up, origin at its bottom centre).
#[derive(Debug, Clone, PartialEq)]
pub struct Asset {
    /// The asset kind, as in [`AssetSpec`]'s `kind` tag.
    pub name: &'static str,
    /// Closed, manifold, one piece, wound outward.
    pub mesh: Mesh,
    /// The inside that metrics count particles in (containers only).
    pub cavity: Option<Cavity>,
    /// The exact volume of the ideal solid the mesh approximates (m^3): closed forms for
    /// the revolved and lofted assets, a column integral of the exact CSG for the piggy
    /// bank. The mesh's volume is within about 1 % of it.
    pub volume: f64,
    /// The convex pieces it collides as when it moves, where they are known exactly (the
    /// piggy bank's, cut around its slot and hollow, which a decomposition of the mesh
    /// fills in); empty: the simulator decomposes the mesh.
    pub hulls: Vec<Mesh>,
}

impl Asset {
    /// Whether a surface point `p` (say a contact point, in the asset's frame) lies on the
    /// inner surface: within `tolerance` of the cavity, measured radially and in height
    /// (the rim's inner edge counts, its top face does not). Assets without a cavity have
    /// no inner surface. This is lift_bowl's "no contact with the inner surface" test.
    pub fn is_inner_surface(&self, p: DVec3, tolerance: f64) -> bool {
        self.cavity.as_ref().is_some_and(|c| c.contains_within(p, tolerance))
    }

    /// Per triangle, whether it belongs to the inner surface (by its centroid, as
    /// [`Asset::is_inner_surface`]).
    pub fn inner_faces(&self, tolerance: f64) -> Vec<bool> {
        (0..self.mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = self.mesh.triangle(t);
                self.is_inner_surface((a + b + c) / 3.0, tolerance)
            })
            .collect()
    }
}

/// Any asset's dimensions, tagged by kind, as a task file writes them; missing fields take
/// their defaults, unknown ones are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AssetSpec {
    Cup(CupDims),
    Bowl(BowlDims),
    Bottle(BottleDims),
    Tank(TankDims),
    PiggyBank(PiggyBankDims),
    Phone(PhoneDims),
    Block(BlockDims),
}

impl AssetSpec {
    /// The dimensions, when this is a cup.
    pub fn cup(&self) -> Option<CupDims> {
        if let AssetSpec::Cup(d) = self { Some(*d) } else { None }
    }

    pub fn bowl(&self) -> Option<BowlDims> {
        if let AssetSpec::Bowl(d) = self { Some(*d) } else { None }
    }

    pub fn bottle(&self) -> Option<BottleDims> {
        if let AssetSpec::Bottle(d) = self { Some(*d) } else { None }
    }

    pub fn tank(&self) -> Option<TankDims> {
        if let AssetSpec::Tank(d) = self { Some(*d) } else { None }
    }

    pub fn piggy_bank(&self) -> Option<PiggyBankDims> {
        if let AssetSpec::PiggyBank(d) = self { Some(*d) } else { None }
    }

    pub fn phone(&self) -> Option<PhoneDims> {
        if let AssetSpec::Phone(d) = self { Some(*d) } else { None }
    }

    /// Every kind with its default dimensions.
    pub fn all_defaults() -> [AssetSpec; 7] {
        [
            AssetSpec::Cup(CupDims::default()),
            AssetSpec::Bowl(BowlDims::default()),
            AssetSpec::Bottle(BottleDims::default()),
            AssetSpec::Tank(TankDims::default()),
            AssetSpec::PiggyBank(PiggyBankDims::default()),
            AssetSpec::Phone(PhoneDims::default()),
            AssetSpec::Block(BlockDims::default()),
        ]
    }

    pub fn validate(&self) -> AssetResult<()> {
        match self {
            AssetSpec::Cup(d) => d.validate(),
            AssetSpec::Bowl(d) => d.validate(),
            AssetSpec::Bottle(d) => d.validate(),
            AssetSpec::Tank(d) => d.validate(),
            AssetSpec::PiggyBank(d) => d.validate(),
            AssetSpec::Phone(d) => d.validate(),
            AssetSpec::Block(d) => d.validate(),
        }
    }

    /// [`AssetSpec::build`], reusing an asset built earlier in this process from the same
    /// dimensions: a search rolls out the same scene a thousand times, and building the
    /// piggy bank alone takes half a second. Building is deterministic, so a reused asset is
    /// the same bits.
    pub fn build_cached(&self) -> AssetResult<std::sync::Arc<Asset>> {
        static BUILT: geometry::Memo<AssetSpec, Asset> = geometry::Memo::new(16);
        BUILT.get_or_try(*self, || self.build())
    }

    pub fn build(&self) -> AssetResult<Asset> {
        match self {
            AssetSpec::Cup(d) => cup(d),
            AssetSpec::Bowl(d) => bowl(d),
            AssetSpec::Bottle(d) => bottle(d),
            AssetSpec::Tank(d) => tank(d),
            AssetSpec::PiggyBank(d) => piggy_bank(d),
            AssetSpec::Phone(d) => phone(d),
            AssetSpec::Block(d) => block(d),
        }
    }
}

/// A dimension that breaks a rule; the asset is not built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssetError {
    #[error("{asset}.{field} = {value}: {rule}")]
    Invalid { asset: &'static str, field: &'static str, value: f64, rule: Rule },
}

impl AssetError {
    /// The offending field, as serde spells it.
    pub fn field(&self) -> &'static str {
        match self {
            AssetError::Invalid { field, .. } => field,
        }
    }

    pub fn rule(&self) -> Rule {
        match self {
            AssetError::Invalid { rule, .. } => *rule,
        }
    }
}

pub type AssetResult<T> = Result<T, AssetError>;

/// What a dimension must satisfy; the bound is named by the expression it is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Finite and greater than zero.
    Positive,
    LessThan(&'static str),
    AtMost(&'static str),
    GreaterThan(&'static str),
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rule::Positive => write!(f, "must be a positive finite number"),
            Rule::LessThan(what) => write!(f, "must be less than {what}"),
            Rule::AtMost(what) => write!(f, "must be at most {what}"),
            Rule::GreaterThan(what) => write!(f, "must be greater than {what}"),
        }
    }
}

/// Validation of one asset's dimensions, failing at the first broken rule.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Check(pub &'static str);

impl Check {
    pub(crate) fn fail(self, field: &'static str, value: f64, rule: Rule) -> AssetError {
        AssetError::Invalid { asset: self.0, field, value, rule }
    }

    pub(crate) fn positive(self, field: &'static str, value: f64) -> AssetResult<()> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, value, Rule::Positive))
        }
    }

    pub(crate) fn less(
        self,
        field: &'static str,
        value: f64,
        bound: f64,
        what: &'static str,
    ) -> AssetResult<()> {
        if value < bound { Ok(()) } else { Err(self.fail(field, value, Rule::LessThan(what))) }
    }

    pub(crate) fn at_most(
        self,
        field: &'static str,
        value: f64,
        bound: f64,
        what: &'static str,
    ) -> AssetResult<()> {
        if value <= bound { Ok(()) } else { Err(self.fail(field, value, Rule::AtMost(what))) }
    }

    pub(crate) fn greater(
        self,
        field: &'static str,
        value: f64,
        bound: f64,
        what: &'static str,
    ) -> AssetResult<()> {
        if value > bound { Ok(()) } else { Err(self.fail(field, value, Rule::GreaterThan(what))) }
    }
}
