//! The offline text-to-3D stand-in: a mesh for a prompt from the first shape noun in it
//! (funnel, scoop, ladle, spoon, spatula, hook, blade, fork, ring, cone, plate, mould ...),
//! built by our own CSG from primitives. It is not a generative model and says so: every
//! mesh comes with the shape it chose and the word that chose it, and a prompt with no
//! shape noun gets a plain block, said as such. The tool builder scales the mesh to the
//! part's box, so the shapes here are made at about unit size.

use std::sync::Mutex;

use geometry::Mesh;
use serde::Serialize;
use tool::{BuildOptions, NoMeshSource, ToolDesign};

/// A shape the generator can make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    Funnel,
    Bowl,
    Ladle,
    Plate,
    Disc,
    Hook,
    Blade,
    Fork,
    Ring,
    Cone,
    Mould,
    Cup,
    Rod,
    Stand,
    Block,
}

/// Words and the shape each means, looked for in this order within a prompt's words.
const WORDS: &[(&str, Shape)] = &[
    ("funnel", Shape::Funnel),
    ("scoop", Shape::Bowl),
    ("bowl", Shape::Bowl),
    ("spoon", Shape::Bowl),
    ("ladle", Shape::Ladle),
    ("dipper", Shape::Ladle),
    ("spatula", Shape::Plate),
    ("plate", Shape::Plate),
    ("paddle", Shape::Plate),
    ("presser", Shape::Plate),
    ("board", Shape::Plate),
    ("lifter", Shape::Plate),
    ("disc", Shape::Disc),
    ("disk", Shape::Disc),
    ("hook", Shape::Hook),
    ("blade", Shape::Blade),
    ("knife", Shape::Blade),
    ("cutter", Shape::Blade),
    ("fork", Shape::Fork),
    ("rake", Shape::Fork),
    ("comb", Shape::Fork),
    ("ring", Shape::Ring),
    ("loop", Shape::Ring),
    ("cone", Shape::Cone),
    ("mould", Shape::Mould),
    ("mold", Shape::Mould),
    ("tray", Shape::Mould),
    ("box", Shape::Mould),
    ("cup", Shape::Cup),
    ("mug", Shape::Cup),
    ("beaker", Shape::Cup),
    ("container", Shape::Cup),
    ("rod", Shape::Rod),
    ("stick", Shape::Rod),
    ("pin", Shape::Rod),
    ("roller", Shape::Rod),
    ("bar", Shape::Rod),
    ("stand", Shape::Stand),
    ("holder", Shape::Stand),
    ("rack", Shape::Stand),
];

/// What the generator chose for a prompt.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Choice {
    pub prompt: String,
    pub shape: Shape,
    /// The word that chose it; `None` for the block of a prompt with no shape noun.
    pub word: Option<String>,
}

impl Choice {
    pub fn describe(&self) -> String {
        match &self.word {
            Some(w) => format!(
                "offline shapes: '{}' -> {:?} (from the word '{w}')",
                self.prompt, self.shape
            ),
            None => {
                format!("offline shapes: '{}' -> Block (no shape noun in the prompt)", self.prompt)
            }
        }
    }
}

/// The shape for a prompt: the first of its words (singular or plural) that names one.
pub fn choose(prompt: &str) -> Choice {
    let words: Vec<String> = prompt
        .split(|c: char| !c.is_ascii_alphabetic())
        .filter(|w| !w.is_empty())
        .map(str::to_ascii_lowercase)
        .collect();
    for w in &words {
        let singular =
            w.strip_suffix("es").filter(|s| s.ends_with('x')).or_else(|| w.strip_suffix('s'));
        for candidate in [Some(w.as_str()), singular].into_iter().flatten() {
            if let Some(&(word, shape)) = WORDS.iter().find(|(word, _)| *word == candidate) {
                return Choice { prompt: prompt.into(), shape, word: Some(word.into()) };
            }
        }
    }
    Choice { prompt: prompt.into(), shape: Shape::Block, word: None }
}

