//! Parsing and validation of a design, with errors that name the JSON path and the rule.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;

use crate::design::{Geom, Node, Part, ToolDesign};

/// Sizes are within [MIN_SIZE, MAX_SIZE] metres.
pub const MIN_SIZE: f64 = 0.001;
pub const MAX_SIZE: f64 = 2.0;
pub const MAX_PARTS: usize = 32;
pub const MAX_DEPTH: usize = 16;
/// Larger documents are refused before parsing.
pub const MAX_JSON_BYTES: usize = 1 << 20;
const MAX_NAME: usize = 64;
/// Translations inside the assembly stay within this many metres.
const MAX_OFFSET: f64 = 2.0;
/// The tool's placement stays within this many metres of the scene origin.
const MAX_PLACEMENT: f64 = 10.0;

/// Which rule a design broke.
#[derive(Debug, Clone, PartialEq)]
pub enum Rule {
    /// Not JSON at all.
    Syntax(String),
    /// JSON of the wrong shape: unknown field, missing field, wrong type.
    Shape(String),
    TooLarge {
        bytes: usize,
    },
    NotFinite,
    OutOfRange {
        value: f64,
        min: f64,
        max: f64,
    },
    Arity {
        geom: Geom,
        expected: usize,
        got: usize,
    },
    /// Sizes that cannot make the solid, e.g. a tube wall as thick as its radius.
    Impossible(String),
    BadName(String),
    DuplicateName {
        first: String,
    },
    TooManyParts {
        count: usize,
    },
    NoGraspable,
    SecondGraspable {
        first: String,
    },
    PromptMissing,
    PromptNotAllowed,
    DanglingRef(String),
    Cycle(Vec<String>),
    TooDeep {
        depth: usize,
    },
    EmptyUnion,
    Unused,
    ParameterCount {
        expected: usize,
        got: usize,
    },
}

impl Rule {
    /// A stable machine-readable code for the rule.
    pub fn code(&self) -> &'static str {
        match self {
            Rule::Syntax(_) => "syntax",
            Rule::Shape(_) => "shape",
            Rule::TooLarge { .. } => "too_large",
            Rule::NotFinite => "not_finite",
            Rule::OutOfRange { .. } => "out_of_range",
            Rule::Arity { .. } => "arity",
            Rule::Impossible(_) => "impossible_size",
            Rule::BadName(_) => "bad_name",
            Rule::DuplicateName { .. } => "duplicate_name",
            Rule::TooManyParts { .. } => "too_many_parts",
            Rule::NoGraspable => "no_graspable_part",
            Rule::SecondGraspable { .. } => "second_graspable_part",
            Rule::PromptMissing => "prompt_missing",
            Rule::PromptNotAllowed => "prompt_not_allowed",
            Rule::DanglingRef(_) => "dangling_ref",
            Rule::Cycle(_) => "cycle",
            Rule::TooDeep { .. } => "too_deep",
            Rule::EmptyUnion => "empty_union",
            Rule::Unused => "unused",
            Rule::ParameterCount { .. } => "parameter_count",
        }
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rule::Syntax(m) => write!(f, "not valid JSON: {m}"),
            Rule::Shape(m) => write!(f, "{m}"),
            Rule::TooLarge { bytes } => {
                write!(f, "document is {bytes} bytes, more than the limit of {MAX_JSON_BYTES}")
            }
            Rule::NotFinite => write!(f, "must be a finite number"),
            Rule::OutOfRange { value, min, max } => {
                write!(f, "{value} is outside the allowed range [{min}, {max}]")
            }
            Rule::Arity { geom, expected, got } => write!(
                f,
                "a {} takes {expected} parameters [{}], got {got}",
                geom.name(),
                geom.parameter_names().join(", ")
            ),
            Rule::Impossible(m) => write!(f, "{m}"),
            Rule::BadName(m) => write!(f, "{m}"),
            Rule::DuplicateName { first } => write!(f, "name is already used at {first}"),
            Rule::TooManyParts { count } => {
                write!(f, "{count} parts is more than the limit of {MAX_PARTS}")
            }
            Rule::NoGraspable => {
                write!(f, "no part is graspable: mark exactly one with \"is_graspable\": true")
            }
            Rule::SecondGraspable { first } => write!(
                f,
                "a second graspable part; {first} is already graspable and only one may be"
            ),
            Rule::PromptMissing => write!(f, "a mesh part needs a non-empty text-to-3D prompt"),
            Rule::PromptNotAllowed => write!(f, "only mesh parts take a prompt"),
            Rule::DanglingRef(name) => write!(f, "'{name}' names no part and no assembly node"),
            Rule::Cycle(names) => {
                write!(f, "assembly nodes refer to each other in a cycle: {}", names.join(" -> "))
            }
            Rule::TooDeep { depth } => {
                write!(f, "the assembly is {depth} levels deep, more than the limit of {MAX_DEPTH}")
            }
            Rule::EmptyUnion => write!(f, "a union needs at least one child"),
            Rule::Unused => write!(f, "defined but never used by the assembly's root"),
            Rule::ParameterCount { expected, got } => {
                write!(f, "expected {expected} values, got {got}")
            }
        }
    }
}

