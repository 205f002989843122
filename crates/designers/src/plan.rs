//! The offline planner: the initial grasp / move / release plan for a tool in a task,
//! written from the scene's geometry, the task's assets and the tool's shape
//! (deterministic, no model), and the plan for the gripper alone (the baseline "no tool").
//! Plans are starting points for the optimiser, which moves every waypoint by up to 0.2 m.
//!
//! Conventions: the tool lies at its slot in its own frame (Z up), the gripper takes it
//! top down at its grip ([`tool::BuiltTool::grip`]), so with the gripper at yaw `g`
//! (euler `[180, 0, g]`) a point `p` of the tool is at `tcp + Rz(g) (p - grip)`.

use glam::DVec3;
use sim::rollout::Action;
use tasks::assets::AssetSpec;
use tasks::task::TOOL;
use tasks::{Affordance, MetricSpec, TaskSpec};

/// What the planner needs to know of the tool: its shape in its own frame and where the
/// design places it in the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolShape {
    /// Where the gripper holds it (its handle's centre).
    pub grip: DVec3,
    /// Its bounding box.
    pub lo: DVec3,
    pub hi: DVec3,
    /// Where its frame's origin stands in the scene, m, and how it is turned (extrinsic XYZ
    /// degrees): the design's placement.
    pub at: DVec3,
    pub euler: [f64; 3],
}

impl ToolShape {
    pub fn of(built: &tool::BuiltTool, placement: &tool::Placement) -> ToolShape {
        let aabb = built.report.aabb;
        ToolShape {
            grip: built.grip(),
            lo: aabb.min,
            hi: aabb.max,
            at: DVec3::from(placement.pos),
            euler: placement.euler,
        }
    }

    /// How far below the TCP the tool's lowest point hangs.
    fn drop(&self) -> f64 {
        self.grip.z - self.lo.z
    }

    /// How far the tool reaches past its grip along its own +X.
    fn ahead(&self) -> f64 {
        self.hi.x - self.grip.x
    }
}

/// The gripper pointing straight down (extrinsic XYZ degrees).
const DOWN: [f64; 3] = [180.0, 0.0, 0.0];
/// Degrees the scoop is tipped about X to pour.
const POUR_TILT: f64 = 100.0;
/// The gripper level, pointing along +X, its fingers closing along Y: a cup is taken this
/// way across its body, as a hand takes a glass.
const SIDE: [f64; 3] = [0.0, 90.0, 0.0];
/// How far a cup is tipped before its lip is brought to where it pours, degrees: a cup
/// filled to 0.6 of its height (the fill_bottle cup) spills from about 60 degrees on.
const CUP_READY: f64 = 45.0;
/// How far a cup is tipped to pour, degrees, and how far it is tipped on, slowly, while
/// the last of the water runs out.
const CUP_TILT: f64 = 110.0;
const CUP_DRAIN: f64 = 135.0;

/// The gripper held as `SIDE`, rolled by `degrees` about its own axis (+X): a cup held
/// that way tips its mouth towards +Y.
fn side_rolled(degrees: f64) -> [f64; 3] {
    let roll = glam::DQuat::from_rotation_x(-degrees.to_radians());
    euler_of(roll * geometry::rotation_from_euler_degrees(SIDE))
}

/// How far up the cup (a fraction of its height) the fingers close on it.
const CUP_GRIP: f64 = 0.6;

/// Where the TCP holding `cup` goes so that, rolled by `tilt` degrees, the cup's lip (the
/// point of its rim the water leaves from, on its +Y side) stands at `lip`.
fn pour_from(cup: &tasks::assets::CupDims, lip: DVec3, tilt: f64) -> DVec3 {
    let (r, above) = (cup.outer_radius, cup.height * (1.0 - CUP_GRIP));
    let (s, c) = tilt.to_radians().sin_cos();
    // The rim's +Y point, (0, r, above) from the TCP, turned by the roll about X.
    lip - DVec3::new(0.0, r * c + above * s, above * c - r * s)
}

