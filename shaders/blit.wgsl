// Shows the renderer's linear offscreen image in the viewer window: a fullscreen
// triangle that reads the image texel under each window pixel (scaled to fit), encodes
// sRGB when the window's format does not, and fills the background.

struct Blit {
    image_size: vec2<f32>,   // offscreen image, pixels
    window_size: vec2<f32>,  // window, pixels
    encode_srgb: u32,        // 1: the window format is linear, encode here
    pad: u32,
    background: vec2<f32>,   // grey level, unused
}

@group(0) @binding(0) var<uniform> B: Blit;
@group(0) @binding(1) var image: texture_2d<f32>;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.0, 1.0);
}

fn to_srgb(c: f32) -> f32 {
    let x = clamp(c, 0.0, 1.0);
    if (x <= 0.0031308) {
        return x * 12.92;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let scale = min(B.window_size.x / B.image_size.x, B.window_size.y / B.image_size.y);
    let offset = 0.5 * (B.window_size - B.image_size * scale);
    let q = (p.xy - offset) / scale;
    var c = vec3<f32>(B.background.x);
    if (q.x >= 0.0 && q.y >= 0.0 && q.x < B.image_size.x && q.y < B.image_size.y) {
        let t = textureLoad(image, vec2<i32>(q), 0);
        c = t.rgb + (1.0 - t.a) * vec3<f32>(B.background.x);
    }
    if (B.encode_srgb == 1u) {
        c = vec3<f32>(to_srgb(c.r), to_srgb(c.g), to_srgb(c.b));
    }
    return vec4<f32>(c, 1.0);
}
