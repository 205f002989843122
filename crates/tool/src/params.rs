//! The optimisable scalars of a design, and rebuilding a design from a vector of them.
//!
//! Order is deterministic: part sizes in part order, then attach offsets (named nodes in
//! name order, then the root, each tree depth-first), then the placement.

use serde::{Deserialize, Serialize};

use crate::design::{Node, ToolDesign};
use crate::validate::{DesignErrors, MAX_SIZE, MIN_SIZE, Rule};

/// Half-width of the range of an attach offset that starts at zero, metres.
pub const MIN_OFFSET_RANGE: f64 = 0.02;
/// Half-width of the range of the placement position, metres (as the trajectory's moves).
pub const PLACEMENT_RANGE: f64 = 0.2;
/// Half-width of the range of the placement angles, degrees.
pub const EULER_RANGE: f64 = 180.0;

/// One optimisable scalar with its initial value and bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// A stable name such as `parts.handle.radius` or `placement.pos[2]`.
    pub name: String,
    pub value: f64,
    pub lower: f64,
    pub upper: f64,
}

impl Parameter {
    /// Sizes may shrink to half and grow to double, within the absolute size limits.
    fn size(name: String, s0: f64) -> Parameter {
        Parameter {
            name,
            value: s0,
            lower: (0.5 * s0).max(MIN_SIZE),
            upper: (2.0 * s0).min(MAX_SIZE),
        }
    }

    /// Signed quantities (offsets) move by up to their own magnitude, at least `min_range`.
    fn signed(name: String, s0: f64, min_range: f64) -> Parameter {
        let w = s0.abs().max(min_range);
        Parameter { name, value: s0, lower: s0 - w, upper: s0 + w }
    }

    fn centred(name: String, s0: f64, range: f64) -> Parameter {
        Parameter { name, value: s0, lower: s0 - range, upper: s0 + range }
    }
}

impl ToolDesign {
    /// Every optimisable scalar: part sizes, attach offsets and the placement.
    pub fn parameters(&self) -> Vec<Parameter> {
        let mut out = Vec::new();
        for part in &self.parts {
            for (name, &v) in part.geom.parameter_names().iter().zip(&part.parameters) {
                out.push(Parameter::size(format!("parts.{}.{name}", part.name), v));
            }
        }
        // A design is small; walking a copy keeps one walker for reading and writing.
        for (path, offset) in self.clone().attach_offsets() {
            for (k, &v) in offset.iter().enumerate() {
                out.push(Parameter::signed(format!("{path}.offset[{k}]"), v, MIN_OFFSET_RANGE));
            }
        }
        let p = &self.placement;
        for k in 0..3 {
            out.push(Parameter::centred(format!("placement.pos[{k}]"), p.pos[k], PLACEMENT_RANGE));
        }
        for k in 0..3 {
            out.push(Parameter::centred(format!("placement.euler[{k}]"), p.euler[k], EULER_RANGE));
        }
        for k in 0..3 {
            out.push(Parameter::size(format!("placement.scale[{k}]"), p.scale[k]));
        }
        out
    }

    /// The design with its parameters set from `values` (in the order of
    /// [`ToolDesign::parameters`]), checked against the bounds and validated.
    pub fn with_parameters(&self, values: &[f64]) -> Result<ToolDesign, DesignErrors> {
        let params = self.parameters();
        if values.len() != params.len() {
            return Err(DesignErrors::single(
                "parameters",
                Rule::ParameterCount { expected: params.len(), got: values.len() },
            ));
        }
        let mut errors = Vec::new();
        for (p, &v) in params.iter().zip(values) {
            let rule = if !v.is_finite() {
                Some(Rule::NotFinite)
            } else if v < p.lower || v > p.upper {
                Some(Rule::OutOfRange { value: v, min: p.lower, max: p.upper })
            } else {
                None
            };
            if let Some(rule) = rule {
                errors.push(crate::validate::DesignError { path: p.name.clone(), rule });
            }
        }
        if !errors.is_empty() {
            return Err(DesignErrors(errors));
        }
        let mut out = self.clone();
        let mut it = values.iter().copied();
        let mut next = || it.next().unwrap_or(f64::NAN);
        for part in &mut out.parts {
            part.parameters.iter_mut().for_each(|v| *v = next());
        }
        for (_, offset) in out.attach_offsets() {
            offset.iter_mut().for_each(|v| *v = next());
        }
        let p = &mut out.placement;
        p.pos
            .iter_mut()
            .chain(p.euler.iter_mut())
            .chain(p.scale.iter_mut())
            .for_each(|v| *v = next());
        out.validate()?;
        Ok(out)
    }

    /// Every attach node's offset with its JSON path, in parameter order: named nodes in
    /// name order, then the root, each tree depth-first. The one walk both directions use.
    fn attach_offsets(&mut self) -> Vec<(String, &mut [f64; 2])> {
        fn walk<'a>(path: String, node: &'a mut Node, out: &mut Vec<(String, &'a mut [f64; 2])>) {
            match node {
                Node::Ref(_) => {}
                Node::Move { of, .. } => walk(format!("{path}.move.of"), of, out),
                Node::Rotate { of, .. } => walk(format!("{path}.rotate.of"), of, out),
                Node::Rescale { of, .. } => walk(format!("{path}.rescale.of"), of, out),
                Node::RotateToAlign { of } => walk(format!("{path}.rotate_to_align.of"), of, out),
                Node::Union(children) => {
                    for (k, c) in children.iter_mut().enumerate() {
                        walk(format!("{path}.union[{k}]"), c, out);
                    }
                }
                Node::Subtract { base, minus } => {
                    walk(format!("{path}.subtract.base"), base, out);
                    walk(format!("{path}.subtract.minus"), minus, out);
                }
                Node::Attach { base, part, offset, .. } => {
                    out.push((format!("{path}.attach"), offset));
                    walk(format!("{path}.attach.base"), base, out);
                    walk(format!("{path}.attach.part"), part, out);
                }
            }
        }
        let mut out = Vec::new();
        let assembly = &mut self.assembly;
        for (name, node) in assembly.nodes.iter_mut() {
            walk(format!("assembly.nodes.{name}"), node, &mut out);
        }
        walk("assembly.root".to_string(), &mut assembly.root, &mut out);
        out
    }
}
