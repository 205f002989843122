// Particles as sphere impostors: a camera-facing quad per instance, ray-traced to a sphere
// in the fragment shader, with the sphere's own depth so that particles and meshes overlap
// correctly.
struct InstanceIn {
    @location(0) centre_radius: vec4<f32>,
    @location(1) colour: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    // View-space point on the quad, and the sphere's centre and radius in view space.
    @location(0) on_quad: vec3<f32>,
    @location(1) centre_radius: vec4<f32>,
    @location(2) colour: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32, p: InstanceIn) -> VertexOut {
    var corners = array<vec2<f32>, 4>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, 1.0),
    );
    let r = p.centre_radius.w;
    let centre = (frame.view * vec4<f32>(p.centre_radius.xyz, 1.0)).xyz;
    // A perspective sphere's outline is a little wider than its radius; 1.5 r covers it
    // at any distance the cameras use. The quad sits in front of the sphere.
    let on_quad = centre + vec3<f32>(corners[i] * r * 1.5, r);
    var out: VertexOut;
    out.clip = frame.proj * vec4<f32>(on_quad, 1.0);
    out.on_quad = on_quad;
    out.centre_radius = vec4<f32>(centre, r);
    out.colour = p.colour.rgb;
    return out;
}

struct FragmentOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_main(in: VertexOut) -> FragmentOut {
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
    let clip = frame.proj * vec4<f32>(hit, 1.0);
    var out: FragmentOut;
    out.colour = vec4<f32>(shade(in.colour, n_world, hit_world), 1.0);
    out.depth = clip.z / clip.w;
    return out;
}
