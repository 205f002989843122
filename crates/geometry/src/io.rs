//! Mesh import (OBJ, STL, GLB) and export (OBJ, binary STL, GLB).
//!
//! Importers read untrusted bytes: every failure is an error, never a panic, and the result
//! is checked (finite coordinates, indices in range, a triangle cap). GLB is Y-up by the glTF
//! specification and is turned to RobotSmith's Z-up on import; its container and the subset
//! of the glTF document a mesh needs are read here with every index and length checked.

use std::io::{BufReader, Cursor, Write};
use std::path::Path;

use glam::{DMat4, DVec3};

use crate::mesh::Mesh;
use crate::{GeometryError, GeometryResult};

/// Refuse meshes beyond this many triangles: a tool part never needs more.
pub const MAX_IMPORT_TRIANGLES: usize = 5_000_000;

/// A mesh file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Obj,
    Stl,
    Glb,
}

impl Format {
    /// The format named by a file's extension.
    pub fn from_path(path: &Path) -> GeometryResult<Format> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Ok(Format::Obj),
            "stl" => Ok(Format::Stl),
            "glb" => Ok(Format::Glb),
            _ => Err(GeometryError::UnknownFormat(path.display().to_string())),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Stl => "stl",
            Format::Glb => "glb",
        }
    }
}

/// Read a mesh file, choosing the format by extension.
pub fn load(path: &Path) -> GeometryResult<Mesh> {
    let format = Format::from_path(path)?;
    let bytes =
        std::fs::read(path).map_err(|e| GeometryError::Io(path.display().to_string(), e))?;
    import(&bytes, format)
}

/// Parse mesh bytes of a known format.
pub fn import(bytes: &[u8], format: Format) -> GeometryResult<Mesh> {
    let mesh = match format {
        Format::Obj => import_obj(bytes),
        Format::Stl => import_stl(bytes),
        Format::Glb => import_glb(bytes),
    }
    .map_err(|reason| GeometryError::Import { format: format.name(), reason })?;
    check_imported(mesh).map_err(|reason| GeometryError::Import { format: format.name(), reason })
}

fn check_imported(mesh: Mesh) -> Result<Mesh, String> {
    if mesh.triangles.is_empty() {
        return Err("the file holds no triangles".into());
    }
    if mesh.triangles.len() > MAX_IMPORT_TRIANGLES {
        return Err(format!(
            "{} triangles is more than the limit of {MAX_IMPORT_TRIANGLES}",
            mesh.triangles.len()
        ));
    }
    if let Some(i) = mesh.vertices.iter().position(|v| !v.is_finite()) {
        return Err(format!("vertex {i} has a coordinate that is not a finite number"));
    }
    let n = mesh.vertices.len() as u32;
    if let Some(t) = mesh.triangles.iter().position(|t| t.iter().any(|&i| i >= n)) {
        return Err(format!("triangle {t} refers to a vertex that does not exist"));
    }
    Ok(mesh)
}

fn import_obj(bytes: &[u8]) -> Result<Mesh, String> {
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let (models, _) = tobj::load_obj_buf(&mut BufReader::new(bytes), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| e.to_string())?;
    let mut mesh = Mesh::default();
    for model in models {
        let m = &model.mesh;
        if !m.positions.len().is_multiple_of(3) || !m.indices.len().is_multiple_of(3) {
            return Err(format!("object '{}' has a partial vertex or face", model.name));
        }
        let vertices = m
            .positions
            .chunks_exact(3)
            .map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into()))
            .collect();
        let triangles = m.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let part = check_imported(Mesh::new(vertices, triangles))
            .map_err(|e| format!("object '{}': {e}", model.name))?;
        mesh.append(&part);
    }
    Ok(mesh)
}

fn import_stl(bytes: &[u8]) -> Result<Mesh, String> {
    let indexed = stl_io::read_stl(&mut Cursor::new(bytes)).map_err(|e| e.to_string())?;
    let vertices = indexed
        .vertices
        .iter()
        .map(|v| DVec3::new(v[0].into(), v[1].into(), v[2].into()))
        .collect();
    let n = indexed.vertices.len();
    let mut triangles = Vec::with_capacity(indexed.faces.len());
    for (i, f) in indexed.faces.iter().enumerate() {
        if f.vertices.iter().any(|&v| v >= n) {
            return Err(format!("facet {i} refers to a vertex that does not exist"));
        }
        triangles.push(f.vertices.map(|v| v as u32));
    }
    Ok(Mesh::new(vertices, triangles))
}

