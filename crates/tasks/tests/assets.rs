//! The benchmark assets at the API boundary: every one is a clean closed solid near its
//! exact volume, containers hold what their tasks pour into them, the bowl knows its inner
//! surface, the piggy bank has its slot and is too wide to grip, bad dimensions are refused
//! by field and rule, and the same dimensions give the same bytes.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::f64::consts::PI;

use geometry::glam::DVec3;
use geometry::{Mesh, folded_edges, topology, wall_thickness};
use tasks::assets::{
    Asset, AssetSpec, BlockDims, BottleDims, BowlDims, Cavity, CupDims, MAX_FACES, PhoneDims,
    PiggyBankDims, Rule, TankDims, bottle, bowl, cup, piggy_bank, tank,
};

/// fill_bottle's water: 9600 particles of 4 mm.
const FILL_WATER: f64 = 9600.0 * 0.004 * 0.004 * 0.004;
/// transport_water's water: 4320 particles of 8 mm.
const TRANSPORT_WATER: f64 = 4320.0 * 0.008 * 0.008 * 0.008;
/// How far from the cavity a contact still counts as touching the inner surface.
const CONTACT_TOLERANCE: f64 = 0.001;

fn assert_clean_solid(name: &str, mesh: &Mesh) {
    let t = topology(mesh);
    assert!(t.watertight && t.manifold, "{name}: {t:?}");
    assert_eq!(t.components, 1, "{name}: {t:?}");
    assert!(mesh.signed_volume() > 0.0, "{name} is wound inward");
    assert!(mesh.face_count() <= MAX_FACES, "{name}: {} faces", mesh.face_count());
    assert_eq!(folded_edges(mesh), 0, "{name} has folded triangles");
}

/// Relative error of the mesh's volume against the asset's exact one.
fn volume_error(a: &Asset) -> f64 {
    (a.mesh.signed_volume() - a.volume) / a.volume
}

#[test]
fn every_default_asset_is_a_clean_solid_near_its_exact_volume() {
    for spec in AssetSpec::all_defaults() {
        let a = spec.build().unwrap();
        assert_clean_solid(a.name, &a.mesh);
        let e = volume_error(&a);
        eprintln!(
            "{:<10} {:>5} faces  exact {:.4e} m^3  mesh {:+.3} %  cavity {}",
            a.name,
            a.mesh.face_count(),
            a.volume,
            100.0 * e,
            a.cavity.as_ref().map_or("-".into(), |c| format!("{:.4e} m^3", c.volume())),
        );
        assert!(e.abs() < 0.01, "{}: mesh volume off by {:.2} %", a.name, 100.0 * e);
        // Origin at the bottom centre.
        let b = a.mesh.aabb();
        assert!(b.min.z.abs() < 1e-9, "{}: bottom at {}", a.name, b.min.z);
        let off_centre = (b.min.y + b.max.y).abs() / 2.0;
        assert!(off_centre < 1e-3, "{}: off centre by {off_centre}", a.name);
    }
}

#[test]
fn valid_non_default_dimensions_build_clean_solids() {
    let cases = [
        AssetSpec::Cup(CupDims { outer_radius: 0.05, height: 0.08, wall: 0.006, bottom: 0.01 }),
        AssetSpec::Bowl(BowlDims {
            rim_radius: 0.06,
            height: 0.04,
            base_radius: 0.025,
            wall: 0.003,
            bottom: 0.004,
            lip_width: 0.008,
            lip_thickness: 0.005,
        }),
        AssetSpec::Bottle(BottleDims { shoulder_height: 0.002, ..BottleDims::default() }),
        AssetSpec::Bottle(BottleDims { shoulder_height: 0.15, ..BottleDims::default() }),
        AssetSpec::Tank(TankDims { length: 0.1, width: 0.3, ..TankDims::default() }),
        AssetSpec::Phone(PhoneDims { edge_radius: 0.004, ..PhoneDims::default() }),
        AssetSpec::PiggyBank(PiggyBankDims { slot_length: 0.045, ..PiggyBankDims::default() }),
        AssetSpec::Block(BlockDims { length: 0.2, width: 0.01, height: 0.3 }),
    ];
    for spec in cases {
        let a = spec.build().unwrap();
        assert_clean_solid(&format!("{spec:?}"), &a.mesh);
        let e = volume_error(&a);
        assert!(e.abs() < 0.01, "{spec:?}: mesh volume off by {:.2} %", 100.0 * e);
    }
}

