// Shows the renderer's linear offscreen image in the viewer window: a fullscreen
// triangle that reads the image texel under each window pixel (scaled to fit), encodes
// sRGB when the window's format does not, and fills the background. The relief contrast
// curve (src/display.rs) is applied to the image's colour first, as the 8-bit encoders do.

struct Blit {
    image_size: vec2<f32>,   // offscreen image, pixels
    window_size: vec2<f32>,  // window, pixels
    encode_srgb: u32,        // 1: the window format is linear, encode here
    pad: u32,
    background: vec2<f32>,   // grey level, unused
    tone: vec4<f32>,         // relief contrast: centre L*, sharpness k, 1 = on, unused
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

// CIE L* of relative luminance y, and back (src/display.rs `lstar`, `luminance_of_lstar`)
fn lstar(y: f32) -> f32 {
    if (y > 216.0 / 24389.0) {
        return 116.0 * pow(y, 1.0 / 3.0) - 16.0;
    }
    return y * 24389.0 / 27.0;
}

fn luminance_of_lstar(l: f32) -> f32 {
    let f = (l + 16.0) / 116.0;
    if (f > 6.0 / 29.0) {
        return f * f * f;
    }
    return l * 27.0 / 24389.0;
}

fn bend(x: f32, k: f32) -> f32 {
    if (k == 0.0) {
        return x;
    }
    return tanh(k * x) / tanh(k);
}

// straight linear colour c with its lightness through the curve (src/display.rs `curve`)
fn relief_tone(c: vec3<f32>) -> vec3<f32> {
    let y = clamp(dot(c, vec3<f32>(0.2126, 0.7152, 0.0722)), 0.0, 1.0);
    if (B.tone.z == 0.0 || y <= 0.0) {
        return c;
    }
    let l = clamp(lstar(y), 0.0, 100.0);
    let m = B.tone.x;
    let k = B.tone.y;
    var o: f32;
    if (l >= m) {
        let room = max(100.0 - m, 1e-6);
        o = m + room * bend((l - m) / room, k);
    } else {
        let room = max(m, 1e-6);
        o = m - room * bend((m - l) / room, k);
    }
    return c * (luminance_of_lstar(o) / y);
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let scale = min(B.window_size.x / B.image_size.x, B.window_size.y / B.image_size.y);
    let offset = 0.5 * (B.window_size - B.image_size * scale);
    let q = (p.xy - offset) / scale;
    var c = vec3<f32>(B.background.x);
    if (q.x >= 0.0 && q.y >= 0.0 && q.x < B.image_size.x && q.y < B.image_size.y) {
        let t = textureLoad(image, vec2<i32>(q), 0);
        var rgb = t.rgb;
        if (t.a > 0.0) {
            rgb = relief_tone(t.rgb / t.a) * t.a;
        }
        c = rgb + (1.0 - t.a) * vec3<f32>(B.background.x);
    }
    if (B.encode_srgb == 1u) {
        c = vec3<f32>(to_srgb(c.r), to_srgb(c.g), to_srgb(c.b));
    }
    return vec4<f32>(c, 1.0);
}