/// Take the cup across its body from the side, carry it on straight lines (up, then
/// across: a planned move swung it out round the bottle and the water flew out) to 8 cm
/// over where it pours, tip it there short of spilling, lower it until its lip is at
/// `lip`, and pour: roll it on, slowly, the hand moving so that the lip stays where it is
/// (rolled about the TCP alone, the lip swung 2.4 cm across and 4 cm up between the first
/// water leaving and the end of the roll, and most of it missed the funnel).
fn pour_cup(cup_at: DVec3, cup: &tasks::assets::CupDims, lip: DVec3) -> Vec<Action> {
    let grip = cup_at + DVec3::Z * (cup.height * CUP_GRIP);
    // Tipped short of spilling, the lip is held 2 cm higher: the cup's wall runs down from
    // it at 45 degrees and would meet the rim of what it pours into.
    let ready = pour_from(cup, lip + DVec3::Z * 0.02, CUP_READY);
    let carry = ready.z + 0.08;
    vec![
        go(grip - DVec3::X * 0.1, SIDE),
        Action::Grasp { obj: "cup".into(), euler: SIDE, align: false },
        line(DVec3::new(grip.x, grip.y, carry), SIDE, 0.1),
        line(DVec3::new(ready.x, ready.y, carry), SIDE, 0.1),
        line(DVec3::new(ready.x, ready.y, carry), side_rolled(CUP_READY), 0.05),
        line(ready, side_rolled(CUP_READY), 0.05),
        line(pour_from(cup, lip, CUP_TILT), side_rolled(CUP_TILT), 0.03),
        line(pour_from(cup, lip, CUP_DRAIN), side_rolled(CUP_DRAIN), 0.01),
    ]
}

/// Clearance kept above what the tool passes over, metres.
const CLEAR: f64 = 0.08;

/// The gripper orientation that holds upright a tool taken top down where it lay turned by
/// `lying` (its placement's angles): the hand turned back by that rotation. For a tool
/// that lay a quarter turn about X, the gripper points along -Y.
fn upright_hand(lying: [f64; 3]) -> [f64; 3] {
    let back = geometry::rotation_from_euler_degrees(lying).inverse();
    euler_of(back * geometry::rotation_from_euler_degrees(DOWN))
}

/// Extrinsic XYZ angles in degrees of a rotation.
fn euler_of(r: glam::DQuat) -> [f64; 3] {
    let (z, y, x) = r.to_euler(glam::EulerRot::ZYX);
    [x.to_degrees(), y.to_degrees(), z.to_degrees()]
}

fn down(yaw: f64) -> [f64; 3] {
    [180.0, 0.0, yaw]
}

/// A planned move to `p` (around obstacles).
fn go(p: DVec3, euler: [f64; 3]) -> Action {
    Action::Move { pos: p.to_array(), euler }
}

/// A straight stroke to `p` at `speed`, into whatever is there (dough, a bar to push).
fn line(p: DVec3, euler: [f64; 3], speed: f64) -> Action {
    Action::Line { pos: p.to_array(), euler, speed }
}

fn stroke(p: DVec3) -> Action {
    line(p, DOWN, 0.1)
}

fn grasp(obj: &str) -> Action {
    Action::Grasp { obj: obj.into(), euler: DOWN, align: false }
}

/// The centre and top of the task's material, or of the object its metric is about.
fn target(task: &TaskSpec) -> (DVec3, f64) {
    if let Some(m) = &task.scene.mpm
        && let Some(b) = m.bodies.first()
    {
        let (lo, hi) = (DVec3::from(b.lo), DVec3::from(b.hi));
        return ((lo + hi) / 2.0, hi.z);
    }
    match metric_object(task).and_then(|n| object_pos(task, n)) {
        Some(p) => (p, p.z + 0.1),
        None => (DVec3::new(0.4, 0.0, 0.0), 0.1),
    }
}