/// The cavity fills the container's outer envelope (its outside, closed across the mouth)
/// less the solid: `envelope - volume`, the envelope in closed form.
#[test]
fn cavities_match_their_closed_forms() {
    let c = CupDims::default();
    let ri = c.outer_radius - c.wall;
    let cavity = cup(&c).unwrap().cavity.unwrap();
    assert_close("cup cavity", cavity.volume(), PI * ri * ri * (c.height - c.bottom), 1e-12);
    let envelope = PI * c.outer_radius.powi(2) * c.height;
    assert_close("cup envelope", envelope - cup(&c).unwrap().volume, cavity.volume(), 1e-12);

    // The bowl's cavity is an ellipse of revolution (semi-axes a, b from the base's edge r0)
    // under a cylinder inside the lip; its profile samples the ellipse.
    let d = BowlDims::default();
    let (r0, mouth) = (d.base_radius, d.rim_radius - d.lip_width - d.wall);
    let (a, b) = (mouth - r0, d.height - d.lip_thickness - d.bottom);
    let exact = PI * b * (r0 * r0 + PI * r0 * a / 2.0 + 2.0 * a * a / 3.0)
        + PI * mouth * mouth * d.lip_thickness;
    let asset = bowl(&d).unwrap();
    let cavity = asset.cavity.as_ref().unwrap();
    assert_close("bowl cavity", cavity.volume(), exact, 0.005);
    assert_close("bowl cavity (closed form)", d.cavity_volume(), exact, 1e-12);
    let (a, b) = (d.rim_radius - d.lip_width - r0, d.height - d.lip_thickness);
    let envelope = PI * b * (r0 * r0 + PI * r0 * a / 2.0 + 2.0 * a * a / 3.0)
        + PI * d.rim_radius.powi(2) * d.lip_thickness;
    assert_close("bowl envelope", envelope - asset.volume, exact, 1e-12);

    // The bottle's envelope: body cylinder, shoulder frustum, neck cylinder.
    let d = BottleDims::default();
    let body = d.height - d.shoulder_height - d.neck_height;
    let envelope = PI * d.body_radius.powi(2) * body
        + PI * d.shoulder_height / 3.0
            * (d.body_radius.powi(2) + d.body_radius * d.neck_radius + d.neck_radius.powi(2))
        + PI * d.neck_radius.powi(2) * d.neck_height;
    let asset = bottle(&d).unwrap();
    let cavity = asset.cavity.as_ref().unwrap();
    assert_close("bottle cavity", cavity.volume(), envelope - asset.volume, 1e-9);

    let d = TankDims::default();
    let inner = (d.length - 2.0 * d.wall) * (d.width - 2.0 * d.wall) * (d.height - d.floor);
    let asset = tank(&d).unwrap();
    assert_close("tank cavity", asset.cavity.as_ref().unwrap().volume(), inner, 1e-12);
    assert_close("tank", asset.volume, d.length * d.width * d.height - inner, 1e-12);
}

fn assert_close(what: &str, got: f64, want: f64, relative: f64) {
    let e = (got - want).abs() / want.abs();
    assert!(e <= relative, "{what}: {got:.6e} vs {want:.6e} ({:.3} %)", 100.0 * e);
}

/// Cell centres of a `spacing` lattice whose whole cell lies in the cavity: how a scene
/// would fill it with particles.
fn lattice_count(cavity: &Cavity, spacing: f64) -> usize {
    let b = cavity.aabb();
    let n = (b.extents() / spacing).floor();
    let mut count = 0;
    for k in 0..n.z as usize {
        for j in 0..n.y as usize {
            for i in 0..n.x as usize {
                let p = b.min + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * spacing;
                let h = spacing / 2.0;
                let corners = [-h, h].into_iter().flat_map(|x| {
                    [-h, h]
                        .into_iter()
                        .flat_map(move |y| [-h, h].into_iter().map(move |z| DVec3::new(x, y, z)))
                });
                if corners.into_iter().all(|c| cavity.contains(p + c * 0.999)) {
                    count += 1;
                }
            }
        }
    }
    count
}

