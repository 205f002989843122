//! The offline designer: a deterministic tool for a task from its affordance and the
//! dimensions in its scene, with no language model behind it.
//!
//! The paper's designer is a pair of vision-language agents (a proposer and a critic). This
//! module is what stands in for them when no model is configured: one rule per
//! [`Affordance`], each reading the sizes it needs from the task (the dough's box, the
//! bottle's mouth, the coin slot, the phone, the bowl's lip, the far cube) and writing a
//! [`ToolDesign`] in the tool representation, parts joined by `attach` so that resizing a
//! part through [`ToolDesign::with_parameters`] keeps its neighbours touching. Every tool has
//! one graspable part, a cylindrical handle the Panda's 8 cm fingers close around, and a
//! [`GraspHint`] saying where it is. The same task gives the same design, byte for byte.
//!
//! The rules are starting points for the joint optimiser, not tuned answers: each says in
//! its rationale which scene dimension it was sized from.

use geometry::Aabb;
use serde::{Deserialize, Serialize};
use tasks::assets::AssetSpec;
use tasks::{Affordance, MetricSpec, TaskSpec};
use tool::ToolDesign;
use tool::{Align, Assembly, BuildOptions, Face, Geom, NoMeshSource, Node, Part, Placement};

/// Radius of every handle, metres: a 3 cm bar, well inside the gripper's opening.
pub const HANDLE_RADIUS: f64 = 0.015;
/// Length of every handle, metres: room for the fingers (2 cm wide) with margin either side.
pub const HANDLE_LENGTH: f64 = 0.1;
/// How far the Panda's fingers open, metres: a handle must be narrower.
pub const GRIPPER_OPENING: f64 = 0.08;
/// How far an attached part sinks into its base, metres, so that the union is one piece
/// even where a flat face meets a round one along a line.
pub const SINK: f64 = 0.002;
/// Horizontal distance from the Panda's base at which its gripper, pointing down, still
/// works close to the ground comfortably, metres (its datasheet reach, 0.855 m, is with the
/// arm stretched out level; pointing down near the ground it gets about 0.7 m).
pub const COMFORTABLE_REACH: f64 = 0.6;
/// A scoop's bowl is this fraction of the water's depth deep (the planner dips it to
/// 5 mm off the floor and reckons its mouth from the same fraction).
pub const SCOOP_DEPTH: f64 = 0.5;

/// What the designer proposes for a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    pub tool: ToolDesign,
    /// The affordance the tool was designed for.
    pub affordance: Affordance,
    /// One sentence on why this tool suits this task, for people and for later agents.
    pub rationale: String,
    /// Where the planner should grasp the tool.
    pub grasp: GraspHint,
}

/// The graspable handle in the tool frame (the built mesh's frame, placement not applied).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspHint {
    /// Centre of the handle, metres.
    pub center: [f64; 3],
    /// Unit vector along the handle's length; the fingers close across it.
    pub axis: [f64; 3],
    /// Width the fingers must span, metres.
    pub diameter: f64,
    /// Length of the handle along `axis`, metres.
    pub length: f64,
}

/// Why no tool could be designed: the task field that lacks what the affordance needs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {rule}")]
pub struct DesignError {
    /// Where in the task (or `tool` for the design itself), such as `scene.mpm.bodies`.
    pub field: String,
    pub rule: String,
}

pub type DesignResult<T> = Result<T, DesignError>;

fn fail<T>(field: &str, rule: String) -> DesignResult<T> {
    Err(DesignError { field: field.into(), rule })
}

/// A tool for the task's first affordance.
pub fn design(task: &TaskSpec) -> DesignResult<Design> {
    let Some(&affordance) = task.affordances.first() else {
        return fail("affordances", "must name at least one".into());
    };
    design_for(affordance, task)
}

