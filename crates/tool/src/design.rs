//! The data types of a tool design, as they appear in JSON.
//!
//! A design is parts plus an assembly: a CSG tree over the parts, written as data, never as
//! code. Every type is `deny_unknown_fields`, so a misspelt key is an error, not a default.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A tool: its parts, how they are assembled, and where it is placed in the task scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolDesign {
    /// A short human-readable name.
    pub name: String,
    /// The parts the assembly refers to by name; exactly one is graspable.
    pub parts: Vec<Part>,
    pub assembly: Assembly,
    #[serde(default)]
    pub placement: Placement,
}

/// The kind of a part and the meaning of its `parameters` (metres).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Geom {
    /// A box: `[sx, sy, sz]`, full side lengths.
    Cube,
    /// A sphere: `[radius]`.
    Ball,
    /// A solid cylinder along Z: `[radius, height]`.
    Cylinder,
    /// A torus in the XY plane: `[radius, thickness]`, thickness the tube's diameter.
    Ring,
    /// A hollow cylinder along Z: `[outer_radius, length, thickness]`.
    Tube,
    /// A truncated cone along Z: `[bottom_radius, top_radius, height]`.
    Cone,
    /// A text-to-3D mesh, scaled so its bounding box is `[lx, ly, lz]`.
    Mesh,
}

impl Geom {
    /// Names of the parameters, in order.
    pub fn parameter_names(self) -> &'static [&'static str] {
        match self {
            Geom::Cube => &["sx", "sy", "sz"],
            Geom::Ball => &["radius"],
            Geom::Cylinder => &["radius", "height"],
            Geom::Ring => &["radius", "thickness"],
            Geom::Tube => &["outer_radius", "length", "thickness"],
            Geom::Cone => &["bottom_radius", "top_radius", "height"],
            Geom::Mesh => &["lx", "ly", "lz"],
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Geom::Cube => "cube",
            Geom::Ball => "ball",
            Geom::Cylinder => "cylinder",
            Geom::Ring => "ring",
            Geom::Tube => "tube",
            Geom::Cone => "cone",
            Geom::Mesh => "mesh",
        }
    }
}

/// One named component of a tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// Unique among parts and assembly nodes; letters, digits, `_` and `-`.
    pub name: String,
    pub geom: Geom,
    /// Sizes in metres; how many and what they mean depends on `geom`.
    pub parameters: Vec<f64>,
    /// The text-to-3D prompt of a `mesh` part; absent or empty for primitives.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub prompt: String,
    /// Whether the gripper may hold this part. Exactly one part is graspable.
    #[serde(default)]
    pub is_graspable: bool,
}

/// The CSG tree that builds the tool from its parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Assembly {
    /// Named sub-assemblies that `{"ref": name}` can use, possibly more than once.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub nodes: BTreeMap<String, Node>,
    /// The tool itself.
    pub root: Node,
}

/// A face of a bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum Face {
    #[serde(rename = "+x")]
    PosX,
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "+y")]
    PosY,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "+z")]
    PosZ,
    #[serde(rename = "-z")]
    NegZ,
}

impl Face {
    /// The axis (0, 1, 2) the face is normal to and its sign.
    pub fn axis_sign(self) -> (usize, f64) {
        match self {
            Face::PosX => (0, 1.0),
            Face::NegX => (0, -1.0),
            Face::PosY => (1, 1.0),
            Face::NegY => (1, -1.0),
            Face::PosZ => (2, 1.0),
            Face::NegZ => (2, -1.0),
        }
    }

    /// The two in-face axes the offset runs along, in order (x before y before z).
    pub fn tangent_axes(self) -> [usize; 2] {
        match self.axis_sign().0 {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        }
    }
}

/// How an attached part lines up with its base along one in-face axis.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// Centres coincide.
    #[default]
    Center,
    /// The low sides are flush.
    Min,
    /// The high sides are flush.
    Max,
}

/// One step of the assembly. In JSON each node is an object with exactly one key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Node {
    /// A part or a named node, by name.
    Ref(String),
    /// Translate by `offset` metres.
    Move { offset: [f64; 3], of: Box<Node> },
    /// Rotate about the origin by Euler angles in degrees (about fixed X, then Y, then Z).
    Rotate { euler: [f64; 3], of: Box<Node> },
    /// Scale uniformly about the origin.
    Rescale { ratio: f64, of: Box<Node> },
    /// Centre the bounding box at the origin, longest extent along X, shortest along Z.
    RotateToAlign { of: Box<Node> },
    /// The solid union of all children.
    Union(Vec<Node>),
    /// `base` with `minus` removed.
    Subtract { base: Box<Node>, minus: Box<Node> },
    /// The union of `base` and `part`, with `part` moved so that its bounding box sits on
    /// `face` of `base`'s bounding box, `gap` away along the face normal (negative to sink
    /// in). Along the face's two axes (for `+x`/`-x`: y then z; `+y`/`-y`: x then z;
    /// `+z`/`-z`: x then y) the boxes are lined up by `align` (centres by default, or their
    /// min or max sides flush), then shifted by `offset`. It follows `base` when sizes change.
    Attach {
        base: Box<Node>,
        part: Box<Node>,
        face: Face,
        #[serde(default)]
        align: [Align; 2],
        #[serde(default)]
        offset: [f64; 2],
        #[serde(default)]
        gap: f64,
    },
}

/// Where the built tool stands in the task scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Position of the tool frame's origin, metres.
    #[serde(default)]
    pub pos: [f64; 3],
    /// Orientation, Euler angles in degrees about fixed X, then Y, then Z.
    #[serde(default)]
    pub euler: [f64; 3],
    /// Scale per axis.
    #[serde(default = "unit_scale")]
    pub scale: [f64; 3],
}

fn unit_scale() -> [f64; 3] {
    [1.0; 3]
}

impl Default for Placement {
    fn default() -> Self {
        Placement { pos: [0.0; 3], euler: [0.0; 3], scale: unit_scale() }
    }
}