#[test]
fn the_cup_holds_fill_bottles_water_with_room_to_spare() {
    let cavity = cup(&CupDims::default()).unwrap().cavity.unwrap();
    let ratio = cavity.volume() / FILL_WATER;
    let cells = lattice_count(&cavity, 0.004);
    eprintln!(
        "cup: {:.3} L for {:.3} L of water ({ratio:.2}x), {cells} cells",
        cavity.volume() * 1e3,
        FILL_WATER * 1e3
    );
    assert!(ratio > 1.2, "the cup holds only {ratio:.2} times the water");
    assert!(cells >= 9600 + 480, "a 4 mm lattice puts only {cells} particles in the cup");
    // And it is narrow enough for the Panda's 0.08 m opening.
    let width = cup(&CupDims::default()).unwrap().mesh.aabb().extents();
    assert!(width.x < 0.078 && width.y < 0.078, "{width}");
}

#[test]
fn the_cup_collides_as_its_floor_and_flat_wall_pieces_with_its_inside_open() {
    let d = CupDims::default();
    let asset = cup(&d).unwrap();
    assert_eq!(asset.hulls.len(), 24, "16 wall wedges and the floor in 8 sectors");
    let pieces: f64 = asset.hulls.iter().map(Mesh::volume).sum();
    // Inscribed 16-gons: within 2 % of the radius, so about 4 % of the volume.
    let ratio = pieces / asset.volume;
    assert!((0.94..1.0).contains(&ratio), "pieces hold {ratio:.3} of the cup's volume");
    let inside = |p: DVec3| geometry::in_convex_pieces(&asset.hulls, p);
    // Open inside, solid in the wall and the floor.
    for z in [d.bottom + 0.002, d.height / 2.0, d.height - 0.002] {
        assert!(!inside(DVec3::new(0.0, 0.0, z)), "the cavity is filled at z {z}");
        assert!(!inside(DVec3::new(d.inner_radius() - 0.002, 0.0, z)), "at z {z}");
        let r = d.outer_radius - d.wall / 2.0;
        for k in 0..8 {
            let a = k as f64 * PI / 4.0 + 0.1;
            assert!(inside(DVec3::new(r * a.cos(), r * a.sin(), z)), "the wall at {a}, {z}");
        }
    }
    assert!(inside(DVec3::new(0.01, 0.0, d.bottom / 2.0)), "the floor");
}

#[test]
fn the_bottle_has_a_narrow_neck_and_holds_the_cups_water() {
    let (c, d) = (CupDims::default(), BottleDims::default());
    assert!(
        d.mouth_radius() + 0.02 < c.outer_radius - c.wall,
        "mouth {} vs cup's inner radius {}",
        d.mouth_radius(),
        c.outer_radius - c.wall
    );
    assert!(d.neck_radius < c.outer_radius - c.wall - 0.02);
    let asset = bottle(&d).unwrap();
    let cavity = asset.cavity.as_ref().unwrap();
    assert!(cavity.volume() > FILL_WATER * 1.2, "{}", cavity.volume());
    // Open at the top: just under the mouth is cavity, beside it is neck wall or air.
    assert!(cavity.contains(DVec3::new(0.0, 0.0, d.height - 0.001)));
    assert!(!cavity.contains(DVec3::new(d.neck_radius - d.wall / 2.0, 0.0, d.height - 0.01)));
    let b = asset.mesh.aabb();
    assert!((b.max.z - d.height).abs() < 1e-12);
    assert!(
        winding_number(
            &asset.mesh,
            DVec3::new(d.mouth_radius() + d.wall / 2.0, 0.0, d.height - 0.01)
        ) > 0.5
    );
}

#[test]
fn the_tank_holds_transport_waters_box_standing_on_the_ground() {
    let asset = tank(&TankDims::default()).unwrap();
    let cavity = asset.cavity.as_ref().unwrap();
    assert!(cavity.volume() > TRANSPORT_WATER * 1.5);
    let at = DVec3::new(0.4, 0.2, 0.0);
    let (lo, hi) = (DVec3::new(0.29, 0.12, 0.04), DVec3::new(0.51, 0.28, 0.10));
    for i in 0..8 {
        let corner = DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z + 1e-9 } else { hi.z },
        );
        assert!(cavity.contains(corner - at), "water corner {corner} outside the tank");
    }
    // Its box is centred where the reference puts the tank.
    let centre = asset.mesh.aabb().center() + at;
    assert!((centre - DVec3::new(0.4, 0.2, 0.07)).length() < 1e-9, "{centre}");
}