/// One broken rule at one place in the document.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {rule}")]
pub struct DesignError {
    /// Where, as a JSON path such as `parts[1].parameters[0]` (empty for the whole document).
    pub path: String,
    pub rule: Rule,
}

/// Every problem found in a design, in document order.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignErrors(pub Vec<DesignError>);

impl fmt::Display for DesignErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for DesignErrors {}

impl DesignErrors {
    pub fn single(path: impl Into<String>, rule: Rule) -> DesignErrors {
        DesignErrors(vec![DesignError { path: path.into(), rule }])
    }
}

impl ToolDesign {
    /// Parse and validate a design from JSON text.
    pub fn from_json(text: &str) -> Result<ToolDesign, DesignErrors> {
        if text.len() > MAX_JSON_BYTES {
            return Err(DesignErrors::single("", Rule::TooLarge { bytes: text.len() }));
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let design: ToolDesign = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let rule = match inner.classify() {
                // serde_json reads 1e999 as a syntax error; it is a number too large for f64.
                serde_json::error::Category::Syntax
                    if inner.to_string().starts_with("number out of range") =>
                {
                    Rule::NotFinite
                }
                serde_json::error::Category::Syntax | serde_json::error::Category::Eof => {
                    Rule::Syntax(inner.to_string())
                }
                _ => Rule::Shape(inner.to_string()),
            };
            DesignErrors::single(if path == "." { String::new() } else { path }, rule)
        })?;
        de.end().map_err(|e| DesignErrors::single("", Rule::Syntax(e.to_string())))?;
        design.validate()?;
        Ok(design)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Check every rule; all problems are reported at once.
    pub fn validate(&self) -> Result<(), DesignErrors> {
        let mut v = Validator::default();
        v.design(self);
        if v.errors.is_empty() { Ok(()) } else { Err(DesignErrors(v.errors)) }
    }
}

#[derive(Default)]
struct Validator {
    errors: Vec<DesignError>,
}

impl Validator {
    fn err(&mut self, path: impl Into<String>, rule: Rule) {
        self.errors.push(DesignError { path: path.into(), rule });
    }

    fn number(&mut self, path: &str, value: f64, min: f64, max: f64) -> bool {
        if !value.is_finite() {
            self.err(path, Rule::NotFinite);
            false
        } else if value < min || value > max {
            self.err(path, Rule::OutOfRange { value, min, max });
            false
        } else {
            true
        }
    }

