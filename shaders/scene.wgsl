// The 3D scene of the viewport: lit triangles (bones, skinned meshes, marker
// spheres) and unlit lines (grid, correspondence). Drawn into an offscreen
// multisampled colour + depth target; `composite.wgsl` puts it on screen.

struct Frame {
    clip_from_world: mat4x4<f32>,
    // xyz: direction towards the key light, in world space.
    light_dir: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

struct LitIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct LitOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_lit(v: LitIn) -> LitOut {
    var out: LitOut;
    out.clip = frame.clip_from_world * vec4<f32>(v.position, 1.0);
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

// Colours are linear; the offscreen target is sRGB-encoded by hand so the
// composite pass can copy texels whatever the surface format.
fn encode_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_lit(v: LitOut) -> @location(0) vec4<f32> {
    let n = normalize(v.normal);
    let l = normalize(frame.light_dir.xyz);
    // Key light plus a hemispheric fill, so the unlit side still reads.
    let key = max(dot(n, l), 0.0);
    let fill = 0.35 + 0.25 * n.y;
    let shade = clamp(0.75 * key + fill, 0.0, 1.3);
    return vec4<f32>(encode_srgb(v.color.rgb * shade), v.color.a);
}

struct LineIn {
    @location(0) position: vec3<f32>,
    @location(1) color: vec4<f32>,
};

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_line(v: LineIn) -> LineOut {
    var out: LineOut;
    out.clip = frame.clip_from_world * vec4<f32>(v.position, 1.0);
    out.color = v.color;
    return out;
}

@fragment
fn fs_line(v: LineOut) -> @location(0) vec4<f32> {
    return vec4<f32>(encode_srgb(v.color.rgb), v.color.a);
}
