//! The retrieval baseline: a library of everyday human tools (rolling pin, hammer, fork,
//! spoon, spatula, ladle, knife, funnel, tongs, ruler, hook), each a procedural design at a
//! person's scale with a description, and a BM25 ranking that picks the best match to
//! "a tool for T". The tools are not fitted to the task: that is the baseline's point.
//! Every tool has the same square handle as the offline designer's, at its -X end.

use std::collections::{BTreeMap, BTreeSet};

use tool::{Align, Assembly, Face, Geom, Node, Part, Placement, ToolDesign};

use crate::offline::{CENTRED, SINK, attach, handle, handle_along_x, part, r};

/// One tool of the library.
#[derive(Debug, Clone, PartialEq)]
pub struct LibraryTool {
    pub name: &'static str,
    pub description: &'static str,
    pub tool: ToolDesign,
}

/// How far a bowl of `radius` and `wall`, centred on its neck's end, must take the neck in
/// for the neck to meet its wall: at half the bowl's depth its side is 0.134 r inside the
/// box, and the wall is `wall` thick there.
fn bowl_sink(radius: f64, wall: f64) -> f64 {
    -(0.134 * radius + wall + 0.003)
}

fn tool(name: &str, parts: Vec<Part>, root: Node) -> ToolDesign {
    ToolDesign {
        name: name.into(),
        parts,
        assembly: Assembly { nodes: Default::default(), root },
        placement: Placement::default(),
    }
}

/// `working` on the +X end of the handle.
fn on_handle(working: Node) -> Node {
    attach(handle_along_x(), working, Face::PosX, CENTRED, -SINK)
}

fn along_x(n: Node) -> Node {
    Node::Rotate { euler: [0.0, 90.0, 0.0], of: Box::new(n) }
}

/// A hemispherical shell of `radius` and `wall`, open at the top.
fn bowl_parts(prefix: &str, radius: f64, wall: f64) -> (Vec<Part>, Node) {
    let (o, i, c) = (format!("{prefix}_outer"), format!("{prefix}_inner"), format!("{prefix}_cut"));
    let parts = vec![
        part(&o, Geom::Ball, &[radius]),
        part(&i, Geom::Ball, &[radius - wall]),
        part(&c, Geom::Cube, &[2.2 * radius, 2.2 * radius, 1.1 * radius]),
    ];
    let shell = Node::Subtract { base: Box::new(r(&o)), minus: Box::new(r(&i)) };
    let cut = Node::Move { offset: [0.0, 0.0, 0.55 * radius], of: Box::new(r(&c)) };
    (parts, Node::Subtract { base: Box::new(shell), minus: Box::new(cut) })
}