/// The rotation from glTF's Y-up frame to RobotSmith's Z-up frame: +90 degrees about X.
pub fn y_up_to_z_up(v: DVec3) -> DVec3 {
    DVec3::new(v.x, -v.z, v.y)
}

/// The chunks of a GLB container: the JSON document and the optional binary buffer, with
/// every length checked against the bytes.
fn glb_chunks(bytes: &[u8]) -> Result<(&[u8], &[u8]), String> {
    let word = |at: usize| -> Result<u32, String> {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or_else(|| format!("the file ends inside a header at byte {at}"))
    };
    if bytes.get(0..4) != Some(b"glTF".as_slice()) {
        return Err("not a GLB file (no 'glTF' magic)".into());
    }
    if word(4)? != 2 {
        return Err(format!("GLB version {} is not 2", word(4)?));
    }
    let total = word(8)? as usize;
    if total < 20 || total > bytes.len() {
        return Err(format!("header says {total} bytes but the file has {}", bytes.len()));
    }
    let (mut json, mut bin): (Option<&[u8]>, &[u8]) = (None, &[]);
    let mut at = 12;
    while at + 8 <= total {
        let len = word(at)? as usize;
        if len > total - at - 8 {
            return Err(format!(
                "a chunk at byte {at} claims {len} bytes, past the end of the file"
            ));
        }
        let data = &bytes[at + 8..at + 8 + len];
        match &bytes[at + 4..at + 8] {
            b"JSON" if json.is_none() => json = Some(data),
            b"BIN\0" if bin.is_empty() => bin = data,
            _ => {}
        }
        at += 8 + len;
    }
    Ok((json.ok_or("the file has no JSON chunk")?, bin))
}