#[test]
fn the_bowl_knows_its_inner_surface() {
    let d = BowlDims::default();
    let asset = bowl(&d).unwrap();
    let inner = |p: DVec3| asset.is_inner_surface(p, CONTACT_TOLERANCE);
    let mouth = d.rim_radius - d.lip_width - d.wall;
    // Inside: the floor's centre, the inner wall just under the lip, the lip's inner edge.
    assert!(inner(DVec3::new(0.0, 0.0, d.bottom)));
    assert!(inner(DVec3::new(0.0, mouth, d.height - d.lip_thickness / 2.0)));
    assert!(inner(DVec3::new(-mouth, 0.0, d.height)));
    // Outside: the base, the outer wall half way up, the lip's edge, underside and top.
    let wall_at = |z: f64| {
        // The outer quarter ellipse at height z.
        let (a, b) = (d.rim_radius - d.lip_width - d.base_radius, d.height - d.lip_thickness);
        d.base_radius + a * (1.0 - (1.0 - z / b).powi(2)).sqrt()
    };
    assert!(!inner(DVec3::new(0.0, 0.0, 0.0)));
    assert!(!inner(DVec3::new(wall_at(0.04), 0.0, 0.04)));
    assert!(!inner(DVec3::new(0.0, -wall_at(0.07), 0.07)));
    assert!(!inner(DVec3::new(d.rim_radius, 0.0, d.height - d.lip_thickness / 2.0)));
    assert!(!inner(DVec3::new(d.rim_radius - d.lip_width / 2.0, 0.0, d.height - d.lip_thickness)));
    assert!(!inner(DVec3::new(0.0, d.rim_radius - 0.003, d.height)));
    // The lip's underside is where a tool lifts it: it overhangs the wall.
    assert!(wall_at(d.height - d.lip_thickness - 0.01) < d.rim_radius - d.lip_width);

    // Labelled triangles face the cavity (up or towards the axis); none faces away.
    let labels = asset.inner_faces(CONTACT_TOLERANCE);
    let mut area = 0.0;
    for (t, &is_inner) in labels.iter().enumerate() {
        let [a, b, c] = asset.mesh.triangle(t);
        let n = (b - a).cross(c - a);
        let centroid = (a + b + c) / 3.0;
        let radial = centroid.truncate().extend(0.0).normalize_or_zero();
        let outward = n.normalize().dot(radial);
        if is_inner {
            area += n.length() / 2.0;
            assert!(outward < 0.05, "inner face {t} faces outward ({outward})");
        }
    }
    assert!(labels.iter().any(|&l| !l));
    let outer_faces = labels
        .iter()
        .enumerate()
        .filter(|&(t, _)| {
            let [a, b, c] = asset.mesh.triangle(t);
            let radial = ((a + b + c) / 3.0).truncate().extend(0.0).normalize_or_zero();
            (b - a).cross(c - a).normalize().dot(radial) > 0.5
        })
        .collect::<Vec<_>>();
    assert!(!outer_faces.is_empty());
    assert!(outer_faces.iter().all(|&(_, &l)| !l), "an outward face is labelled inner");
    assert!(area > PI * d.base_radius.powi(2) * 2.0, "inner area {area}");
}

/// The generalised winding number of a closed mesh about `p`: 1 inside, 0 outside.
fn winding_number(mesh: &Mesh, p: DVec3) -> f64 {
    let mut omega = 0.0;
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle(t).map(|v| v - p);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
        omega += 2.0 * num.atan2(den);
    }
    omega / (4.0 * PI)
}

