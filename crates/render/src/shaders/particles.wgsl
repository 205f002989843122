// Particles as sphere impostors: a camera-facing quad per instance at the depth of the
// sphere's nearest point, ray-traced to the sphere in the fragment shader for its outline
// and normal. The fragment shader leaves depth alone, so the depth test runs before it and
// particles hidden behind nearer ones (drawn first, sorted) cost almost nothing; where two
// spheres or a sphere and a mesh cross, the crossing is a flat disc's, not a sphere's.
// One quad (two triangles, six vertices) per particle, read from a storage buffer rather
// than drawn instanced: lavapipe runs an instanced draw one instance at a time, which
// costs ten times more for tens of thousands of four-vertex instances.
struct Particle {
    centre_radius: vec4<f32>,
    colour: vec4<f32>,
};

@group(1) @binding(0) var<storage, read> particles: array<Particle>;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    // View-space point on the quad, and the sphere's centre and radius in view space.
    @location(0) on_quad: vec3<f32>,
    @location(1) centre_radius: vec4<f32>,
    @location(2) colour: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vertex: u32) -> VertexOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let p = particles[vertex / 6u];
    let i = vertex % 6u;
    let r = p.centre_radius.w;
    let centre = (frame.view * vec4<f32>(p.centre_radius.xyz, 1.0)).xyz;
    // An orthographic sphere's outline is its radius; a perspective one's, seen on a plane
    // in front of it, is a little wider off the axis: 1.1 r covers it within the cameras'
    // 30 degree field of view.
    let grow = select(1.1, 1.0, frame.eye.w > 0.5);
    let on_quad = centre + vec3<f32>(corners[i] * r * grow, r);
    var out: VertexOut;
    out.clip = frame.proj * vec4<f32>(on_quad, 1.0);
    out.on_quad = on_quad;
    out.centre_radius = vec4<f32>(centre, r);
    out.colour = p.colour.rgb;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    var origin = vec3<f32>(0.0);
    var dir = normalize(in.on_quad);
    if frame.eye.w > 0.5 {
        origin = vec3<f32>(in.on_quad.xy, 0.0);
        dir = vec3<f32>(0.0, 0.0, -1.0);
    }
    let c = in.centre_radius.xyz;
    let r = in.centre_radius.w;
    let oc = origin - c;
    let b = dot(oc, dir);
    let disc = b * b - (dot(oc, oc) - r * r);
    if disc < 0.0 {
        discard;
    }
    let t = -b - sqrt(disc);
    let hit = origin + t * dir;
    let n_view = (hit - c) / r;
    // Back to world space for the lights (the view matrix is a rigid motion).
    let n_world = (transpose(frame.view) * vec4<f32>(n_view, 0.0)).xyz;
    let hit_world = (transpose(frame.view) * vec4<f32>(hit - frame.view[3].xyz, 0.0)).xyz;
    return vec4<f32>(shade(in.colour, n_world, hit_world), 1.0);
}