/// A tool for the given affordance, sized from the task's scene.
pub fn design_for(affordance: Affordance, task: &TaskSpec) -> DesignResult<Design> {
    let draft = match affordance {
        Affordance::LongReach => rake(task)?,
        Affordance::FlatPress => presser(task)?,
        Affordance::ThinBlade => blade(task)?,
        Affordance::Scoop => scoop(task)?,
        Affordance::Funnel => funnel(task)?,
        Affordance::SlotInsert => key(task)?,
        Affordance::LiftingLip => lifter(task)?,
        Affordance::SlottedStand => stand(task)?,
        Affordance::Mould => mould(task)?,
    };
    let tool = ToolDesign {
        name: draft.name.into(),
        parts: draft.parts,
        assembly: Assembly { nodes: Default::default(), root: draft.root },
        placement: draft.placed.unwrap_or(Placement {
            pos: task.tool.spawn,
            euler: task.tool.euler,
            scale: [1.0; 3],
        }),
    };
    tool.validate().map_err(|e| DesignError { field: "tool".into(), rule: e.to_string() })?;
    let grasp = grasp_hint(&tool)?;
    if grasp.diameter >= GRIPPER_OPENING {
        return fail(
            "tool",
            format!(
                "the handle is {:.3} m across, wider than the gripper's {GRIPPER_OPENING} m",
                grasp.diameter
            ),
        );
    }
    let rationale = format!("Offline designer (deterministic, no model): {}", draft.rationale);
    Ok(Design { tool, affordance, rationale, grasp })
}

/// Where a design's graspable part ends up after its assembly, read off the evaluated CSG
/// (so it is where the builder puts it, also after the optimiser resized the parts). The
/// axis is the part's longest extent, which for a handle is its length.
pub fn grasp_hint(tool: &ToolDesign) -> DesignResult<GraspHint> {
    // The leaves are placed before voxelising, so a coarse grid gives the same placement.
    let coarse = BuildOptions { resolution: 32, target_faces: 500, ..BuildOptions::default() };
    let built = tool::build(tool, &NoMeshSource, &coarse)
        .map_err(|e| DesignError { field: "tool".into(), rule: e.to_string() })?;
    grasp_of(tool, &built)
}

/// [`grasp_hint`] from a tool already built (with any mesh source).
pub fn grasp_of(tool: &ToolDesign, built: &tool::BuiltTool) -> DesignResult<GraspHint> {
    let Some(part) = tool.parts.iter().position(|p| p.is_graspable) else {
        return fail("tool.parts", "no part is graspable".into());
    };
    let b = built.solid.leaves_of(part).iter().fold(Aabb::EMPTY, |b, m| b.union(&m.aabb()));
    let e = b.extents().to_array();
    let along = (0..3).fold(0, |k, j| if e[j] > e[k] { j } else { k });
    let mut axis = [0.0; 3];
    axis[along] = 1.0;
    let across = (0..3).filter(|&j| j != along).map(|j| e[j]).fold(0.0, f64::max);
    Ok(GraspHint { center: b.center().to_array(), axis, diameter: across, length: e[along] })
}

/// A design before the task's placement is added.
struct Draft {
    name: &'static str,
    parts: Vec<Part>,
    root: Node,
    rationale: String,
    /// Where the tool is set in the scene when it works where it stands (a funnel in the
    /// bottle's mouth); `None` puts it at the task's tool slot, for the robot to fetch.
    placed: Option<Placement>,
}

// ---- scene readers -------------------------------------------------------------------

/// The box of the first MPM body of a material, `(lo, hi)`.
fn material(task: &TaskSpec, material: &str, why: &str) -> DesignResult<([f64; 3], [f64; 3])> {
    let bodies = task.scene.mpm.as_ref().map(|m| m.bodies.as_slice()).unwrap_or_default();
    match bodies.iter().find(|b| b.material == material) {
        Some(b) => Ok((b.lo, b.hi)),
        None => fail("scene.mpm.bodies", format!("{why} needs {material} in the scene")),
    }
}

/// The first asset (in name order) that `pick` accepts.
fn asset<T>(
    task: &TaskSpec,
    kind: &str,
    why: &str,
    pick: impl Fn(&AssetSpec) -> Option<T>,
) -> DesignResult<T> {
    match task.assets.values().find_map(pick) {
        Some(t) => Ok(t),
        None => fail("assets", format!("{why} needs an asset of kind {kind}")),
    }
}

/// Where the scene object standing for the first asset of a kind (the object of the
/// asset's name) is, and how it is turned (extrinsic XYZ degrees).
fn asset_pose<T>(
    task: &TaskSpec,
    pick: impl Fn(&AssetSpec) -> Option<T>,
) -> Option<([f64; 3], [f64; 3])> {
    let (name, _) = task.assets.iter().find(|(_, a)| pick(a).is_some())?;
    task.scene.objects.iter().find(|o| &o.name == name).map(|o| (o.pos, o.euler))
}