#[test]
fn the_piggy_bank_is_too_wide_to_grip_and_has_a_coin_slot_into_a_hollow() {
    let d = PiggyBankDims::default();
    let asset = piggy_bank(&d).unwrap();
    let mesh = &asset.mesh;
    // Wider than 0.09 m along every horizontal direction, at the base and at the belly.
    for z in [0.002, d.base_below_centre, 0.08] {
        let band: Vec<DVec3> =
            mesh.vertices.iter().copied().filter(|v| (v.z - z).abs() < 0.004).collect();
        for k in 0..18 {
            let dir = DVec3::new(
                (k as f64 * 10f64.to_radians()).cos(),
                (k as f64 * 10f64.to_radians()).sin(),
                0.0,
            );
            let (lo, hi) = band
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v.dot(dir)), hi.max(v.dot(dir))));
            assert!(hi - lo > 0.09, "only {:.3} m across at z {z} along {dir}", hi - lo);
        }
    }
    let size = mesh.aabb().extents();
    assert!(size.x > 0.09 && size.y > 0.09, "{size}");
    assert!((size.z - d.height).abs() < 0.002, "{size}");
    // The slot: open down its middle, solid on both sides of it and under it.
    let slot = d.slot();
    let inside = |p: DVec3| winding_number(mesh, p) > 0.5;
    for x in [-0.015, 0.0, 0.015] {
        for z in [slot.min.z + 0.004, slot.min.z + 0.015] {
            assert!(!inside(DVec3::new(x, 0.0, z)), "the slot is filled at x {x}, z {z}");
            let beside = slot.max.y + 0.004;
            assert!(inside(DVec3::new(x, beside, z)), "no wall beside the slot at x {x}, z {z}");
            assert!(inside(DVec3::new(x, -beside, z)), "no wall beside the slot at x {x}, z {z}");
        }
    }
    // Under the slot, the hollow: open beneath the slot and beside it, under the slot's
    // edges (where a key turned across the slot catches), floored and walled.
    let chamber = d.chamber();
    for p in [
        DVec3::new(0.0, 0.0, chamber.max.z - 0.005),
        DVec3::new(0.0, chamber.max.y - 0.004, chamber.max.z - 0.003),
        DVec3::new(chamber.min.x + 0.004, 0.0, chamber.min.z + 0.004),
    ] {
        assert!(!inside(p), "the hollow is filled at {p}");
    }
    assert!(inside(DVec3::new(0.0, 0.0, chamber.min.z - 0.005)), "the hollow has no floor");
    assert!(inside(DVec3::new(0.0, chamber.max.y + 0.003, chamber.max.z - 0.01)));
    assert!(inside(DVec3::new(chamber.max.x + 0.003, 0.0, chamber.max.z - 0.01)));
    // Beyond the slot's ends the back is whole.
    assert!(inside(DVec3::new(slot.max.x + 0.004, 0.0, slot.min.z + 0.01)));
    // The snout stands out at +X.
    let snout = DVec3::new(d.length / 2.0 + d.snout_length / 2.0, 0.0, d.base_below_centre);
    assert!(inside(snout));

    // Its collision pieces are convex, leave the slot and the hollow open (a decomposition
    // of the mesh fills both), and cover the solid.
    assert!(!asset.hulls.is_empty());
    let in_hulls = |p: DVec3| geometry::in_convex_pieces(&asset.hulls, p);
    let beside = slot.max.y + 0.004;
    for p in [
        DVec3::new(0.0, 0.0, slot.min.z + 0.01),
        DVec3::new(0.01, 0.0, slot.max.z - 0.002),
        DVec3::new(0.0, 0.0, chamber.max.z - 0.005),
        DVec3::new(0.0, chamber.max.y - 0.004, chamber.max.z - 0.003),
    ] {
        assert!(!in_hulls(p), "a collision piece fills {p}");
    }
    for p in [
        DVec3::new(0.0, beside, slot.min.z + 0.01),
        DVec3::new(0.0, -beside, slot.min.z + 0.01),
        DVec3::new(slot.max.x + 0.004, 0.0, slot.min.z + 0.01),
        DVec3::new(0.0, 0.0, chamber.min.z - 0.005),
        DVec3::new(0.0, 0.0, 0.01),
        snout,
    ] {
        assert!(in_hulls(p), "no collision piece covers {p}");
    }
}

#[test]
fn container_walls_are_as_thick_as_asked() {
    let c = CupDims::default();
    let d = BowlDims::default();
    let b = BottleDims::default();
    let t = TankDims::default();
    let cases = [
        ("cup", cup(&c).unwrap().mesh, c.wall),
        ("bowl", bowl(&d).unwrap().mesh, d.wall),
        ("bottle", bottle(&b).unwrap().mesh, b.wall),
        ("tank", tank(&t).unwrap().mesh, t.wall),
    ];
    for (name, mesh, wall) in cases {
        let thinnest = wall_thickness(&mesh).unwrap();
        eprintln!("{name}: wall {thinnest:.4} m (asked {wall})");
        assert!(thinnest > 0.8 * wall && thinnest < 1.5 * wall, "{name}: {thinnest} vs {wall}");
    }
}

/// One bad dimension: building fails naming the field and the rule, and so does validate.
fn check(spec: AssetSpec, field: &str, rule: Rule) {
    let err = spec.build().unwrap_err();
    assert_eq!((err.field(), err.rule()), (field, rule), "{spec:?}: {err}");
    assert_eq!(spec.validate().unwrap_err().to_string(), err.to_string());
    let message = err.to_string();
    assert!(message.contains(field) && message.contains(&rule.to_string()), "{message}");
}

