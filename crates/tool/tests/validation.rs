//! Bad designs get one clear error each, naming the JSON path and the rule; nothing panics.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use serde_json::{Value, json};
use tool::ToolDesign;

fn valid() -> Value {
    json!({
        "name": "presser",
        "parts": [
            { "name": "board", "geom": "cube", "parameters": [0.12, 0.12, 0.01] },
            { "name": "handle", "geom": "cylinder", "parameters": [0.015, 0.08], "is_graspable": true }
        ],
        "assembly": {
            "root": { "attach": { "base": { "ref": "board" }, "part": { "ref": "handle" }, "face": "+z" } }
        }
    })
}

fn with(f: impl FnOnce(&mut Value)) -> String {
    let mut v = valid();
    f(&mut v);
    v.to_string()
}

fn nested_moves(levels: usize) -> Value {
    let mut node = json!({ "ref": "board" });
    for _ in 0..levels {
        node = json!({ "move": { "offset": [0.0, 0.0, 0.0], "of": node } });
    }
    json!({ "union": [node, { "ref": "handle" }] })
}

/// Parse `text` and expect an error with this path and rule code; a mismatch is described.
fn check(case: &str, text: &str, path: &str, code: &str) -> Option<String> {
    let errors = match ToolDesign::from_json(text) {
        Ok(_) => return Some(format!("{case}: accepted")),
        Err(e) => e,
    };
    let got: Vec<(String, &str)> =
        errors.0.iter().map(|e| (e.path.clone(), e.rule.code())).collect();
    if !got.iter().any(|(p, c)| p == path && *c == code) {
        return Some(format!("{case}: expected {code} at '{path}', got {got:?} ({errors})"));
    }
    // The message names the path so a person (or a model) can find the fix.
    if !errors.to_string().contains(path) {
        return Some(format!("{case}: message lacks the path: {errors}"));
    }
    None
}

#[test]
fn the_valid_design_parses_and_round_trips() {
    let d = ToolDesign::from_json(&valid().to_string()).unwrap();
    assert_eq!(ToolDesign::from_json(&d.to_json()).unwrap(), d);
}