fn metric_object(task: &TaskSpec) -> Option<&str> {
    match &task.metric {
        MetricSpec::Reach { object, .. }
        | MetricSpec::Upright { object }
        | MetricSpec::Lift { object, .. }
        | MetricSpec::Height { object, .. } => Some(object.as_str()),
        MetricSpec::Inside { container } | MetricSpec::Filled { container } => {
            Some(container.as_str())
        }
        _ => None,
    }
}

fn object_pos(task: &TaskSpec, name: &str) -> Option<DVec3> {
    task.scene.objects.iter().find(|o| o.name == name).map(|o| DVec3::from(o.pos))
}

/// The first asset of a kind, with the position of the object of the same name.
fn asset<T: Copy>(task: &TaskSpec, pick: impl Fn(&AssetSpec) -> Option<T>) -> Option<(T, DVec3)> {
    task.assets.iter().find_map(|(name, a)| Some((pick(a)?, object_pos(task, name)?)))
}

/// The initial plan for `tool` in `task`, by the task's first affordance.
pub fn initial_plan(task: &TaskSpec, tool: &ToolShape) -> Vec<Action> {
    let (centre, top) = target(task);
    let drop = tool.drop();
    // The TCP height that puts the tool's lowest point at `z`.
    let tcp = |x: f64, y: f64, z: f64| DVec3::new(x, y, z + drop);
    let above = tcp(centre.x, centre.y, top + CLEAR);
    // Taken top down, the gripper turned as the tool lies (the slot key lies on its side,
    // its handle along Y, and is taken across it).
    let yaw = tool.euler[2]
        + if task.affordances.first() == Some(&Affordance::SlotInsert) { 90.0 } else { 0.0 };
    // A rake pulling an object to a target and a stand set down for the phone are placed:
    // the hand makes up for how the tool slid and turned in the grasp. A press or a mould
    // is not: its push must pass through the grip, and made up for, the grip came 1.4 cm
    // off the board's centre, which tipped 11 degrees in the fingers and lifted dough.
    let align =
        matches!(task.affordances.first(), Some(Affordance::LongReach | Affordance::SlottedStand));
    // A tool the design sets where it works (a funnel in the bottle) is not fetched.
    let seated = seated_funnel(task, tool);
    let mut plan = if seated {
        Vec::new()
    } else {
        vec![Action::Grasp { obj: TOOL.into(), euler: down(yaw), align }]
    };
    let specific = match task.affordances.first() {
        Some(Affordance::FlatPress) => {
            let press = match task.metric {
                MetricSpec::Flatten { target, .. } => target / 2.0,
                _ => 0.01,
            };
            Some(vec![go(above, DOWN), stroke(tcp(centre.x, centre.y, press)), stroke(above)])
        }
        Some(Affordance::Mould) => {
            Some(vec![go(above, DOWN), stroke(tcp(centre.x, centre.y, 0.002)), stroke(above)])
        }
        Some(Affordance::ThinBlade) => {
            // The blade lies on its flat side, the handle towards -X, and is taken across
            // the handle; over the bar, a quarter turn in place about the world's Y stands
            // it up in the hand, the gripper pointing along -X (towards the arm's base,
            // where the arm can turn the hand on a straight path; pointing along +X, the
            // turn's middle is out of reach). The turn is a slow line of its own: a planned
            // move wandered 20 cm round on its way and swung the blade in the fingers,
            // which close along the turn's axis and hold it by friction alone. Then cut
            // down through the middle and push the near half along the bar towards the base,
            // far enough that the halves' centres end up the metric's 20 cm apart: the hand
            // pointing along -X does not reach out far enough to push the far half away.
            const PUSH: f64 = 0.16;
            let held = upright_hand(tool.euler);
            let cut = |p: DVec3| line(p, held, 0.1);
            Some(vec![
                go(above, DOWN),
                line(above, held, 0.05),
                cut(tcp(centre.x, centre.y, 0.0)),
                cut(above),
                cut(tcp(centre.x - 0.005, centre.y, top + CLEAR)),
                cut(tcp(centre.x - 0.005, centre.y, 0.004)),
                cut(tcp(centre.x - PUSH, centre.y, 0.004)),
                cut(tcp(centre.x - PUSH, centre.y, top + CLEAR)),
            ])
        }
        Some(Affordance::LongReach) => rake(task, tool),
        Some(Affordance::LiftingLip) => lip_lift(task, tool),
        Some(Affordance::SlotInsert) => slot_lift(task, tool),
        Some(Affordance::Funnel) => funnel(task, tool, seated),
        Some(Affordance::Scoop) => scoop(task, tool),
        Some(Affordance::SlottedStand) => stand(task, tool),
        None => None,
    };
    // Without what a specific plan needs: bring the tool to the object, onto it, back up.
    plan.extend(specific.unwrap_or_else(|| {
        vec![go(above, DOWN), stroke(tcp(centre.x, centre.y, top)), stroke(above)]
    }));
    plan
}

