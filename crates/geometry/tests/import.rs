//! Importers on real files: a GLB written by hand (Y-up, with a node transform) arrives Z-up.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use geometry::io::{Format, import};
use geometry::topology;

#[test]
fn glb_is_read_with_node_transforms_and_turned_z_up() {
    let bytes = include_bytes!("data/box-y-up.glb");
    let mesh = import(bytes, Format::Glb).unwrap();
    assert_eq!(mesh.face_count(), 12);
    let b = mesh.aabb();
    let e = b.extents();
    // glTF's 0.3 m along +Y (up) becomes Z; its 0.2 m along +Z becomes Y.
    assert!(
        (e.x - 0.1).abs() < 1e-6 && (e.y - 0.2).abs() < 1e-6 && (e.z - 0.3).abs() < 1e-6,
        "{e}"
    );
    // The node's translation of 1 m up lands on +Z.
    assert!((b.center().z - 1.0).abs() < 1e-6, "{:?}", b.center());
    assert!(topology(&mesh).watertight);
    assert!(mesh.signed_volume() > 0.0, "the turn keeps faces outward");
}

#[test]
fn truncated_glb_is_an_error() {
    let bytes = include_bytes!("data/box-y-up.glb");
    for cut in [0, 12, 20, bytes.len() / 2, bytes.len() - 4] {
        assert!(import(&bytes[..cut], Format::Glb).is_err(), "cut at {cut}");
    }
}

#[test]
fn glb_with_a_forged_length_is_an_error_not_a_panic() {
    // Found by the mesh_import fuzzer: a header length below the header's own size made
    // gltf subtract past zero.
    let bytes = include_bytes!("data/glb-forged-length.glb");
    let err = import(bytes, Format::Glb).unwrap_err().to_string();
    assert!(err.contains("glb"), "{err}");
}

#[test]
fn glb_with_an_impossible_index_type_is_an_error_not_a_panic() {
    // Found by the mesh_import fuzzer: gltf's reader hits `unreachable!` on float indices.
    let bytes = include_bytes!("data/glb-bad-index-type.glb");
    let err = import(bytes, Format::Glb).unwrap_err().to_string();
    assert!(err.contains("glb"), "{err}");
}

#[test]
fn glb_with_a_dangling_accessor_is_an_error_not_a_panic() {
    // Found by the mesh_import fuzzer: the gltf crate's validator indexes a POSITION
    // accessor that does not exist; the importer now reads the document itself.
    let bytes = include_bytes!("data/glb-dangling-accessor.glb");
    let err = import(bytes, Format::Glb).unwrap_err().to_string();
    assert!(err.contains("glb"), "{err}");
}

#[test]
fn glb_matrix_and_rotation_transforms_apply() {
    // A parent node turned 90 degrees about glTF's Y (up) by a quaternion, and a child with a
    // matrix moving it 0.5 m along its own Z, u32 indices and no scene: the box's X and Z
    // extents swap, which after the Z-up turn are X and Y, and the move lands along +X.
    let mesh = import(include_bytes!("data/box-rotated.glb"), Format::Glb).unwrap();
    let b = mesh.aabb();
    let e = b.extents();
    assert!(
        (e.x - 0.2).abs() < 1e-6 && (e.y - 0.1).abs() < 1e-6 && (e.z - 0.3).abs() < 1e-6,
        "{e}"
    );
    assert!((b.center() - glam::DVec3::new(0.5, 0.0, 0.0)).length() < 1e-6, "{:?}", b.center());
    assert!(mesh.signed_volume() > 0.0);
}

/// A GLB written by `to_glb` is valid glTF 2.0 to the gltf crate (its own document checks,
/// positions read through its accessors, Y-up) and reads back through our importer Z-up,
/// to the f32 the format keeps; each part keeps its name and its colour as a material.
#[test]
fn a_glb_export_is_valid_gltf_and_reads_back_z_up() {
    use geometry::io::{GlbPart, to_glb};
    use geometry::primitives::Primitive;
    let body = Primitive::Cube { size: [0.1, 0.2, 0.3] }.mesh(16);
    let handle = Primitive::Cylinder { radius: 0.01, height: 0.1 }
        .mesh(16)
        .translated(glam::DVec3::new(0.0, 0.0, 0.2));
    let empty = geometry::Mesh::new(Vec::new(), Vec::new());
    let bytes = to_glb(&[
        GlbPart { name: "body", mesh: &body, srgb: [84, 128, 186] },
        GlbPart { name: "graspable", mesh: &handle, srgb: [255, 255, 255] },
        GlbPart { name: "nothing", mesh: &empty, srgb: [0, 0, 0] },
    ]);
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.as_deref().unwrap();
    let names: Vec<&str> = gltf.nodes().filter_map(|n| n.name()).collect();
    assert_eq!(names, ["body", "graspable"], "the empty part is left out");
    let mut triangles = 0;
    for (mesh, source) in gltf.meshes().zip([&body, &handle]) {
        let primitive = mesh.primitives().next().unwrap();
        let reader = primitive.reader(|_| Some(blob));
        let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
        assert_eq!(positions.len(), source.vertices.len());
        // Y-up: our Z is glTF's Y, our Y is glTF's -Z.
        let v = source.vertices[0];
        let p = positions[0];
        assert!((f64::from(p[1]) - v.z).abs() < 1e-6 && (f64::from(p[2]) + v.y).abs() < 1e-6);
        triangles += reader.read_indices().unwrap().into_u32().count() / 3;
    }
    assert_eq!(triangles, body.face_count() + handle.face_count());
    let white = gltf.materials().nth(1).unwrap().pbr_metallic_roughness().base_color_factor();
    assert_eq!(white, [1.0, 1.0, 1.0, 1.0]);
    let back = import(&bytes, Format::Glb).unwrap();
    assert_eq!(back.face_count(), body.face_count() + handle.face_count());
    let (a, b) = (back.aabb(), body.aabb().union(&handle.aabb()));
    assert!((a.min - b.min).length() < 1e-6 && (a.max - b.max).length() < 1e-6, "{a:?} {b:?}");
    let alone = to_glb(&[GlbPart { name: "body", mesh: &body, srgb: [0; 3] }]);
    let back = import(&alone, Format::Glb).unwrap();
    assert!(topology(&back).watertight && back.signed_volume() > 0.0, "faces stay outward");
}
