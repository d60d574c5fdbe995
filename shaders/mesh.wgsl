// Lit, vertex-coloured triangles: one directional light over a hemisphere ambient. Colours are
// linear light; the target is plain 8-bit RGBA, so the output is encoded to sRGB here.
//
// The light and the encoding are worked out per vertex and interpolated: the software driver
// runs the fragment stage for every covered pixel, and a `pow` and two normalisations there were
// a sixth of a 1280×720 frame. On a flat face (boxes, plates, obstacles) every vertex has the
// face's normal, so each pixel comes out exactly as shaded per pixel; on the round parts
// (cylinders, pins, tubes), tessellated finely, the two differ by a few levels on a few hundred
// pixels of a picture.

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
    // Lit and encoded to sRGB; alpha as given.
    @location(0) color: vec4<f32>,
};

fn encode_srgb(c: vec3<f32>) -> vec3<f32> {
    let low = c * 12.92;
    let high = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(high, low, c <= vec3<f32>(0.0031308));
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = globals.view_proj * vec4<f32>(v.position, 1.0);
    let n = normalize(v.normal);
    let l = normalize(globals.light_dir.xyz);
    // Two-sided: meshes and slabs may be seen from behind.
    let diffuse = abs(dot(n, l));
    let ambient = 0.45 + 0.15 * n.y;
    let shade = clamp(ambient + 0.55 * diffuse, 0.0, 1.2);
    out.color = vec4<f32>(encode_srgb(clamp(v.color.rgb * shade, vec3<f32>(0.0), vec3<f32>(1.0))), v.color.a);
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    return v.color;
}