/// Put the rake's crossbar beyond the object and pull it straight to the target.
fn rake(task: &TaskSpec, tool: &ToolShape) -> Option<Vec<Action>> {
    let MetricSpec::Reach { object, target } = &task.metric else { return None };
    let o = task.scene.objects.iter().find(|o| &o.name == object)?;
    let cube = DVec3::new(o.pos[0], o.pos[1], 0.0);
    let goal = DVec3::new(target[0], target[1], 0.0);
    let distance = (cube - goal).length();
    let u = (cube - goal) / distance;
    // How far the object reaches along the pull (a box not square to it reaches farther).
    let half = match &o.shape {
        sim::ShapeSpec::Box { size } => (u.x.abs() * size[0] + u.y.abs() * size[1]) / 2.0,
        sim::ShapeSpec::Cylinder { radius, .. } | sim::ShapeSpec::Ball { radius } => *radius,
        sim::ShapeSpec::Mesh { .. } => 0.07,
    };
    // The rake points along the pull, or up to 30 degrees off it as it lies in the task
    // (held at an angle, the hand stays farther from the arm's base as it pulls).
    let pull = u.y.atan2(u.x).to_degrees();
    let lying = tool.euler[2];
    let yaw = if (lying - pull).abs() <= 30.0 { lying } else { pull };
    let w = DVec3::new(yaw.to_radians().cos(), yaw.to_radians().sin(), 0.0);
    let e = down(yaw);
    // The crossbar's centre (about 6 mm inside the tool's far end) 4 cm past the object's
    // far side, the tool 5 mm off the ground.
    let crossbar = cube + u * (half + 0.04 + 0.006);
    let start = crossbar - w * (tool.ahead() - 0.006) + DVec3::Z * (tool.drop() + 0.005);
    // High enough that the far end clears the object even sagging 8 degrees in the grip.
    let high = start + DVec3::Z * (o.pos[2] + half + 0.03 + tool.ahead() * 0.15);
    let end = start - u * (distance + 0.03);
    // Up from where it lies, over, down behind the object: straight lines, never turning
    // (a planned move swings a long tool through wide arcs, and it slips in the fingers).
    let spin = glam::DQuat::from_rotation_z(lying.to_radians());
    let picked = tool.at + spin * tool.grip;
    Some(vec![
        line(DVec3::new(picked.x, picked.y, high.z), e, 0.1),
        line(high, e, 0.1),
        line(start, e, 0.1),
        line(end, e, 0.1),
        line(end + DVec3::Z * 0.1, e, 0.1),
    ])
}