    fn name(&mut self, path: &str, name: &str) {
        if name.is_empty() {
            self.err(path, Rule::BadName("name must not be empty".into()));
        } else if name.len() > MAX_NAME {
            self.err(path, Rule::BadName(format!("name is longer than {MAX_NAME} characters")));
        } else if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            self.err(
                path,
                Rule::BadName(format!("'{name}' may only use letters, digits, '_' and '-'")),
            );
        }
    }

    fn design(&mut self, d: &ToolDesign) {
        if d.name.trim().is_empty() {
            self.err("name", Rule::BadName("the design needs a name".into()));
        }
        if d.parts.len() > MAX_PARTS {
            self.err("parts", Rule::TooManyParts { count: d.parts.len() });
        }
        let mut names: HashMap<&str, String> = HashMap::new();
        let mut graspable: Option<String> = None;
        for (i, part) in d.parts.iter().enumerate() {
            let path = format!("parts[{i}]");
            self.name(&format!("{path}.name"), &part.name);
            if let Some(first) = names.get(part.name.as_str()) {
                self.err(format!("{path}.name"), Rule::DuplicateName { first: first.clone() });
            } else {
                names.insert(&part.name, format!("{path}.name"));
            }
            self.part(&path, part);
            if part.is_graspable {
                match &graspable {
                    Some(first) => self.err(
                        format!("{path}.is_graspable"),
                        Rule::SecondGraspable { first: first.clone() },
                    ),
                    None => graspable = Some(path.clone()),
                }
            }
        }
        if graspable.is_none() && !d.parts.is_empty() {
            self.err("parts", Rule::NoGraspable);
        }
        if d.parts.is_empty() {
            self.err("parts", Rule::Impossible("a tool needs at least one part".into()));
        }
        for name in d.assembly.nodes.keys() {
            let path = format!("assembly.nodes.{name}");
            self.name(&path, name);
            if let Some(first) = names.get(name.as_str()) {
                self.err(path, Rule::DuplicateName { first: first.clone() });
            }
        }
        let parts: HashSet<&str> = d.parts.iter().map(|p| p.name.as_str()).collect();
        let nodes = &d.assembly.nodes;
        for (name, node) in nodes {
            self.node(&format!("assembly.nodes.{name}"), node, &parts, nodes);
        }
        self.node("assembly.root", &d.assembly.root, &parts, nodes);
        if !self.errors.iter().any(|e| matches!(e.rule, Rule::DanglingRef(_))) {
            self.graph(d);
        }
        let p = &d.placement;
        for k in 0..3 {
            self.number(&format!("placement.pos[{k}]"), p.pos[k], -MAX_PLACEMENT, MAX_PLACEMENT);
            self.number(&format!("placement.euler[{k}]"), p.euler[k], -3600.0, 3600.0);
            self.number(&format!("placement.scale[{k}]"), p.scale[k], 0.1, 10.0);
        }
    }

    fn part(&mut self, path: &str, part: &Part) {
        let expected = part.geom.parameter_names().len();
        let params = &part.parameters;
        if params.len() != expected {
            self.err(
                format!("{path}.parameters"),
                Rule::Arity { geom: part.geom, expected, got: params.len() },
            );
            return;
        }
        let mut ok = true;
        for (k, &value) in params.iter().enumerate() {
            ok &= self.number(&format!("{path}.parameters[{k}]"), value, MIN_SIZE, MAX_SIZE);
        }
        match (part.geom, part.prompt.trim().is_empty()) {
            (Geom::Mesh, true) => self.err(format!("{path}.prompt"), Rule::PromptMissing),
            (g, false) if g != Geom::Mesh => {
                self.err(format!("{path}.prompt"), Rule::PromptNotAllowed)
            }
            _ => {}
        }
        if !ok {
            return;
        }
        match part.geom {
            Geom::Tube if params[2] >= params[0] => self.err(
                format!("{path}.parameters[2]"),
                Rule::Impossible(format!(
                    "thickness {} must be less than outer_radius {}",
                    params[2], params[0]
                )),
            ),
            Geom::Ring if params[1] >= 2.0 * params[0] => self.err(
                format!("{path}.parameters[1]"),
                Rule::Impossible(format!(
                    "thickness {} must be less than twice the radius {}",
                    params[1], params[0]
                )),
            ),
            _ => {}
        }
    }

    fn node(
        &mut self,
        path: &str,
        node: &Node,
        parts: &HashSet<&str>,
        nodes: &BTreeMap<String, Node>,
    ) {
        match node {
            Node::Ref(name) => {
                if !parts.contains(name.as_str()) && !nodes.contains_key(name) {
                    self.err(format!("{path}.ref"), Rule::DanglingRef(name.clone()));
                }
            }
            Node::Move { offset, of } => {
                for (k, &o) in offset.iter().enumerate() {
                    self.number(&format!("{path}.move.offset[{k}]"), o, -MAX_OFFSET, MAX_OFFSET);
                }
                self.node(&format!("{path}.move.of"), of, parts, nodes);
            }
            Node::Rotate { euler, of } => {
                for (k, &e) in euler.iter().enumerate() {
                    self.number(&format!("{path}.rotate.euler[{k}]"), e, -3600.0, 3600.0);
                }
                self.node(&format!("{path}.rotate.of"), of, parts, nodes);
            }
            Node::Rescale { ratio, of } => {
                self.number(&format!("{path}.rescale.ratio"), *ratio, 0.01, 100.0);
                self.node(&format!("{path}.rescale.of"), of, parts, nodes);
            }
            Node::RotateToAlign { of } => {
                self.node(&format!("{path}.rotate_to_align.of"), of, parts, nodes)
            }
            Node::Union(children) => {
                if children.is_empty() {
                    self.err(format!("{path}.union"), Rule::EmptyUnion);
                }
                for (k, c) in children.iter().enumerate() {
                    self.node(&format!("{path}.union[{k}]"), c, parts, nodes);
                }
            }
            Node::Subtract { base, minus } => {
                self.node(&format!("{path}.subtract.base"), base, parts, nodes);
                self.node(&format!("{path}.subtract.minus"), minus, parts, nodes);
            }
            Node::Attach { base, part, offset, gap, .. } => {
                for (k, &o) in offset.iter().enumerate() {
                    self.number(&format!("{path}.attach.offset[{k}]"), o, -MAX_OFFSET, MAX_OFFSET);
                }
                self.number(&format!("{path}.attach.gap"), *gap, -MAX_OFFSET, MAX_OFFSET);
                self.node(&format!("{path}.attach.base"), base, parts, nodes);
                self.node(&format!("{path}.attach.part"), part, parts, nodes);
            }
        }
    }

    /// Cycles among named nodes, the depth of the expanded tree, and unused definitions.
    fn graph(&mut self, d: &ToolDesign) {
        let nodes = &d.assembly.nodes;
        let mut walk = Walk {
            nodes,
            memo: HashMap::new(),
            open: Vec::new(),
            used: HashSet::new(),
            cycle: None,
        };
        let root_depth = walk.depth(&d.assembly.root);
        let used = std::mem::take(&mut walk.used);
        // Nodes the root never reaches may still form a cycle among themselves.
        for name in nodes.keys() {
            if walk.cycle.is_none() && !walk.memo.contains_key(name.as_str()) {
                walk.depth(&Node::Ref(name.clone()));
            }
        }
        if let Some(c) = walk.cycle {
            self.err(format!("assembly.nodes.{}", c[0]), Rule::Cycle(c));
            return;
        }
        if root_depth > MAX_DEPTH {
            self.err("assembly.root", Rule::TooDeep { depth: root_depth });
        }
        for (i, part) in d.parts.iter().enumerate() {
            if !used.contains(part.name.as_str()) {
                self.err(format!("parts[{i}]"), Rule::Unused);
            }
        }
        for name in nodes.keys() {
            if !used.contains(name.as_str()) {
                self.err(format!("assembly.nodes.{name}"), Rule::Unused);
            }
        }
    }
}