/// The part of the glTF 2.0 document a mesh import reads. Indices are looked up with
/// checks here: the gltf crate indexes without them and panics on forged files (found by
/// fuzzing), so its types are not used.
mod gltf_doc {
    use serde::Deserialize;

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Document {
        pub scene: Option<usize>,
        pub scenes: Vec<Scene>,
        pub nodes: Vec<Node>,
        pub meshes: Vec<Mesh>,
        pub accessors: Vec<Accessor>,
        #[serde(rename = "bufferViews")]
        pub buffer_views: Vec<View>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Scene {
        pub nodes: Vec<usize>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Node {
        pub children: Vec<usize>,
        pub mesh: Option<usize>,
        pub matrix: Option<[f64; 16]>,
        pub translation: Option<[f64; 3]>,
        /// A unit quaternion, x y z w.
        pub rotation: Option<[f64; 4]>,
        pub scale: Option<[f64; 3]>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Mesh {
        pub primitives: Vec<Primitive>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Primitive {
        pub attributes: std::collections::BTreeMap<String, usize>,
        pub indices: Option<usize>,
        /// 4 is triangles, the default.
        pub mode: Option<u32>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct Accessor {
        #[serde(rename = "bufferView")]
        pub buffer_view: Option<usize>,
        #[serde(rename = "byteOffset")]
        pub byte_offset: usize,
        #[serde(rename = "componentType")]
        pub component_type: u32,
        pub count: usize,
        #[serde(rename = "type")]
        pub kind: String,
        pub sparse: Option<serde::de::IgnoredAny>,
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(default)]
    pub struct View {
        pub buffer: usize,
        #[serde(rename = "byteOffset")]
        pub byte_offset: usize,
        #[serde(rename = "byteLength")]
        pub byte_length: usize,
        #[serde(rename = "byteStride")]
        pub byte_stride: Option<usize>,
    }
}

fn node_transform(node: &gltf_doc::Node) -> DMat4 {
    if let Some(m) = node.matrix {
        return DMat4::from_cols_array(&m);
    }
    let t = node.translation.map_or(DVec3::ZERO, DVec3::from);
    let r = node.rotation.map_or(glam::DQuat::IDENTITY, |q| {
        glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize()
    });
    let s = node.scale.map_or(DVec3::ONE, DVec3::from);
    DMat4::from_scale_rotation_translation(
        s,
        if r.is_finite() { r } else { glam::DQuat::IDENTITY },
        t,
    )
}

fn import_glb(bytes: &[u8]) -> Result<Mesh, String> {
    let (json, bin) = glb_chunks(bytes)?;
    let doc: gltf_doc::Document =
        serde_json::from_slice(json).map_err(|e| format!("bad JSON chunk: {e}"))?;
    let roots: Vec<usize> = match doc.scene.or(if doc.scenes.is_empty() { None } else { Some(0) }) {
        Some(i) => doc.scenes.get(i).ok_or(format!("scene {i} does not exist"))?.nodes.clone(),
        // No scene: every node that is nobody's child is a root.
        None => {
            let children: std::collections::HashSet<usize> =
                doc.nodes.iter().flat_map(|n| n.children.iter().copied()).collect();
            (0..doc.nodes.len()).filter(|i| !children.contains(i)).collect()
        }
    };
    let mut mesh = Mesh::default();
    let mut stack: Vec<(usize, DMat4, usize)> =
        roots.into_iter().map(|n| (n, DMat4::IDENTITY, 0)).collect();
    // A node may be listed as the child of many; bound the walk, not just its depth.
    let mut visits = 0;
    while let Some((index, parent, depth)) = stack.pop() {
        visits += 1;
        if depth > 64 || visits > 100_000 {
            return Err(
                "the node hierarchy is deeper than 64 levels or has more than 100000 nodes".into(),
            );
        }
        let node = doc.nodes.get(index).ok_or(format!("node {index} does not exist"))?;
        let world = parent * node_transform(node);
        if !world.is_finite() {
            return Err(format!("node {index} has a transform that is not finite"));
        }
        if let Some(m) = node.mesh {
            let m = doc.meshes.get(m).ok_or(format!("mesh {m} does not exist"))?;
            for primitive in &m.primitives {
                if primitive.mode.unwrap_or(4) != 4 {
                    continue;
                }
                let Some(&positions) = primitive.attributes.get("POSITION") else { continue };
                let positions = read_accessor(&doc, positions, bin, Wanted::Positions)?;
                let vertices: Vec<DVec3> = positions
                    .chunks_exact(3)
                    .map(|p| y_up_to_z_up(world.transform_point3(DVec3::new(p[0], p[1], p[2]))))
                    .collect();
                let indices: Vec<u32> = match primitive.indices {
                    Some(i) => read_accessor(&doc, i, bin, Wanted::Indices)?
                        .into_iter()
                        .map(|i| i as u32)
                        .collect(),
                    None => (0..vertices.len() as u32).collect(),
                };
                if !indices.len().is_multiple_of(3) {
                    return Err("a primitive's index count is not a multiple of 3".into());
                }
                let triangles = indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
                let mut part = Mesh::new(vertices, triangles);
                if world.determinant() < 0.0 {
                    part.flip_winding();
                }
                mesh.append(&check_imported(part)?);
                if mesh.triangles.len() > MAX_IMPORT_TRIANGLES {
                    return Err(format!("more than {MAX_IMPORT_TRIANGLES} triangles"));
                }
            }
        }
        stack.extend(node.children.iter().map(|&c| (c, world, depth + 1)));
    }
    Ok(mesh)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wanted {
    /// f32 VEC3.
    Positions,
    /// u8, u16 or u32 SCALAR.
    Indices,
}

/// Read an accessor's elements from the binary chunk, checking every index, offset and
/// length against the data.
fn read_accessor(
    doc: &gltf_doc::Document,
    index: usize,
    bin: &[u8],
    wanted: Wanted,
) -> Result<Vec<f64>, String> {
    let which = format!("accessor {index}");
    let accessor = doc.accessors.get(index).ok_or(format!("{which} does not exist"))?;
    if accessor.sparse.is_some() {
        return Err(format!("{which} is sparse, which is not supported"));
    }
    // glTF component types: 5121 u8, 5123 u16, 5125 u32, 5126 f32.
    let (components, size) = match (wanted, accessor.kind.as_str(), accessor.component_type) {
        (Wanted::Positions, "VEC3", 5126) => (3, 4),
        (Wanted::Indices, "SCALAR", 5121) => (1, 1),
        (Wanted::Indices, "SCALAR", 5123) => (1, 2),
        (Wanted::Indices, "SCALAR", 5125) => (1, 4),
        (_, kind, t) => {
            return Err(format!("{which} holds {kind} of component type {t}, not {wanted:?}"));
        }
    };
    let view_index = accessor.buffer_view.ok_or(format!("{which} has no buffer view"))?;
    let view = doc
        .buffer_views
        .get(view_index)
        .ok_or(format!("buffer view {view_index} does not exist"))?;
    if view.buffer != 0 {
        return Err(format!(
            "{which} points at buffer {}; only the GLB's own buffer 0 is read",
            view.buffer
        ));
    }
    let element = components * size;
    let stride = view.byte_stride.unwrap_or(element);
    let count = accessor.count;
    if stride < element || count == 0 || count > 3 * MAX_IMPORT_TRIANGLES {
        return Err(format!(
            "{which} has a stride of {stride} or a count of {count} that cannot be read"
        ));
    }
    let out_of_range = || format!("{which} reaches past the end of the binary chunk");
    let view_end = view.byte_offset.checked_add(view.byte_length).ok_or_else(out_of_range)?;
    let data = bin.get(view.byte_offset..view_end).ok_or_else(out_of_range)?;
    let last = stride
        .checked_mul(count - 1)
        .and_then(|x| x.checked_add(accessor.byte_offset))
        .and_then(|x| x.checked_add(element))
        .ok_or_else(out_of_range)?;
    if last > data.len() {
        return Err(out_of_range());
    }
    let mut out = Vec::with_capacity(count * components);
    for e in 0..count {
        let at = accessor.byte_offset + e * stride;
        for c in 0..components {
            let b = &data[at + c * size..at + (c + 1) * size];
            out.push(match size {
                1 => f64::from(b[0]),
                2 => f64::from(u16::from_le_bytes([b[0], b[1]])),
                _ if wanted == Wanted::Positions => {
                    f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                }
                _ => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            });
        }
    }
    Ok(out)
}

/// Wavefront OBJ text.
pub fn to_obj(mesh: &Mesh) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(mesh.vertices.len() * 40 + mesh.triangles.len() * 24);
    s.push_str("# robotsmith tool mesh, metres, Z up\n");
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {:.9} {:.9} {:.9}", v.x, v.y, v.z);
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

/// Binary STL bytes (single precision, as the format is).
pub fn to_stl(mesh: &Mesh) -> Vec<u8> {
    let triangles: Vec<stl_io::Triangle> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.triangle(t);
            let n = (b - a).cross(c - a).normalize_or_zero();
            let f = |v: DVec3| stl_io::Vector::new([v.x as f32, v.y as f32, v.z as f32]);
            stl_io::Triangle { normal: f(n), vertices: [f(a), f(b), f(c)] }
        })
        .collect();
    let mut out = Vec::with_capacity(84 + 50 * triangles.len());
    // Writing to a Vec cannot fail.
    let _ = stl_io::write_stl(&mut out, triangles.iter());
    out
}

/// One mesh of a GLB file: a node of its own with a plain material (an sRGB colour).
#[derive(Debug, Clone, Copy)]
pub struct GlbPart<'a> {
    pub name: &'a str,
    pub mesh: &'a Mesh,
    pub srgb: [u8; 3],
}

/// A binary glTF 2.0 file (GLB) of the parts, each a node with one indexed triangle
/// primitive and its own material; turned from RobotSmith's Z-up to glTF's Y-up, metres.
/// Parts with no triangles are left out. Normals are not written: a glTF reader makes flat
/// ones, as the specification asks.
pub fn to_glb(parts: &[GlbPart<'_>]) -> Vec<u8> {
    use serde_json::json;
    let z_up_to_y_up = |v: DVec3| DVec3::new(v.x, v.z, -v.y);
    // sRGB to the linear factors glTF's baseColorFactor is in.
    let linear = |c: u8| {
        let c = f64::from(c) / 255.0;
        if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
    };
    let mut bin: Vec<u8> = Vec::new();
    let (mut nodes, mut meshes, mut materials) = (Vec::new(), Vec::new(), Vec::new());
    let (mut accessors, mut views) = (Vec::new(), Vec::new());
    for part in parts.iter().filter(|p| !p.mesh.triangles.is_empty()) {
        let k = meshes.len();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let start = bin.len();
        for v in &part.mesh.vertices {
            let p = z_up_to_y_up(*v).as_vec3().to_array();
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
                bin.extend_from_slice(&p[a].to_le_bytes());
            }
        }
        views.push(json!({ "buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": 34962 }));
        accessors.push(json!({
            "bufferView": views.len() - 1, "componentType": 5126, "count": part.mesh.vertices.len(),
            "type": "VEC3", "min": lo, "max": hi,
        }));
        let start = bin.len();
        for t in &part.mesh.triangles {
            for i in t {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        views.push(json!({ "buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": 34963 }));
        accessors.push(json!({
            "bufferView": views.len() - 1, "componentType": 5125,
            "count": part.mesh.triangles.len() * 3, "type": "SCALAR",
        }));
        let [r, g, b] = part.srgb.map(linear);
        materials.push(json!({
            "name": part.name,
            "pbrMetallicRoughness": { "baseColorFactor": [r, g, b, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8 },
        }));
        meshes.push(json!({
            "name": part.name,
            "primitives": [{ "attributes": { "POSITION": 2 * k }, "indices": 2 * k + 1, "material": k, "mode": 4 }],
        }));
        nodes.push(json!({ "name": part.name, "mesh": k }));
    }
    let node_ids: Vec<usize> = (0..nodes.len()).collect();
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": "robotsmith" },
        "scene": 0,
        "scenes": [{ "nodes": node_ids }],
        "nodes": nodes,
    });
    if !meshes.is_empty() {
        doc["meshes"] = json!(meshes);
        doc["materials"] = json!(materials);
        doc["accessors"] = json!(accessors);
        doc["bufferViews"] = json!(views);
        doc["buffers"] = json!([{ "byteLength": bin.len() }]);
    }
    let mut text = doc.to_string().into_bytes();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let mut out = Vec::with_capacity(total);
    let word = |out: &mut Vec<u8>, w: usize| out.extend_from_slice(&(w as u32).to_le_bytes());
    out.extend_from_slice(b"glTF");
    word(&mut out, 2);
    word(&mut out, total);
    word(&mut out, text.len());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    if !bin.is_empty() {
        word(&mut out, bin.len());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

/// Write a mesh to a file, the format chosen by extension.
pub fn save(mesh: &Mesh, path: &Path) -> GeometryResult<()> {
    let bytes = match Format::from_path(path)? {
        Format::Obj => to_obj(mesh).into_bytes(),
        Format::Stl => to_stl(mesh),
        Format::Glb => to_glb(&[GlbPart { name: "mesh", mesh, srgb: [200, 200, 200] }]),
    };
    let io = |e| GeometryError::Io(path.display().to_string(), e);
    let mut file = std::fs::File::create(path).map_err(io)?;
    file.write_all(&bytes).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::topology;
    use crate::primitives::Primitive;

    #[test]
    fn obj_and_stl_round_trip_keep_the_solid() {
        let m = Primitive::Tube { outer_radius: 0.03, length: 0.1, thickness: 0.004 }.mesh(32);
        let from_obj = import(to_obj(&m).as_bytes(), Format::Obj).unwrap();
        assert_eq!(from_obj.face_count(), m.face_count());
        assert!(topology(&from_obj).watertight);
        assert!((from_obj.volume() - m.volume()).abs() < 1e-9);
        let from_stl = import(&to_stl(&m), Format::Stl).unwrap();
        assert!(topology(&from_stl).watertight, "stl import welds the repeated corners");
        assert!((from_stl.volume() - m.volume()).abs() / m.volume() < 1e-5);
    }

    #[test]
    fn bad_bytes_are_errors_that_name_the_format() {
        for (bytes, format) in [
            (&b"v 0 0 0\nf 1 2 3\n"[..], Format::Obj),
            (&b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"[..], Format::Obj),
            (&b"solid x\nfacet normal 0 0 1\n"[..], Format::Stl),
            (&b"glTF\x02\x00\x00\x00"[..], Format::Glb),
            (&b""[..], Format::Stl),
        ] {
            let err = import(bytes, format).unwrap_err().to_string();
            assert!(err.contains(format.name()), "{err}");
        }
    }

    #[test]
    fn y_up_becomes_z_up() {
        assert_eq!(y_up_to_z_up(DVec3::Y), DVec3::Z);
        assert_eq!(y_up_to_z_up(DVec3::Z), -DVec3::Y);
        assert_eq!(y_up_to_z_up(DVec3::X), DVec3::X);
    }
}