/// The shape's CSG, as a design whose first part is marked graspable only because a
/// design must have one; only the mesh is used.
fn design(shape: Shape) -> serde_json::Value {
    use serde_json::json;
    let part = |name: &str, geom: &str, p: &[f64]| json!({ "name": name, "geom": geom, "parameters": p, "is_graspable": name == "a" });
    let r = |n: &str| json!({ "ref": n });
    let mv = |o: [f64; 3], of: serde_json::Value| json!({ "move": { "offset": o, "of": of } });
    let sub = |b: serde_json::Value, m: serde_json::Value| json!({ "subtract": { "base": b, "minus": m } });
    let (parts, root) = match shape {
        Shape::Funnel => (
            vec![
                part("a", "cone", &[0.12, 0.5, 0.5]),
                part("b", "cone", &[0.08, 0.46, 0.5]),
                part("c", "tube", &[0.12, 0.4, 0.04]),
            ],
            json!({ "union": [sub(r("a"), mv([0.0, 0.0, 0.01], r("b"))), mv([0.0, 0.0, -0.44], r("c"))] }),
        ),
        Shape::Bowl => (
            vec![
                part("a", "ball", &[0.5]),
                part("b", "ball", &[0.42]),
                part("c", "cube", &[1.2, 1.2, 0.6]),
            ],
            sub(sub(r("a"), r("b")), mv([0.0, 0.0, 0.3], r("c"))),
        ),
        Shape::Ladle => (
            vec![part("a", "tube", &[0.4, 0.7, 0.05]), part("b", "cylinder", &[0.4, 0.06])],
            json!({ "union": [r("a"), mv([0.0, 0.0, -0.35], r("b"))] }),
        ),
        Shape::Plate => (vec![part("a", "cube", &[1.0, 0.6, 0.05])], r("a")),
        Shape::Disc => (vec![part("a", "cylinder", &[0.5, 0.06])], r("a")),
        Shape::Hook => (
            vec![part("a", "cube", &[1.0, 0.12, 0.12]), part("b", "cube", &[0.12, 0.12, 0.4])],
            json!({ "attach": { "base": r("a"), "part": r("b"), "face": "-z", "align": ["max", "center"], "gap": -0.01 } }),
        ),
        Shape::Blade => (
            vec![part("a", "cube", &[1.0, 0.03, 0.3]), part("b", "cube", &[1.2, 0.1, 0.2])],
            sub(
                r("a"),
                json!({ "rotate": { "euler": [30.0, 0.0, 0.0], "of": mv([0.0, 0.06, -0.2], r("b")) } }),
            ),
        ),
        Shape::Fork => {
            let mut parts = vec![part("a", "cube", &[0.8, 0.12, 0.1])];
            let mut union = vec![r("a")];
            for (i, x) in [-0.33, -0.11, 0.11, 0.33].iter().enumerate() {
                let name = format!("t{i}");
                parts.push(part(&name, "cube", &[0.08, 0.6, 0.08]));
                union.push(mv([*x, 0.34, 0.0], r(&name)));
            }
            (parts, json!({ "union": union }))
        }
        Shape::Ring => (vec![part("a", "ring", &[0.4, 0.15])], r("a")),
        Shape::Cone => (vec![part("a", "cone", &[0.5, 0.1, 0.8])], r("a")),
        Shape::Mould => (
            vec![part("a", "cube", &[1.0, 0.7, 0.4]), part("b", "cube", &[0.9, 0.6, 0.4])],
            sub(r("a"), mv([0.0, 0.0, 0.05], r("b"))),
        ),
        Shape::Cup => (
            vec![part("a", "tube", &[0.4, 0.9, 0.05]), part("b", "cylinder", &[0.4, 0.06])],
            json!({ "union": [r("a"), mv([0.0, 0.0, -0.45], r("b"))] }),
        ),
        Shape::Rod => (vec![part("a", "cylinder", &[0.08, 1.0])], r("a")),
        Shape::Stand => (
            vec![part("a", "cube", &[0.8, 0.5, 0.4]), part("b", "cube", &[0.9, 0.08, 0.3])],
            sub(r("a"), mv([0.0, 0.0, 0.1], r("b"))),
        ),
        Shape::Block => (vec![part("a", "cube", &[1.0, 0.6, 0.4])], r("a")),
    };
    json!({ "name": format!("{shape:?}").to_lowercase(), "parts": parts, "assembly": { "root": root } })
}

/// The mesh of a shape, built by the tool builder from its primitives.
pub fn mesh_of(shape: Shape) -> Result<Mesh, String> {
    let design = ToolDesign::from_json(&design(shape).to_string()).map_err(|e| e.to_string())?;
    let options = BuildOptions { resolution: 96, target_faces: 2000, ..BuildOptions::default() };
    let built = tool::build(&design, &NoMeshSource, &options).map_err(|e| e.to_string())?;
    Ok(built.mesh.rotate_to_align())
}

/// The offline text-to-3D source; it remembers what it chose for each prompt.
#[derive(Debug, Default)]
pub struct OfflineShapes {
    choices: Mutex<Vec<Choice>>,
}

impl OfflineShapes {
    pub fn choices(&self) -> Vec<Choice> {
        self.choices.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

impl tool::MeshSource for OfflineShapes {
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String> {
        let choice = choose(prompt);
        let mesh = mesh_of(choice.shape)?;
        self.choices.lock().unwrap_or_else(|p| p.into_inner()).push(choice);
        Ok(mesh)
    }
}