/// A depth-first walk of the assembly through refs: depth, names used, and the first cycle.
struct Walk<'a> {
    nodes: &'a BTreeMap<String, Node>,
    /// Expanded depth of each named node already walked.
    memo: HashMap<String, usize>,
    /// Named nodes on the current path; meeting one again closes a cycle.
    open: Vec<String>,
    used: HashSet<String>,
    cycle: Option<Vec<String>>,
}

impl Walk<'_> {
    /// Levels in the tree at `node` once refs are expanded (a ref adds no level).
    fn depth(&mut self, node: &Node) -> usize {
        if self.cycle.is_some() {
            return 0;
        }
        match node {
            Node::Ref(name) => {
                self.used.insert(name.clone());
                let Some(target) = self.nodes.get(name) else { return 1 };
                if let Some(at) = self.open.iter().position(|n| n == name) {
                    let mut c = self.open[at..].to_vec();
                    c.push(name.clone());
                    self.cycle = Some(c);
                    return 0;
                }
                if let Some(&d) = self.memo.get(name) {
                    return d;
                }
                self.open.push(name.clone());
                let d = self.depth(target);
                self.open.pop();
                self.memo.insert(name.clone(), d);
                d
            }
            Node::Move { of, .. }
            | Node::Rotate { of, .. }
            | Node::Rescale { of, .. }
            | Node::RotateToAlign { of } => 1 + self.depth(of),
            Node::Union(children) => 1 + children.iter().map(|c| self.depth(c)).max().unwrap_or(0),
            Node::Subtract { base: a, minus: b } | Node::Attach { base: a, part: b, .. } => {
                let (da, db) = (self.depth(a), self.depth(b));
                1 + da.max(db)
            }
        }
    }
}