/// Slide the fork's tines under the bowl's lip from the side nearer the robot and lift.
fn lip_lift(task: &TaskSpec, tool: &ToolShape) -> Option<Vec<Action>> {
    let (bowl, at) = asset(task, AssetSpec::bowl)?;
    // The tines run along the tool's +X; turned to the world's +Y, they pass either side
    // of the bowl in X. The tines' top is 4 mm above the grip, kept 4 mm under the lip.
    let e = down(90.0);
    let lip_bottom = at.z + bowl.height - bowl.lip_thickness;
    let z = lip_bottom - 0.008;
    let ahead = tool.ahead();
    let outside = DVec3::new(at.x, at.y - bowl.rim_radius - 0.02 - ahead, z);
    let under = DVec3::new(at.x, at.y + bowl.rim_radius + 0.005 - ahead, z);
    Some(vec![
        go(outside + DVec3::Z * 0.05, e),
        line(outside, e, 0.1),
        line(under, e, 0.05),
        line(under + DVec3::Z * 0.15, e, 0.05),
    ])
}

/// Take the key lying on its side by its handle, stand it up in the hand, lower its
/// crossbar along the coin slot into the hollow under it, give it a quarter turn so the
/// crossbar lies across the slot, and lift: it hooks under the slot's edges.
fn slot_lift(task: &TaskSpec, tool: &ToolShape) -> Option<Vec<Action>> {
    let (piggy, at) = asset(task, AssetSpec::piggy_bank)?;
    let top = at.z + piggy.height;
    let ceiling = top - piggy.slot_depth;
    // The tool lies on its side (turned 90 degrees about X, the handle towards -Y) and is
    // taken across the handle; a quarter turn of the gripper about the world's X stands it
    // up in the hand, the gripper pointing along -Y, and a quarter about Z turns the key.
    let upright = [135.0, 90.0, 45.0];
    let turned = [135.0, 90.0, 135.0];
    let over = DVec3::new(at.x + tool.grip.x, at.y + tool.grip.y, top + 0.01 + tool.drop());
    // The key's lowest point 12 mm under the hollow's ceiling: the crossbar (4 mm) clear of
    // it by 8 mm as it turns.
    let inside = DVec3::new(over.x, over.y, ceiling - 0.012 + tool.drop());
    Some(vec![
        go(over + DVec3::Z * 0.05, upright),
        line(over, upright, 0.05),
        line(inside, upright, 0.02),
        line(inside, turned, 0.02),
        line(inside + DVec3::Z * 0.35, turned, 0.05),
    ])
}

/// Whether the design sets the funnel upright in the bottle's mouth: its axis (the tool's
/// Z through its origin) within the mouth, and the tool reaching from below the mouth to
/// above it.
fn seated_funnel(task: &TaskSpec, tool: &ToolShape) -> bool {
    let Some((bottle, at)) = asset(task, AssetSpec::bottle) else { return false };
    let off = (tool.at - at).truncate().length();
    let mouth = at.z + bottle.height;
    task.affordances.first() == Some(&Affordance::Funnel)
        && tool.euler[0] == 0.0
        && tool.euler[1] == 0.0
        && off < bottle.mouth_radius()
        && tool.at.z + tool.lo.z < mouth
        && tool.at.z + tool.hi.z > mouth
}

