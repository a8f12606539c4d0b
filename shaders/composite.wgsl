// Puts the resolved offscreen scene into egui's render pass: one triangle that
// covers the callback's viewport, sampling the scene texture.

struct Composite {
    // 1.0 when the target format is sRGB (the texels must be decoded first).
    decode_srgb: vec4<f32>,
};

@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;
@group(0) @binding(2) var<uniform> params: Composite;

struct Out {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> Out {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: Out;
    out.clip = vec4<f32>(xy * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2<f32>(xy.x, 1.0 - xy.y);
    return out;
}

fn decode(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

@fragment
fn fs_main(v: Out) -> @location(0) vec4<f32> {
    let c = textureSample(scene, scene_sampler, v.uv);
    if (params.decode_srgb.x > 0.5) {
        return vec4<f32>(decode(c.rgb), c.a);
    }
    return c;
}