fn extent(lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
    [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
}

/// Rounded to 0.1 mm, so the JSON reads as a person would write it.
fn q(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

// ---- design helpers --------------------------------------------------------------------

pub(crate) fn part(name: &str, geom: Geom, parameters: &[f64]) -> Part {
    Part {
        name: name.into(),
        geom,
        parameters: parameters.iter().map(|&x| q(x)).collect(),
        prompt: String::new(),
        is_graspable: false,
    }
}

/// The handle: a bar of square section. Its flat faces sit flat on the finger pads, which
/// grip it against twisting; a round handle touches each pad along one line only and, in
/// the simulator as in the hand, pivots about the fingers under a long tool's weight.
pub(crate) fn handle() -> Part {
    let side = 2.0 * HANDLE_RADIUS;
    Part { is_graspable: true, ..part("handle", Geom::Cube, &[side, side, HANDLE_LENGTH]) }
}

/// A cylindrical handle, for a tool that lies on a curved side: a square one rests at
/// whatever angle the tool rolls to, and the closing fingers turn the tool to square it.
fn round_handle() -> Part {
    Part {
        is_graspable: true,
        ..part("handle", Geom::Cylinder, &[0.8 * HANDLE_RADIUS, HANDLE_LENGTH])
    }
}

pub(crate) fn r(name: &str) -> Node {
    Node::Ref(name.into())
}

/// The handle turned to lie along X.
pub(crate) fn handle_along_x() -> Node {
    Node::Rotate { euler: [0.0, 90.0, 0.0], of: Box::new(r("handle")) }
}

pub(crate) const CENTRED: [Align; 2] = [Align::Center, Align::Center];

pub(crate) fn attach(base: Node, part: Node, face: Face, align: [Align; 2], gap: f64) -> Node {
    Node::Attach {
        base: Box::new(base),
        part: Box::new(part),
        face,
        align,
        offset: [0.0; 2],
        gap: q(gap),
    }
}

fn cm(x: f64) -> String {
    format!("{:.1} cm", x * 100.0)
}

fn mm(x: f64) -> String {
    format!("{:.1} mm", x * 1000.0)
}

// ---- one rule per affordance ---------------------------------------------------------

/// A board over the dough's footprint (as it will be once flattened), pushed by an upright
/// handle.
fn presser(task: &TaskSpec) -> DesignResult<Draft> {
    let (lo, hi) = material(task, "dough", "a flat press")?;
    let [fx, fy, h] = extent(lo, hi);
    // Pressed from h to the target height at constant volume, the footprint's sides grow by
    // sqrt(h / target).
    let spread = match task.metric {
        MetricSpec::Flatten { target, .. } => (h / target).max(1.0).sqrt(),
        _ => 1.0,
    };
    const MARGIN: f64 = 0.01;
    let (bx, by) = (fx * spread + 2.0 * MARGIN, fy * spread + 2.0 * MARGIN);
    Ok(Draft {
        name: "offline presser",
        parts: vec![part("board", Geom::Cube, &[bx, by, 0.01]), handle()],
        root: attach(r("board"), r("handle"), Face::PosZ, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "a flat {} x {} board covers the dough's {} x {} footprint even once it has spread \
             to the target height, so one straight press down the upright handle flattens it",
            cm(q(bx)),
            cm(q(by)),
            cm(fx),
            cm(fy)
        ),
    })
}

/// A thin blade across the dough bar's narrow side, on a spine, with an upright handle.
fn blade(task: &TaskSpec) -> DesignResult<Draft> {
    let (lo, hi) = material(task, "dough", "a thin blade")?;
    let [fx, fy, h] = extent(lo, hi);
    const THICKNESS: f64 = 0.003;
    let narrow = fx.min(fy);
    let (length, height) = (narrow + 0.04, h + 0.02);
    // The blade's plane is across the bar's long axis, so the cut halves its length.
    let (blade, spine) = if fy <= fx {
        ([THICKNESS, length, height], [0.01, length, 0.01])
    } else {
        ([length, THICKNESS, height], [length, 0.01, 0.01])
    };
    let body = attach(r("blade"), r("spine"), Face::PosZ, CENTRED, -0.001);
    Ok(Draft {
        name: "offline blade",
        parts: vec![part("blade", Geom::Cube, &blade), part("spine", Geom::Cube, &spine), handle()],
        root: attach(body, r("handle"), Face::PosZ, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "a {} blade {} long and {} tall is longer than the {} dough bar is wide and taller \
             than it is high, so one downward stroke across its middle cuts it in two",
            mm(THICKNESS),
            cm(q(length)),
            cm(q(height)),
            cm(narrow)
        ),
    })
}

/// A cup-shaped bowl with a post at its side rising above the tank's wall, and a level
/// handle across the post's top, centred over the bowl.
fn scoop(task: &TaskSpec) -> DesignResult<Draft> {
    let (lo, hi) = material(task, "water", "a scoop")?;
    let water_depth = hi[2] - lo[2];
    let cup = asset(task, "cup", "a scoop", AssetSpec::cup)?;
    let tank = asset(task, "tank", "a scoop", AssetSpec::tank)?;
    const WALL: f64 = 0.004;
    // The bowl's lip no wider than the cup's mouth, so that tipped over it, it pours in.
    let radius = cup.inner_radius();
    // Half the water's depth, so that dipped to near the floor its rim is well under the
    // surface and the water pours in over it (a bowl 1 cm shallower than the water came
    // up level with the surface, which the bowl itself raises, and took none).
    let depth = (SCOOP_DEPTH * water_depth).min(2.0 * radius);
    let inner = radius - WALL;
    let litres = std::f64::consts::PI * inner * inner * (depth - WALL) * 1000.0;
    // The handle clears the tank's rim by 2 cm while the bowl is 5 mm off its floor. The
    // post rises from the bowl's side and the handle lies across its top, centred over the
    // bowl, so the tool hangs level from the grip (it lies on its side in the task).
    let post = tank.height - (tank.floor + 0.005) + 0.02 + SINK;
    let bowl = attach(r("bowl_wall"), r("bowl_floor"), Face::NegZ, CENTRED, -0.001);
    let body = attach(bowl, r("post"), Face::PosX, [Align::Center, Align::Min], -0.75 * WALL);
    Ok(Draft {
        name: "offline scoop",
        parts: vec![
            part("bowl_wall", Geom::Tube, &[radius, depth, WALL]),
            part("bowl_floor", Geom::Cylinder, &[radius, WALL]),
            part("post", Geom::Cube, &[0.01, 0.012, post]),
            handle(),
        ],
        root: attach(body, handle_along_x(), Face::PosZ, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "a bowl {} across and {} deep carries about {:.2} L per dip, its lip matches the \
             cup's {} mouth so it pours in when tipped, and a {} post keeps the handle, \
             centred over the bowl, above the tank's rim",
            cm(2.0 * q(radius)),
            cm(q(depth)),
            litres,
            cm(2.0 * radius),
            cm(q(post))
        ),
    })
}

/// A cone wider than the cup's mouth over a spout narrower than the bottle's, with a collar,
/// an arm and a level handle, set in the bottle's mouth when the bottle stands upright
/// (the cone rests on the mouth's rim, the spout down the neck), so the robot has only
/// the cup to pour.
fn funnel(task: &TaskSpec) -> DesignResult<Draft> {
    let bottle = asset(task, "bottle", "a funnel", AssetSpec::bottle)?;
    let standing = asset_pose(task, AssetSpec::bottle).filter(|(_, euler)| *euler == [0.0; 3]);
    let cup = asset(task, "cup", "a funnel", AssetSpec::cup)?;
    const WALL: f64 = 0.003;
    const HEIGHT: f64 = 0.06;
    const EXTEND: f64 = 0.005;
    let mouth = bottle.mouth_radius();
    let spout = mouth - 0.002;
    if spout - WALL < 0.002 {
        return fail(
            "assets.bottle",
            format!("a mouth of radius {mouth} m leaves no bore for a funnel's spout"),
        );
    }
    // Wider than the whole cup: a cup tipped over it pours from its rim, and the stream
    // spreads as it falls.
    let top = cup.outer_radius + 0.015;
    // Most of the way down the neck (0.04 m folded one edge in the simplified mesh).
    let spout_length = (0.7 * bottle.neck_height).min(0.035);
    // The inner cone runs `EXTEND` past both ends of the outer one, `WALL` inside it.
    let slope = (top - spout) / HEIGHT;
    let inner = [spout - WALL - slope * EXTEND, top - WALL + slope * EXTEND, HEIGHT + 2.0 * EXTEND];
    let bowl = Node::Subtract { base: Box::new(r("outer")), minus: Box::new(r("inner")) };
    let body = attach(
        attach(bowl, r("spout"), Face::NegZ, CENTRED, -0.001),
        r("collar"),
        Face::PosZ,
        CENTRED,
        -0.001,
    );
    let body = attach(body, r("arm"), Face::NegX, [Align::Center, Align::Max], -0.003);
    // The outer cone is centred on the tool's origin; it meets the mouth's inner edge where
    // its radius is the mouth's, and is set 1 mm above that to settle onto it. Its handle,
    // built along -X, is turned to point along +X, away from the hand that comes from -X
    // with the cup (pointing back at it, the hand rolling the cup struck it and tipped the
    // funnel 38 degrees).
    let placed = standing.map(|(at, _)| {
        let meets = (mouth - spout) / slope - HEIGHT / 2.0;
        Placement {
            pos: [at[0], at[1], at[2] + bottle.height - meets + 0.001],
            euler: [0.0, 0.0, 180.0],
            scale: [1.0; 3],
        }
    });
    Ok(Draft {
        name: "offline funnel",
        placed,
        parts: vec![
            part("outer", Geom::Cone, &[spout, top, HEIGHT]),
            part("inner", Geom::Cone, &inner),
            part("spout", Geom::Tube, &[spout, spout_length, WALL]),
            part("collar", Geom::Tube, &[top, 0.01, 0.004]),
            part("arm", Geom::Cube, &[0.03, 0.012, 0.008]),
            round_handle(),
        ],
        root: attach(body, handle_along_x(), Face::NegX, [Align::Center, Align::Max], -SINK),
        rationale: format!(
            "a cone {} across catches what the cup ({} across) pours, and its spout, {} across \
             outside, slides into the bottle's {} mouth",
            cm(2.0 * q(top)),
            cm(2.0 * cup.outer_radius),
            mm(2.0 * q(spout)),
            mm(2.0 * mouth)
        ),
    })
}

/// A T-shaped key: a crossbar on a thin stem under a bow and the handle. The crossbar goes
/// in along the coin slot, turns a quarter in the hollow under it, and hooks under the
/// slot's edges when lifted.
fn key(task: &TaskSpec) -> DesignResult<Draft> {
    let piggy = asset(task, "piggy_bank", "a slot key", AssetSpec::piggy_bank)?;
    // Long enough to hook under both edges, short enough to go in along the slot and to
    // turn in the hollow.
    let length = (piggy.slot_length - 0.008).min(piggy.chamber_width - 0.004);
    let thickness = piggy.slot_width - 0.001;
    if thickness < 0.002 {
        return fail(
            "assets.piggy.slot_width",
            format!("a {} m slot is too narrow for a key", piggy.slot_width),
        );
    }
    if length < piggy.slot_width + 0.01 {
        return fail(
            "assets.piggy.chamber_width",
            format!(
                "a key turned in a {} m hollow would not reach 5 mm past the {} m slot's edges",
                piggy.chamber_width, piggy.slot_width
            ),
        );
    }
    // A square stem turns in the slot if its diagonal does.
    let stem = (thickness * 0.75).min(0.003);
    // Through the shell with 12 mm to spare: 8 mm for the crossbar to rise before it
    // catches, 4 mm between the bow and the back.
    let reach = piggy.slot_depth + 0.012;
    let shank = attach(r("crossbar"), r("stem"), Face::PosZ, CENTRED, -0.0005);
    let body = attach(shank, r("bow"), Face::PosZ, CENTRED, -0.001);
    Ok(Draft {
        name: "offline slot key",
        parts: vec![
            part("crossbar", Geom::Cube, &[length, thickness, 0.004]),
            part("stem", Geom::Cube, &[stem, stem, reach]),
            part("bow", Geom::Cube, &[length, 0.01, 0.015]),
            handle(),
        ],
        root: attach(body, r("handle"), Face::PosZ, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "a {} x {} crossbar on a {} stem {} long goes in along the {} x {} coin slot, \
             turns a quarter in the hollow under it and lifts the bank by the slot's edges",
            cm(q(length)),
            mm(q(thickness)),
            mm(q(stem)),
            cm(q(reach)),
            cm(piggy.slot_length),
            mm(piggy.slot_width)
        ),
    })
}

/// A low block with a slot a little wider than the phone, the handle at one end.
fn stand(task: &TaskSpec) -> DesignResult<Draft> {
    let phone = asset(task, "phone", "a slotted stand", AssetSpec::phone)?;
    let (slot_w, slot_l, slot_d) = (phone.thickness + 0.004, phone.width + 0.01, 0.02);
    let base = [slot_l + 0.03, 0.07, slot_d + 0.015];
    // The slot's cutter is twice the slot's depth, centred on the base's top face, so it
    // stays open at the top and floored at the bottom for any size within the bounds.
    let cutter = Node::Move { offset: [0.0, 0.0, q(base[2] / 2.0)], of: Box::new(r("slot")) };
    let body = Node::Subtract { base: Box::new(r("base")), minus: Box::new(cutter) };
    Ok(Draft {
        name: "offline phone stand",
        parts: vec![
            part("base", Geom::Cube, &base),
            part("slot", Geom::Cube, &[slot_l, slot_w, 2.0 * slot_d]),
            handle(),
        ],
        root: attach(body, handle_along_x(), Face::NegX, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "a slot {} wide, {} long and {} deep holds the {} thick, {} wide phone upright on \
             its short edge; the {} x {} base keeps it from tipping",
            mm(q(slot_w)),
            cm(q(slot_l)),
            cm(slot_d),
            mm(phone.thickness),
            cm(phone.width),
            cm(q(base[0])),
            cm(base[1])
        ),
    })
}

/// A fork whose two tines slide under the bowl's lip from the side, between its wall and
/// its rim's edge, with the handle behind the crossbar.
fn lifter(task: &TaskSpec) -> DesignResult<Draft> {
    let bowl = asset(task, "bowl", "a lip lifter", AssetSpec::bowl)?;
    // Tines half the lip wide, their outer edges 1 mm inside the rim: 5 mm clear of the
    // wall, so a grasp a few millimetres off the handle's centre does not push the bowl.
    let tine_w = bowl.lip_width / 2.0;
    let centre = bowl.rim_radius - 0.001 - tine_w / 2.0;
    let span = 2.0 * centre + tine_w;
    let tine_l = 2.0 * bowl.rim_radius + 0.03;
    let tine = [tine_l, tine_w, 0.008];
    let fork = Node::Union(vec![
        attach(r("crossbar"), r("tine_left"), Face::PosX, [Align::Min, Align::Center], -SINK),
        attach(r("crossbar"), r("tine_right"), Face::PosX, [Align::Max, Align::Center], -SINK),
    ]);
    Ok(Draft {
        name: "offline lip lifter",
        parts: vec![
            part("crossbar", Geom::Cube, &[0.01, span, 0.008]),
            part("tine_left", Geom::Cube, &tine),
            part("tine_right", Geom::Cube, &tine),
            handle(),
        ],
        root: attach(fork, handle_along_x(), Face::NegX, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "two tines {} apart inside slide under the bowl's lip from the side, outside its \
             {} wall and inside its {} rim, so lifting the handle lifts the bowl by the lip \
             without touching its inner surface",
            cm(q(span - 2.0 * tine_w)),
            cm(2.0 * bowl.wall_radius()),
            cm(2.0 * bowl.rim_radius)
        ),
    })
}

/// A rake: a shaft long enough to get behind the far object, a crossbar wider than it, and
/// the handle at the near end.
fn rake(task: &TaskSpec) -> DesignResult<Draft> {
    let MetricSpec::Reach { object, .. } = &task.metric else {
        return fail("metric", "a long reach needs a reach metric naming the object".into());
    };
    let Some(o) = task.scene.objects.iter().find(|o| &o.name == object) else {
        return fail("scene.objects", format!("has no object '{object}'"));
    };
    // Read through the shape's JSON, so that agents need not depend on the simulator.
    let shape = serde_json::to_value(&o.shape).unwrap_or_default();
    let size = match (shape.get("size"), shape.get("radius")) {
        (Some(s), _) => {
            s.as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).fold(0.0, f64::max))
        }
        (None, Some(r)) => r.as_f64().map(|r| 2.0 * r),
        _ => None,
    };
    let Some(size) = size else {
        return fail("scene.objects", format!("'{object}' must be a box, cylinder or ball"));
    };
    // The robot's base is the scene's origin.
    let far = o.pos[0].hypot(o.pos[1]) + size / 2.0;
    let reach = (far - COMFORTABLE_REACH).clamp(0.3, 1.0);
    const SHAFT: f64 = 0.015;
    const CROSSBAR: f64 = 0.012;
    const HANDLE_SINK: f64 = 0.005;
    // From the handle's centre to the crossbar's far face: the handle's half length less
    // its sink, the shaft, and the crossbar less its sink.
    let shaft = reach - (HANDLE_LENGTH / 2.0 - HANDLE_SINK) - (CROSSBAR - SINK);
    let width = size + 0.06;
    // Hanging from the shaft's top to 5 mm off the ground with the shaft 5 mm over the
    // object, so the shaft passes over it and the crossbar catches it whole.
    let drop = size + 0.01;
    let body = attach(r("shaft"), handle_along_x(), Face::NegX, CENTRED, -HANDLE_SINK);
    Ok(Draft {
        name: "offline rake",
        parts: vec![
            part("shaft", Geom::Cube, &[shaft, SHAFT, SHAFT]),
            part("crossbar", Geom::Cube, &[CROSSBAR, width, drop]),
            handle(),
        ],
        root: attach(body, r("crossbar"), Face::PosX, [Align::Center, Align::Max], -SINK),
        placed: None,
        rationale: format!(
            "the {object}'s far side is {far:.2} m from the arm's base, about {:.2} m beyond where the \
             gripper works comfortably, so a rake reaching {} from its handle puts a {} \
             crossbar behind it to pull it back",
            far - COMFORTABLE_REACH,
            cm(q(reach)),
            cm(q(width))
        ),
    })
}