/// Unless the design set the funnel in the bottle's mouth (`seated`), take it by its handle
/// (standing it up in the hand if it lay on its side), set its spout into the mouth and let
/// go; then take the cup, hold it over the funnel and tip it towards the bottle.
fn funnel(task: &TaskSpec, tool: &ToolShape, seated: bool) -> Option<Vec<Action>> {
    let (bottle, at) = asset(task, AssetSpec::bottle)?;
    let (cup, cup_at) = asset(task, AssetSpec::cup)?;
    let mouth = at.z + bottle.height;
    // The cone's axis is the tool's Z axis; the grip is off to one side on the arm. The
    // spout's end 2 cm down the neck.
    let seat = DVec3::new(at.x + tool.grip.x, at.y + tool.grip.y, mouth + tool.drop() - 0.02);
    // Rolled about X, the cup's mouth turns towards +Y, where the bottle is: its lip 3 cm
    // over the funnel's top, a centimetre short of its axis (the water leaves it moving
    // on towards +Y). A funnel the design seated stands where it placed it; one the plan
    // brings stands with its spout 2 cm down the neck.
    let funnel_top =
        if seated { tool.at.z + tool.hi.z } else { mouth - 0.02 + (tool.hi.z - tool.lo.z) };
    let lip = DVec3::new(at.x, at.y - 0.01, funnel_top + 0.03);
    // Stood up in the hand if it lay on its side.
    let held = upright_hand(tool.euler);
    let mut plan = if seated {
        Vec::new()
    } else {
        vec![
            go(seat + DVec3::Z * 0.08, held),
            line(seat, held, 0.05),
            Action::Release {},
            go(seat + DVec3::Z * 0.08, held),
        ]
    };
    plan.extend(pour_cup(cup_at, &cup, lip));
    Some(plan)
}

/// Take the scoop by its handle (standing it up in the hand if it lay on its side), dip it
/// into the tank, lift it out level, carry it over the cup and tip it so that the water
/// runs out over the rim nearest the post into the cup.
fn scoop(task: &TaskSpec, tool: &ToolShape) -> Option<Vec<Action>> {
    let (tank, at) = asset(task, AssetSpec::tank)?;
    let (cup, cup_at) = asset(task, AssetSpec::cup)?;
    let held = upright_hand(tool.euler);
    // Upright in the hand, a point `p` of the tool is at `tcp + p - grip`; the bowl's
    // centre is the tool's origin, on its axis.
    let bowl = -tool.grip;
    let place = |p: DVec3| DVec3::new(p.x - bowl.x, p.y - bowl.y, p.z);
    let dip = place(DVec3::new(at.x, at.y, at.z + tank.floor + 0.005 + tool.drop()));
    let rim = at.z + tank.height;
    let lifted = DVec3::new(dip.x, dip.y, rim + 0.03 + tool.drop());
    let over = place(DVec3::new(cup_at.x, cup_at.y, cup_at.z + cup.height + 0.03 + tool.drop()));
    // Tipped by POUR_TILT about X, the bowl's mouth turns towards -Y and its rim swings up
    // beside the hand; put the mouth's centre 4 cm over the cup's centre.
    // The bowl's mouth above its lowest point: the offline scoop's depth and its floor.
    let mouth = water_depth(task).map_or(0.04, |d| crate::offline::SCOOP_DEPTH * d + 0.003);
    let tilt = POUR_TILT.to_radians();
    let rim_below = tool.drop() - mouth;
    let swung = DVec3::new(0.0, rim_below * tilt.sin(), -rim_below * tilt.cos());
    let mouth_at = DVec3::new(cup_at.x, cup_at.y, cup_at.z + cup.height + 0.04);
    let pour = DVec3::new(mouth_at.x - bowl.x, mouth_at.y, mouth_at.z) - swung;
    let tipped =
        euler_of(glam::DQuat::from_rotation_x(tilt) * geometry::rotation_from_euler_degrees(held));
    Some(vec![
        go(lifted, held),
        line(dip, held, 0.05),
        line(lifted, held, 0.05),
        go(over, held),
        line(pour, tipped, 0.1),
    ])
}

/// How deep the task's first material body is, if it has one.
fn water_depth(task: &TaskSpec) -> Option<f64> {
    let b = task.scene.mpm.as_ref()?.bodies.first()?;
    Some(b.hi[2] - b.lo[2])
}