#[test]
fn bad_dimensions_are_refused_by_field_and_rule() {
    use AssetSpec as S;
    let cup = |f: fn(&mut CupDims)| S::Cup(with(f));
    let bowl = |f: fn(&mut BowlDims)| S::Bowl(with(f));
    let bottle = |f: fn(&mut BottleDims)| S::Bottle(with(f));
    let tank = |f: fn(&mut TankDims)| S::Tank(with(f));
    let piggy = |f: fn(&mut PiggyBankDims)| S::PiggyBank(with(f));
    let phone = |f: fn(&mut PhoneDims)| S::Phone(with(f));
    let block = |f: fn(&mut BlockDims)| S::Block(with(f));
    let cases = [
        (cup(|d| d.outer_radius = -0.01), "outer_radius", Rule::Positive),
        (cup(|d| d.height = f64::NAN), "height", Rule::Positive),
        (cup(|d| d.wall = 0.04), "wall", Rule::LessThan("outer_radius")),
        (cup(|d| d.bottom = 0.3), "bottom", Rule::LessThan("height")),
        (bowl(|d| d.lip_width = 0.2), "lip_width", Rule::LessThan("rim_radius")),
        (bowl(|d| d.base_radius = 0.095), "base_radius", Rule::LessThan("rim_radius - lip_width")),
        (bowl(|d| d.wall = 0.05), "wall", Rule::LessThan("rim_radius - lip_width - base_radius")),
        (bowl(|d| d.lip_thickness = 0.1), "lip_thickness", Rule::LessThan("height")),
        (bowl(|d| d.bottom = 0.085), "bottom", Rule::LessThan("height - lip_thickness")),
        (bowl(|d| d.height = 0.0), "height", Rule::Positive),
        (bottle(|d| d.neck_radius = 0.05), "neck_radius", Rule::LessThan("body_radius")),
        (bottle(|d| d.wall = 0.012), "wall", Rule::LessThan("neck_radius")),
        (bottle(|d| d.neck_height = 0.002), "wall", Rule::LessThan("neck_height")),
        (
            bottle(|d| d.height = 0.09),
            "height",
            Rule::GreaterThan("shoulder_height + neck_height + bottom + wall"),
        ),
        (bottle(|d| d.shoulder_height = 0.0), "shoulder_height", Rule::Positive),
        (tank(|d| d.wall = 0.12), "wall", Rule::LessThan("min(length, width) / 2")),
        (tank(|d| d.floor = 0.14), "floor", Rule::LessThan("height")),
        (tank(|d| d.length = f64::INFINITY), "length", Rule::Positive),
        (piggy(|d| d.slot_width = 0.06), "slot_width", Rule::LessThan("width / 2")),
        (
            piggy(|d| d.slot_width = 0.001),
            "slot_width",
            Rule::GreaterThan("3 cells of the csg lattice"),
        ),
        (piggy(|d| d.slot_length = 0.08), "slot_length", Rule::LessThan("length / 2")),
        (piggy(|d| d.slot_depth = 0.07), "slot_depth", Rule::LessThan("height / 2")),
        (piggy(|d| d.base_below_centre = 0.07), "base_below_centre", Rule::LessThan("height / 2")),
        (
            piggy(|d| d.snout_radius = 0.035),
            "snout_radius",
            Rule::LessThan("min(width / 2, height - base_below_centre) / 2"),
        ),
        (
            piggy(|d| {
                d.snout_radius = 0.02;
                d.base_below_centre = 0.015;
            }),
            "snout_radius",
            Rule::LessThan("base_below_centre"),
        ),
        (piggy(|d| d.snout_length = -1.0), "snout_length", Rule::Positive),
        (
            phone(|d| d.corner_radius = 0.04),
            "corner_radius",
            Rule::LessThan("min(length, width) / 2"),
        ),
        (phone(|d| d.edge_radius = 0.005), "edge_radius", Rule::AtMost("thickness / 2")),
        (
            phone(|d| {
                d.edge_radius = 0.004;
                d.corner_radius = 0.003;
            }),
            "edge_radius",
            Rule::LessThan("corner_radius"),
        ),
        (block(|d| d.height = 0.0), "height", Rule::Positive),
        (block(|d| d.width = -0.25), "width", Rule::Positive),
    ];
    for (spec, field, rule) in cases {
        check(spec, field, rule);
    }
}

