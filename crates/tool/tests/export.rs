//! A built tool's exports load in the field's own readers: the URDF in `urdf-rs` with the
//! mass, inertia and handle frame it was given, the GLB as two coloured parts.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use geometry::glam::DVec3;
use tool::{BuildOptions, NoMeshSource, ToolDesign};

fn built(name: &str) -> tool::BuiltTool {
    let path = format!("{}/../../assets/tools/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let design = ToolDesign::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap();
    tool::build(&design, &NoMeshSource, &BuildOptions::default()).unwrap()
}

#[test]
fn the_urdf_loads_with_its_mass_inertia_and_handle_frame() {
    let hook = built("hook");
    let mass = 0.05;
    let urdf =
        urdf_rs::read_from_string(&tool::export::urdf(&hook.report, mass, "tool.obj")).unwrap();
    assert_eq!(urdf.name, hook.report.name);
    let names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["tool", "handle"]);
    let link = &urdf.links[0];
    assert!((link.inertial.mass.value - mass).abs() < 1e-12);
    // The mesh's inertia at the build's density, scaled to the mass given.
    let m = &hook.report.mass;
    let scale = mass / m.mass;
    let i = &link.inertial.inertia;
    for (got, want) in [
        (i.ixx, m.inertia[0][0]),
        (i.iyy, m.inertia[1][1]),
        (i.izz, m.inertia[2][2]),
        (i.ixy, m.inertia[0][1]),
        (i.ixz, m.inertia[0][2]),
        (i.iyz, m.inertia[1][2]),
    ] {
        assert!((got - want * scale).abs() <= 1e-6 * (want * scale).abs() + 1e-15, "{got} {want}");
    }
    assert!(i.ixx > 0.0 && i.iyy > 0.0 && i.izz > 0.0);
    let com = DVec3::from(link.inertial.origin.xyz.0);
    assert!((com - m.center_of_mass).length() < 1e-8, "{com}");
    match &link.visual[0].geometry {
        urdf_rs::Geometry::Mesh { filename, .. } => assert_eq!(filename, "tool.obj"),
        other => panic!("{other:?}"),
    }
    assert_eq!(link.collision.len(), 1);
    // The handle frame: fixed to the tool at the grip point, with the tool's axes.
    let joint = &urdf.joints[0];
    assert_eq!((joint.parent.link.as_str(), joint.child.link.as_str()), ("tool", "handle"));
    assert!(matches!(joint.joint_type, urdf_rs::JointType::Fixed));
    let at = DVec3::from(joint.origin.xyz.0);
    assert!((at - hook.grip()).length() < 1e-8, "{at} {}", hook.grip());
    assert_eq!(joint.origin.rpy.0, [0.0; 3]);
}

#[test]
fn a_name_that_is_not_xml_still_gives_a_urdf() {
    let mut hook = built("hook");
    hook.report.name = "a <hook> & \"co\" -- v2".into();
    let urdf = urdf_rs::read_from_string(&tool::export::urdf(&hook.report, 0.1, "t.obj")).unwrap();
    assert_eq!(urdf.name, hook.report.name);
}

#[test]
fn the_glb_has_the_graspable_part_and_the_body_as_two_meshes() {
    let presser = built("presser");
    let glb = tool::export::glb(&presser);
    let back = geometry::io::import(&glb, geometry::io::Format::Glb).unwrap();
    assert_eq!(back.face_count(), presser.mesh.face_count());
    let (grasp, body) = tool::export::split_graspable(&presser);
    assert!(grasp.face_count() > 0 && body.face_count() > 0);
    // Two materials in the document, in the renders' colours.
    let text = String::from_utf8_lossy(&glb);
    assert!(text.contains("\"graspable\"") && text.contains("\"body\""));
}
