//! The offline text-to-3D shapes and the retrieval library: every shape and every library
//! tool builds closed and in one piece, a prompt's noun picks its shape (and a prompt
//! without one says so), and BM25 picks the everyday tool a person would for each task.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use designers::shapes::{Shape, choose, mesh_of};
use tool::{BuildOptions, NoMeshSource};

#[test]
fn every_offline_shape_builds_closed_in_one_piece_and_aligned() {
    for shape in [
        Shape::Funnel,
        Shape::Bowl,
        Shape::Ladle,
        Shape::Plate,
        Shape::Disc,
        Shape::Hook,
        Shape::Blade,
        Shape::Fork,
        Shape::Ring,
        Shape::Cone,
        Shape::Mould,
        Shape::Cup,
        Shape::Rod,
        Shape::Stand,
        Shape::Block,
    ] {
        let mesh = mesh_of(shape).unwrap();
        let t = geometry::topology(&mesh);
        assert!(t.watertight && t.components == 1, "{shape:?}: {t:?}");
        let e = mesh.aabb().extents();
        assert!(e.x >= e.y && e.y >= e.z, "{shape:?} is aligned: {e}");
    }
}

#[test]
fn the_first_shape_noun_of_a_prompt_picks_the_shape() {
    let c = choose("A wide FUNNEL with a spoon-like lip");
    assert_eq!((c.shape, c.word.as_deref()), (Shape::Funnel, Some("funnel")));
    assert_eq!(choose("two forks").shape, Shape::Fork);
    assert_eq!(choose("a set of boxes").shape, Shape::Mould);
    let none = choose("a tool for flatten the dough");
    assert_eq!((none.shape, none.word.clone()), (Shape::Block, None));
    assert!(none.describe().contains("no shape noun"), "{}", none.describe());
}

#[test]
fn every_library_tool_builds_in_one_piece_with_a_handle_the_gripper_fits() {
    let lib = designers::retrieval::library();
    assert_eq!(lib.len(), 11);
    for t in &lib {
        let built = tool::build(&t.tool, &NoMeshSource, &BuildOptions::default()).unwrap();
        assert!(built.report.problems().is_empty(), "{}: {:?}", t.name, built.report.problems());
        let grasp = designers::grasp_hint(&t.tool).unwrap();
        assert!(grasp.diameter < designers::offline::GRIPPER_OPENING, "{}", t.name);
    }
}

#[test]
fn bm25_picks_the_tool_a_person_would_for_each_task() {
    for (task, expected) in [
        ("fill_bottle", "funnel"),
        ("cut_dough", "knife"),
        ("flatten_dough", "rolling pin"),
        ("reach", "hook"),
        ("transport_water", "ladle"),
    ] {
        let spec = tasks::TaskSpec::builtin(task).unwrap();
        let (picked, score) = designers::retrieval::retrieve(&spec);
        assert_eq!(picked.name, expected, "{task} (BM25 {score:.2})");
        assert!(score > 0.0);
        assert_eq!(picked.tool.placement.pos, spec.tool.spawn);
    }
    // A query that shares no word with any description scores zero everywhere.
    let docs: Vec<String> =
        designers::retrieval::library().iter().map(|t| t.description.to_string()).collect();
    assert!(designers::retrieval::bm25(&docs, "zebra quasar").iter().all(|&s| s == 0.0));
}

#[test]
fn every_offline_shape_builds_in_one_piece_as_a_mesh_part_on_a_handle_with_a_stem() {
    let source = designers::shapes::OfflineShapes::default();
    for word in [
        "funnel", "bowl", "ladle", "plate", "disc", "hook", "blade", "fork", "ring", "cone",
        "mould", "cup", "rod", "stand", "thing",
    ] {
        let design = serde_json::json!({
            "name": "generated on a handle",
            "parts": [
                { "name": "handle", "geom": "cylinder", "parameters": [0.015, 0.1], "is_graspable": true },
                { "name": "stem", "geom": "cylinder", "parameters": [0.006, 0.15] },
                { "name": "g", "geom": "mesh", "parameters": [0.15, 0.08, 0.05], "prompt": format!("a {word}") },
            ],
            "assembly": { "root": { "attach": {
                "base": { "rotate": { "euler": [0, 90, 0], "of": { "ref": "handle" } } },
                "part": { "union": [{ "ref": "g" }, { "rotate": { "euler": [0, 90, 0], "of": { "ref": "stem" } } }] },
                "face": "+x", "gap": -0.002,
            } } },
        });
        let design = tool::ToolDesign::from_json(&design.to_string()).unwrap();
        let library = tool::MeshLibrary::resolve(&design, &source).unwrap();
        let built = tool::build(&design, &library, &BuildOptions::default()).unwrap();
        // What matters to print and simulate it: closed, manifold, one piece. A generated
        // shape's sharp rims may leave a few folded edges after simplification (reported,
        // as for any imported mesh).
        let t = &built.report.topology;
        assert!(t.watertight && t.manifold && t.components == 1, "{word}: {t:?}");
        assert!(built.report.folded_edges <= 8, "{word}: {:?}", built.report.problems());
    }
    assert_eq!(source.choices().len(), 15);
}