/// The library, in a fixed order (ties in the ranking go to the earlier tool).
pub fn library() -> Vec<LibraryTool> {
    let mut out = Vec::new();
    let mut add = |name: &'static str, description: &'static str, t: ToolDesign| {
        out.push(LibraryTool { name, description, tool: t });
    };
    add(
        "rolling pin",
        "a wooden rolling pin: a long smooth cylinder rolled over dough to flatten and \
         spread it evenly into a sheet",
        tool(
            "rolling pin",
            vec![handle(), part("roller", Geom::Cylinder, &[0.025, 0.25])],
            on_handle(along_x(r("roller"))),
        ),
    );
    add(
        "hammer",
        "a claw hammer with a heavy steel head on a shaft, to strike, hit, pound and drive \
         nails",
        tool(
            "hammer",
            vec![
                handle(),
                part("shaft", Geom::Cube, &[0.18, 0.02, 0.02]),
                part("head", Geom::Cube, &[0.035, 0.1, 0.035]),
            ],
            attach(on_handle(r("shaft")), r("head"), Face::PosX, CENTRED, -SINK),
        ),
    );
    let mut fork_parts = vec![
        handle(),
        part("neck", Geom::Cube, &[0.08, 0.012, 0.006]),
        part("base", Geom::Cube, &[0.012, 0.03, 0.006]),
    ];
    let mut fork = attach(on_handle(r("neck")), r("base"), Face::PosX, CENTRED, -SINK);
    for (i, y) in [-0.0125, -0.004, 0.004, 0.0125].iter().enumerate() {
        let name = format!("tine{i}");
        fork_parts.push(part(&name, Geom::Cube, &[0.05, 0.004, 0.004]));
        fork = Node::Union(vec![
            fork,
            Node::Move { offset: [0.05 + 0.08 + 0.012 + 0.02, *y, 0.0], of: Box::new(r(&name)) },
        ]);
    }
    add(
        "fork",
        "a dinner fork with four thin tines on a neck, to pierce, spear and lift pieces of \
         food",
        tool("fork", fork_parts, fork),
    );
    let (mut spoon_parts, spoon_bowl) = bowl_parts("bowl", 0.022, 0.003);
    spoon_parts.splice(0..0, [handle(), part("neck", Geom::Cube, &[0.08, 0.012, 0.005])]);
    add(
        "spoon",
        "a table spoon with a small shallow bowl on a neck, to scoop, stir and carry a little \
         liquid or food",
        tool(
            "spoon",
            spoon_parts,
            attach(on_handle(r("neck")), spoon_bowl, Face::PosX, CENTRED, bowl_sink(0.022, 0.003)),
        ),
    );
    add(
        "spatula",
        "a kitchen spatula, a flat thin wide blade on a neck, slid under food to lift, turn \
         and flip it",
        tool(
            "spatula",
            vec![
                handle(),
                part("neck", Geom::Cube, &[0.06, 0.015, 0.005]),
                part("blade", Geom::Cube, &[0.1, 0.07, 0.004]),
            ],
            attach(on_handle(r("neck")), r("blade"), Face::PosX, CENTRED, -SINK),
        ),
    );
    let (mut ladle_parts, ladle_bowl) = bowl_parts("bowl", 0.045, 0.004);
    ladle_parts.splice(0..0, [handle(), part("shaft", Geom::Cube, &[0.2, 0.015, 0.008])]);
    add(
        "ladle",
        "a soup ladle, a deep round bowl on a long shaft, to scoop, serve and transport \
         liquid such as water or soup from a pot",
        tool(
            "ladle",
            ladle_parts,
            attach(on_handle(r("shaft")), ladle_bowl, Face::PosX, CENTRED, bowl_sink(0.045, 0.004)),
        ),
    );
    add(
        "knife",
        "a kitchen knife with a long thin sharp blade, to cut, slice and divide food and \
         dough into pieces",
        tool(
            "knife",
            vec![handle(), part("blade", Geom::Cube, &[0.15, 0.003, 0.03])],
            on_handle(r("blade")),
        ),
    );
    add(
        "funnel",
        "a kitchen funnel, a wide cone narrowing to a thin spout, to pour liquid into a \
         bottle or container with a narrow mouth without spilling",
        tool(
            "funnel",
            vec![
                handle(),
                part("cone", Geom::Cone, &[0.012, 0.05, 0.06]),
                part("hollow", Geom::Cone, &[0.008, 0.046, 0.061]),
                part("spout", Geom::Tube, &[0.012, 0.04, 0.003]),
            ],
            attach(
                handle_along_x(),
                Node::Union(vec![
                    Node::Subtract {
                        base: Box::new(r("cone")),
                        minus: Box::new(Node::Move {
                            offset: [0.0, 0.0, 0.001],
                            of: Box::new(r("hollow")),
                        }),
                    },
                    Node::Move { offset: [0.0, 0.0, -0.049], of: Box::new(r("spout")) },
                ]),
                Face::PosX,
                [Align::Center, Align::Max],
                -0.004,
            ),
        ),
    );
    add(
        "tongs",
        "kitchen tongs, two long arms joined at one end, to grip, pick up, hold and lift \
         objects",
        tool(
            "tongs",
            vec![
                handle(),
                part("hinge", Geom::Cube, &[0.02, 0.05, 0.015]),
                part("arm_a", Geom::Cube, &[0.18, 0.008, 0.015]),
                part("arm_b", Geom::Cube, &[0.18, 0.008, 0.015]),
            ],
            attach(
                on_handle(r("hinge")),
                Node::Union(vec![
                    Node::Move { offset: [0.0, 0.02, 0.0], of: Box::new(r("arm_a")) },
                    Node::Move { offset: [0.0, -0.02, 0.0], of: Box::new(r("arm_b")) },
                ]),
                Face::PosX,
                CENTRED,
                -SINK,
            ),
        ),
    );
    add(
        "ruler",
        "a flat straight ruler, a long thin rigid strip, to measure, draw lines, push or \
         reach and sweep things",
        tool(
            "ruler",
            vec![handle(), part("strip", Geom::Cube, &[0.3, 0.03, 0.004])],
            on_handle(r("strip")),
        ),
    );
    add(
        "hook",
        "a long reaching hook, a shaft with a bent tip, to reach far, catch, pull and drag \
         objects closer or hang them",
        tool(
            "hook",
            vec![
                handle(),
                part("shaft", Geom::Cube, &[0.3, 0.015, 0.015]),
                part("tip", Geom::Cube, &[0.015, 0.015, 0.06]),
            ],
            attach(
                on_handle(r("shaft")),
                r("tip"),
                Face::PosX,
                [Align::Center, Align::Max],
                -0.015,
            ),
        ),
    );
    out
}