/// A block with a calabash-shaped cavity (two stacked lobes) open at the bottom, pressed
/// down over the dough by an upright handle.
fn mould(task: &TaskSpec) -> DesignResult<Draft> {
    let (lo, hi) = material(task, "dough", "a mould")?;
    let [fx, fy, _] = extent(lo, hi);
    let (lower, upper, spacing) = match task.metric {
        MetricSpec::Silhouette { lower, upper, spacing, .. } => (lower, upper, spacing),
        // Without a target shape, lobes sized from the dough's footprint.
        _ => {
            let lower = fx.min(fy) / 2.0;
            (lower, 2.0 * lower / 3.0, 1.5 * lower)
        }
    };
    if spacing >= lower + upper {
        return fail(
            "metric.spacing",
            format!("lobes {spacing} m apart do not meet; the mould needs a waist"),
        );
    }
    const SIDE: f64 = 0.008;
    const TOP: f64 = 0.01;
    const BELOW: f64 = 0.01;
    // Lower lobe centred at the origin, the upper one `spacing` above it, and a mouth from
    // the lower lobe's centre down through the shell's bottom face (at -lower: the ground).
    let cavity = attach(
        attach(r("lobe_lower"), r("lobe_upper"), Face::PosZ, CENTRED, spacing - lower - upper),
        r("mouth"),
        Face::NegZ,
        CENTRED,
        -lower,
    );
    let shell_h = lower + spacing + upper + TOP;
    let shell_z = (spacing + upper + TOP - lower) / 2.0;
    let shell = Node::Move { offset: [0.0, 0.0, q(shell_z)], of: Box::new(r("shell")) };
    let body = Node::Subtract { base: Box::new(shell), minus: Box::new(cavity) };
    let side = 2.0 * (lower + SIDE);
    Ok(Draft {
        name: "offline calabash mould",
        parts: vec![
            part("shell", Geom::Cube, &[side, side, shell_h]),
            part("lobe_lower", Geom::Ball, &[lower]),
            part("lobe_upper", Geom::Ball, &[upper]),
            part("mouth", Geom::Cylinder, &[0.8 * lower, lower + BELOW]),
            handle(),
        ],
        root: attach(body, r("handle"), Face::PosZ, CENTRED, -SINK),
        placed: None,
        rationale: format!(
            "pressed down over the dough, a hollow of two lobes ({} and {} across, centres {} \
             apart) open at the bottom forces it into the calabash the metric compares with",
            cm(2.0 * lower),
            cm(2.0 * upper),
            cm(spacing)
        ),
    })
}