fn with<T: Default>(f: fn(&mut T)) -> T {
    let mut d = T::default();
    f(&mut d);
    d
}

#[test]
fn the_same_dimensions_give_the_same_bytes() {
    for spec in AssetSpec::all_defaults() {
        let (a, b) = (spec.build().unwrap(), spec.build().unwrap());
        assert_eq!(geometry::io::to_stl(&a.mesh), geometry::io::to_stl(&b.mesh), "{spec:?}");
        assert_eq!(a, b);
    }
}

#[test]
fn task_files_name_assets_by_kind_with_defaults_for_missing_fields() {
    let spec: AssetSpec = serde_json::from_str(r#"{"kind": "cup", "height": 0.15}"#).unwrap();
    assert_eq!(spec, AssetSpec::Cup(CupDims { height: 0.15, ..CupDims::default() }));
    let spec: AssetSpec = serde_json::from_str(r#"{"kind": "piggy_bank"}"#).unwrap();
    assert_eq!(spec, AssetSpec::PiggyBank(PiggyBankDims::default()));
    for spec in AssetSpec::all_defaults() {
        let json = serde_json::to_string(&spec).unwrap();
        assert_eq!(serde_json::from_str::<AssetSpec>(&json).unwrap(), spec, "{json}");
    }
    let err = serde_json::from_str::<AssetSpec>(r#"{"kind": "cup", "radius": 0.1}"#).unwrap_err();
    assert!(err.to_string().contains("radius"), "{err}");
    let err = serde_json::from_str::<AssetSpec>(r#"{"kind": "vase"}"#).unwrap_err();
    assert!(err.to_string().contains("vase"), "{err}");
}

#[test]
fn assets_survive_an_stl_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for spec in AssetSpec::all_defaults() {
        let a = spec.build().unwrap();
        let path = dir.path().join(format!("{}.stl", a.name));
        geometry::io::save(&a.mesh, &path).unwrap();
        let back = geometry::io::load(&path).unwrap().welded(1e-7);
        assert_clean_solid(a.name, &back);
        assert_eq!(back.face_count(), a.mesh.face_count(), "{}", a.name);
        assert_close(a.name, back.volume(), a.mesh.volume(), 1e-4);
    }
}

/// The cup stands flat on the ground. Its floor was one 16-sided piece, and parry's
/// contacts take only a face's first four corners: held up on one side, the cup stood
/// 5 degrees tilted with its far side 3 mm in the ground (its floor alone, 37 degrees).
#[test]
fn the_cup_stands_flat_on_the_ground() {
    let d = CupDims::default();
    let asset = cup(&d).unwrap();
    let scene: sim::SceneSpec = serde_json::from_value(serde_json::json!({
        "objects": [{ "name": "cup", "shape": { "kind": "mesh", "mesh": "cup" }, "pos": [0.0, 0.0, 0.0], "mass": 0.3 }]
    }))
    .unwrap();
    let object = sim::SceneMesh { mesh: asset.mesh.clone(), hulls: asset.hulls.clone() };
    let mut world = sim::World::with_meshes(&scene, &|_| Some(object.clone())).unwrap();
    for _ in 0..250 {
        world.step();
    }
    let pose = world.object_pose("cup").unwrap();
    let tilt = (pose.matrix3 * DVec3::Z).z.clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!("the cup at {:?}, tilted {tilt:.3} degrees", pose.translation);
    assert!(tilt < 0.5, "the cup stands {tilt} degrees tilted");
    assert!(pose.translation.z.abs() < 5e-4, "the cup sank to {:?}", pose.translation);
}

#[test]
fn a_cached_asset_is_the_one_a_fresh_build_makes_and_is_built_once() {
    let spec = AssetSpec::Bowl(BowlDims::default());
    let first = spec.build_cached().unwrap();
    let again = spec.build_cached().unwrap();
    assert!(std::sync::Arc::ptr_eq(&first, &again), "the second call built it again");
    assert_eq!(*first, spec.build().unwrap());
    // Other dimensions are another asset.
    let wider = AssetSpec::Bowl(BowlDims {
        rim_radius: BowlDims::default().rim_radius * 1.1,
        ..BowlDims::default()
    });
    assert_ne!(wider.build_cached().unwrap().mesh, first.mesh);
}