const STOPWORDS: &[&str] = &[
    "a", "an", "the", "to", "of", "for", "and", "or", "in", "into", "on", "with", "as", "is", "it",
    "its", "from", "at", "by", "such", "that", "this", "be", "much", "possible",
];

fn tokens(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_ascii_alphanumeric())
        .map(str::to_ascii_lowercase)
        .filter(|w| !w.is_empty() && !STOPWORDS.contains(&w.as_str()))
        .map(|w| {
            // A light stemmer: plurals and -ing/-ed/-er forms meet their stem.
            for suffix in ["ing", "ed", "es", "s", "er"] {
                if let Some(stem) = w.strip_suffix(suffix).filter(|s| s.len() >= 3) {
                    return stem.to_string();
                }
            }
            w
        })
        .collect()
}

/// BM25 scores (k1 = 1.2, b = 0.75) of each document for the query.
pub fn bm25(documents: &[String], query: &str) -> Vec<f64> {
    let docs: Vec<Vec<String>> = documents.iter().map(|d| tokens(d)).collect();
    let n = docs.len() as f64;
    let avg = docs.iter().map(Vec::len).sum::<usize>() as f64 / n.max(1.0);
    let mut df: BTreeMap<&str, f64> = BTreeMap::new();
    for d in &docs {
        for t in d.iter().map(String::as_str).collect::<BTreeSet<_>>() {
            *df.entry(t).or_default() += 1.0;
        }
    }
    let q = tokens(query);
    docs.iter()
        .map(|d| {
            q.iter()
                .map(|t| {
                    let f = d.iter().filter(|w| *w == t).count() as f64;
                    let nt = df.get(t.as_str()).copied().unwrap_or(0.0);
                    let idf = ((n - nt + 0.5) / (nt + 0.5) + 1.0).ln();
                    idf * f * 2.2 / (f + 1.2 * (0.25 + 0.75 * d.len() as f64 / avg))
                })
                .sum()
        })
        .collect()
}

/// The library tool that best matches "a tool for GOAL", with its score; placed at the
/// task's tool slot.
pub fn retrieve(task: &tasks::TaskSpec) -> (LibraryTool, f64) {
    let lib = library();
    let docs: Vec<String> = lib.iter().map(|t| format!("{} {}", t.name, t.description)).collect();
    let scores = bm25(&docs, &format!("a tool for {}", task.goal));
    let best = (0..lib.len()).fold(0, |b, i| if scores[i] > scores[b] { i } else { b });
    let mut picked = lib[best].clone();
    picked.tool.placement =
        Placement { pos: task.tool.spawn, euler: task.tool.euler, scale: [1.0; 3] };
    (picked, scores[best])
}