/// Set the stand down clear of the block with its slot along X, then take the phone off
/// the block across its width and lower it, turned on its short edge, into the slot.
fn stand(task: &TaskSpec, tool: &ToolShape) -> Option<Vec<Action>> {
    let phone_at = object_pos(task, "phone")?;
    let phone_yaw = task.scene.objects.iter().find(|o| o.name == "phone")?.euler[2];
    let (phone, _) = asset(task, AssetSpec::phone)?;
    // The slot is at the tool's origin, along the tool's X.
    let slot = DVec3::new(phone_at.x + 0.05, phone_at.y - 0.3, 0.0);
    let place = slot + DVec3::new(tool.grip.x, tool.grip.y, tool.drop() + 0.003);
    let slot_bottom = tool.hi.z - tool.lo.z - 0.02;
    // The phone's length lies along the gripper's X when it is taken across its width;
    // turned a quarter about the world's X, that points down, and the gripper along -Y.
    let across = down(phone_yaw);
    let upright = [135.0, 90.0, 45.0];
    let inside = slot + DVec3::Z * (slot_bottom + phone.length / 2.0 + 0.005);
    Some(vec![
        go(place + DVec3::Z * 0.05, DOWN),
        line(place, DOWN, 0.05),
        Action::Release {},
        line(place + DVec3::Z * 0.1, DOWN, 0.1),
        // Aligned too: it is lowered into the slot.
        Action::Grasp { obj: "phone".into(), euler: across, align: true },
        go(inside + DVec3::Z * 0.06, upright),
        line(inside, upright, 0.03),
        Action::Release {},
        // Straight up along the phone's length, the open fingers either side of its width:
        // drawn off sideways, they knocked it over.
        line(inside + DVec3::Z * 0.1, upright, 0.05),
    ])
}

/// The plan for the gripper alone (the baseline "no tool"): what the task asks done to
/// its object, with the fingers instead of a tool.
pub fn no_tool_plan(task: &TaskSpec) -> Vec<Action> {
    let (centre, top) = target(task);
    let above = DVec3::new(centre.x, centre.y, top + CLEAR);
    let object = metric_object(task).map(str::to_string);
    match (&task.metric, object) {
        // Pick the object up and carry it (the reach cube is beyond the arm: this fails).
        (MetricSpec::Reach { target, .. }, Some(o)) => vec![
            grasp(&o),
            go(DVec3::new(target[0], target[1], 0.15), DOWN),
            line(DVec3::new(target[0], target[1], 0.06), DOWN, 0.05),
            Action::Release {},
        ],
        (MetricSpec::Lift { rise, .. }, Some(o)) => {
            vec![grasp(&o), line(above + DVec3::Z * (rise + 0.05), DOWN, 0.05)]
        }
        (MetricSpec::Height { target, .. }, Some(o)) => {
            vec![grasp(&o), line(DVec3::new(centre.x, centre.y, target + 0.1), DOWN, 0.05)]
        }
        (MetricSpec::Upright { .. }, Some(o)) => vec![
            grasp(&o),
            go(above + DVec3::Z * 0.05, [90.0, 0.0, 0.0]),
            line(above - DVec3::Z * 0.02, [90.0, 0.0, 0.0], 0.03),
            Action::Release {},
        ],
        (MetricSpec::Inside { container }, _) => {
            // Carry the cup over the container and tip it.
            let at = object_pos(task, container).unwrap_or(centre);
            match asset(task, AssetSpec::cup) {
                Some((cup, cup_at)) => {
                    // The lip 3 cm over the container's mouth, just short of its axis.
                    let mouth = asset(task, AssetSpec::bottle).map_or(top, |(b, p)| p.z + b.height);
                    let lip = DVec3::new(at.x, at.y - 0.005, mouth + 0.03);
                    pour_cup(cup_at, &cup, lip)
                }
                None => {
                    let pour = DVec3::new(at.x, at.y - 0.07, top + 0.25);
                    vec![grasp("cup"), go(pour, DOWN), line(pour, [70.0, 0.0, 0.0], 0.1)]
                }
            }
        }
        // Dough and water: the closed fingers into the material and back out.
        _ => vec![go(above, DOWN), stroke(DVec3::new(centre.x, centre.y, 0.01)), stroke(above)],
    }
}