#[test]
fn each_bad_design_gets_its_own_error() {
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("malformed json", "{\"name\": \"x\", \"parts\": [".into(), "parts", "syntax"),
        ("trailing garbage", format!("{} x", valid()), "", "syntax"),
        (
            "NaN literal",
            valid().to_string().replace("0.015", "NaN"),
            "parts[1].parameters[0]",
            "syntax",
        ),
        (
            "unknown part field",
            with(|v| v["parts"][0]["colour"] = json!("red")),
            "parts[0].colour",
            "shape",
        ),
        ("unknown top-level field", with(|v| v["tool"] = json!(1)), "tool", "shape"),
        (
            "missing assembly",
            with(|v| {
                v.as_object_mut().unwrap().remove("assembly");
            }),
            "",
            "shape",
        ),
        (
            "wrong type",
            with(|v| v["parts"][0]["parameters"] = json!("big")),
            "parts[0].parameters",
            "shape",
        ),
        (
            "unknown geom",
            with(|v| v["parts"][0]["geom"] = json!("pyramid")),
            "parts[0].geom",
            "shape",
        ),
        (
            "unknown face",
            with(|v| v["assembly"]["root"]["attach"]["face"] = json!("+w")),
            "assembly.root.attach.face",
            "shape",
        ),
        (
            "huge number",
            valid().to_string().replace("0.015", "1e999"),
            "parts[1].parameters[0]",
            "not_finite",
        ),
        (
            "negative size",
            with(|v| v["parts"][0]["parameters"][1] = json!(-0.1)),
            "parts[0].parameters[1]",
            "out_of_range",
        ),
        (
            "too large size",
            with(|v| v["parts"][0]["parameters"][0] = json!(3.0)),
            "parts[0].parameters[0]",
            "out_of_range",
        ),
        (
            "too small size",
            with(|v| v["parts"][1]["parameters"][0] = json!(0.0001)),
            "parts[1].parameters[0]",
            "out_of_range",
        ),
        (
            "wrong arity",
            with(|v| v["parts"][1]["parameters"] = json!([0.01, 0.1, 0.2])),
            "parts[1].parameters",
            "arity",
        ),
        (
            "second graspable part",
            with(|v| v["parts"][0]["is_graspable"] = json!(true)),
            "parts[1].is_graspable",
            "second_graspable_part",
        ),
        (
            "no graspable part",
            with(|v| v["parts"][1]["is_graspable"] = json!(false)),
            "parts",
            "no_graspable_part",
        ),
        (
            "dangling name",
            with(|v| v["assembly"]["root"]["attach"]["part"]["ref"] = json!("hande")),
            "assembly.root.attach.part.ref",
            "dangling_ref",
        ),
        (
            "duplicate part name",
            with(|v| v["parts"][1]["name"] = json!("board")),
            "parts[1].name",
            "duplicate_name",
        ),
        (
            "node named like a part",
            with(|v| v["assembly"]["nodes"] = json!({ "board": { "ref": "handle" } })),
            "assembly.nodes.board",
            "duplicate_name",
        ),
        (
            "bad name",
            with(|v| v["parts"][0]["name"] = json!("my board")),
            "parts[0].name",
            "bad_name",
        ),
        (
            "cycle",
            with(|v| {
                v["assembly"]["nodes"] = json!({
                    "a": { "union": [{ "ref": "b" }, { "ref": "board" }] },
                    "b": { "move": { "offset": [0, 0, 0.1], "of": { "ref": "a" } } }
                });
                v["assembly"]["root"] = json!({ "union": [{ "ref": "a" }, { "ref": "handle" }] });
            }),
            "assembly.nodes.a",
            "cycle",
        ),
        (
            "self reference",
            with(|v| {
                v["assembly"]["nodes"] = json!({ "me": { "union": [{ "ref": "me" }] } });
                v["assembly"]["root"] =
                    json!({ "union": [{ "ref": "me" }, { "ref": "board" }, { "ref": "handle" }] });
            }),
            "assembly.nodes.me",
            "cycle",
        ),
        (
            "too deep",
            with(|v| v["assembly"]["root"] = nested_moves(16)),
            "assembly.root",
            "too_deep",
        ),
        (
            "too many parts",
            with(|v| {
                let parts = v["parts"].as_array_mut().unwrap();
                for i in 0..31 {
                    parts.push(
                        json!({ "name": format!("p{i}"), "geom": "ball", "parameters": [0.01] }),
                    );
                }
            }),
            "parts",
            "too_many_parts",
        ),
        (
            "unused part",
            with(|v| {
                v["parts"]
                    .as_array_mut()
                    .unwrap()
                    .push(json!({ "name": "spare", "geom": "ball", "parameters": [0.01] }))
            }),
            "parts[2]",
            "unused",
        ),
        (
            "tube wall too thick",
            with(|v| {
                v["parts"][0] =
                    json!({ "name": "board", "geom": "tube", "parameters": [0.02, 0.1, 0.02] })
            }),
            "parts[0].parameters[2]",
            "impossible_size",
        ),
        (
            "ring without a hole",
            with(|v| {
                v["parts"][0] =
                    json!({ "name": "board", "geom": "ring", "parameters": [0.02, 0.05] })
            }),
            "parts[0].parameters[1]",
            "impossible_size",
        ),
        (
            "mesh without prompt",
            with(|v| {
                v["parts"][0] =
                    json!({ "name": "board", "geom": "mesh", "parameters": [0.1, 0.1, 0.1] })
            }),
            "parts[0].prompt",
            "prompt_missing",
        ),
        (
            "prompt on a primitive",
            with(|v| v["parts"][0]["prompt"] = json!("a board")),
            "parts[0].prompt",
            "prompt_not_allowed",
        ),
        (
            "empty union",
            with(|v| v["assembly"]["nodes"] = json!({ "nothing": { "union": [] } })),
            "assembly.nodes.nothing.union",
            "empty_union",
        ),
        (
            "infinite offset via huge move",
            with(
                |v| v["assembly"]["root"] = json!({ "union": [{ "move": { "offset": [5.0, 0, 0], "of": { "ref": "board" } } }, { "ref": "handle" }] }),
            ),
            "assembly.root.union[0].move.offset[0]",
            "out_of_range",
        ),
        (
            "zero rescale",
            with(
                |v| v["assembly"]["root"] = json!({ "union": [{ "rescale": { "ratio": 0.0, "of": { "ref": "board" } } }, { "ref": "handle" }] }),
            ),
            "assembly.root.union[0].rescale.ratio",
            "out_of_range",
        ),
        (
            "zero placement scale",
            with(|v| v["placement"] = json!({ "scale": [1, 0, 1] })),
            "placement.scale[1]",
            "out_of_range",
        ),
    ];
    let mut seen = std::collections::HashSet::new();
    let mut failures = Vec::new();
    for (case, text, path, code) in &cases {
        failures.extend(check(case, text, path, code));
        if !seen.insert((*path, *code)) {
            failures.push(format!("{case}: the same error as another case"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn sixteen_levels_are_allowed() {
    // The union plus 15 moves plus the leaf is 17 levels; 14 moves make 16.
    let text = with(|v| v["assembly"]["root"] = nested_moves(14));
    ToolDesign::from_json(&text).unwrap();
}

#[test]
fn all_problems_are_reported_at_once() {
    let text = with(|v| {
        v["parts"][0]["parameters"][0] = json!(-1.0);
        v["parts"][0]["is_graspable"] = json!(true);
        v["assembly"]["root"]["attach"]["part"]["ref"] = json!("nothing");
    });
    let errors = ToolDesign::from_json(&text).unwrap_err();
    let codes: Vec<&str> = errors.0.iter().map(|e| e.rule.code()).collect();
    for code in ["out_of_range", "second_graspable_part", "dangling_ref"] {
        assert!(codes.contains(&code), "{codes:?}");
    }
}

#[test]
fn no_truncation_or_byte_flip_of_a_design_panics() {
    let text = include_str!("../../../assets/tools/funnel.json");
    let bytes = text.as_bytes();
    for cut in 0..bytes.len() {
        let _ = ToolDesign::from_json(&String::from_utf8_lossy(&bytes[..cut]));
    }
    for i in (0..bytes.len()).step_by(3) {
        for replacement in [b'{', b'"', b'-', b'9', b']', b'e'] {
            let mut b = bytes.to_vec();
            b[i] = replacement;
            let _ = ToolDesign::from_json(&String::from_utf8_lossy(&b));
        }
    }
}

#[test]
fn the_schema_describes_the_design() {
    let schema = tool::json_schema();
    let text = schema.to_string();
    for needle in [
        "parts",
        "assembly",
        "placement",
        "is_graspable",
        "attach",
        "rotate_to_align",
        "+x",
        "cone",
    ] {
        assert!(text.contains(needle), "schema lacks {needle}");
    }
    assert_eq!(schema["additionalProperties"], json!(false), "unknown fields are refused");
}

#[test]
fn long_decimals_parse_to_the_nearest_float_and_round_trip() {
    // Found by the design_parser fuzzer: without correctly rounded parsing, a long decimal
    // read back from its own printout came out one unit in the last place away.
    let long =
        "0.012222222222222222222222222222222222222222222222222222222222222222222222222222222";
    let text = valid().to_string().replace("0.015", long);
    let d = ToolDesign::from_json(&text).unwrap();
    assert_eq!(d.parts[1].parameters[0], long.parse::<f64>().unwrap());
    assert_eq!(ToolDesign::from_json(&d.to_json()).unwrap(), d);
}
