// The measuring grid: one quad on a plane, lines every metre, decimetre and centimetre,
// each level shown only where its lines are far enough apart on screen to read.
struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VertexOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = corners[i] * frame.grid_origin.w;
    let world = frame.grid_origin.xyz + c.x * frame.grid_u.xyz + c.y * frame.grid_v.xyz;
    var out: VertexOut;
    out.clip = frame.view_proj * vec4<f32>(world, 1.0);
    // Plane coordinates in metres from the world origin, so lines fall on round numbers.
    out.uv = vec2<f32>(dot(world, frame.grid_u.xyz), dot(world, frame.grid_v.xyz));
    return out;
}

// Coverage of the lines of one level (0..1), faded in as their spacing grows on screen.
fn level(uv: vec2<f32>, spacing: f32, width_px: f32) -> f32 {
    let c = uv / spacing;
    let fw = max(fwidth(c), vec2<f32>(1e-6));
    let d = abs(fract(c - 0.5) - 0.5) / fw;
    let cover = clamp(width_px * 0.5 + 0.5 - d, vec2<f32>(0.0), vec2<f32>(1.0));
    let apart = 1.0 / max(fw.x, fw.y);
    let fade = clamp((apart - 5.0) / 10.0, 0.0, 1.0);
    return max(cover.x, cover.y) * fade;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let plane = frame.grid_colour.rgb;
    var c = plane;
    c = mix(c, plane * 0.80, level(in.uv, 0.01, 1.0));
    c = mix(c, plane * 0.55, level(in.uv, 0.1, 1.5));
    c = mix(c, plane * 0.25, level(in.uv, 1.0, 2.5));
    // Fade into the background towards the quad's rim, so the plane has no hard edge.
    let r = length(in.uv - vec2<f32>(dot(frame.grid_origin.xyz, frame.grid_u.xyz),
                                     dot(frame.grid_origin.xyz, frame.grid_v.xyz)));
    let rim = smoothstep(0.6 * frame.grid_origin.w, frame.grid_origin.w, r);
    return vec4<f32>(mix(c, frame.background.rgb, rim), 1.0);
}
