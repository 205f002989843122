// Shared by every pipeline: the camera and the lights, all in world space.
struct Frame {
    view_proj: mat4x4<f32>,
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    // xyz: the eye for perspective cameras, the viewing direction (towards the eye) for
    // orthographic ones; w: 1 for orthographic.
    eye: vec4<f32>,
    key_light: vec4<f32>,
    fill_light: vec4<f32>,
    background: vec4<f32>,
    // Grid plane: origin, two unit axes in the plane, fade radius in w of origin.
    grid_origin: vec4<f32>,
    grid_u: vec4<f32>,
    grid_v: vec4<f32>,
    grid_colour: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

fn towards_eye(world: vec3<f32>) -> vec3<f32> {
    if frame.eye.w > 0.5 {
        return normalize(frame.eye.xyz);
    }
    return normalize(frame.eye.xyz - world);
}

// Blinn-Phong with a key light, a fill light and a sky/ground ambient term, in linear RGB.
fn shade(base: vec3<f32>, n_in: vec3<f32>, world: vec3<f32>) -> vec3<f32> {
    let v = towards_eye(world);
    var n = normalize(n_in);
    // Open or inward-facing surfaces are lit from the side the camera sees.
    if dot(n, v) < 0.0 {
        n = -n;
    }
    let sky = mix(vec3<f32>(0.55, 0.5, 0.45), vec3<f32>(1.0, 1.0, 1.0), n.z * 0.5 + 0.5);
    let ambient = 0.30 * sky;
    let k = frame.key_light.xyz;
    let f = frame.fill_light.xyz;
    let diffuse = 0.70 * max(dot(n, k), 0.0) + 0.30 * max(dot(n, f), 0.0);
    let h = normalize(k + v);
    let specular = 0.22 * pow(max(dot(n, h), 0.0), 40.0);
    return base * (ambient + diffuse) + vec3<f32>(specular);
}
