// Lit, vertex-coloured triangles: one directional light over a hemisphere ambient. Colours are
// linear light; the target is plain 8-bit RGBA, so the output is encoded to sRGB here.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: direction towards the light (world), w unused.
    light_dir: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = globals.view_proj * vec4<f32>(v.position, 1.0);
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

fn encode_srgb(c: vec3<f32>) -> vec3<f32> {
    let low = c * 12.92;
    let high = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(high, low, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    let n = normalize(v.normal);
    let l = normalize(globals.light_dir.xyz);
    // Two-sided: meshes and slabs may be seen from behind.
    let diffuse = abs(dot(n, l));
    let ambient = 0.45 + 0.15 * n.y;
    let shade = clamp(ambient + 0.55 * diffuse, 0.0, 1.2);
    return vec4<f32>(encode_srgb(clamp(v.color.rgb * shade, vec3<f32>(0.0), vec3<f32>(1.0))), v.color.a);
}
