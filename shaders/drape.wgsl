// drape's GPU shading: the same math as the CPU renderer, line for line.
//
//   frames      src/surface/mod.rs (Surface::frame_at), src/surface/heightfield.rs
//               (gradient, gradient_at_uv), src/tangent.rs (orthonormal_tangent)
//   layers      src/perturb.rs (LayerMaps::sample, modulated_normal), src/grid.rs (footprint)
//   colour      src/cpu/mod.rs (Shading::od_at), src/colormap.rs (ColorMap::eval)
//   Phong       src/shade.rs (phong)
//
// Holes and missing data are sentinels below -1e37 (WGSL may assume NaN never occurs).

const HOLE: f32 = -1.0e37;
const MAX_LIGHTS: u32 = 4u;
const MAX_LAYERS: u32 = 8u;

struct Light {
    dir: vec4<f32>,        // xyz: unit direction toward the light, world space
    intensity: vec4<f32>,  // rgb: Ip
}

struct LayerInfo {
    width: u32,
    height: u32,
    offset: u32,           // first texel in `layer_texels`
    gain: f32,
}

struct Params {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,        // xyz: eye position, metres
    forward: vec4<f32>,    // xyz: unit view direction; w: 1 orthographic, 0 perspective
    ambient: vec4<f32>,    // rgb: Ia
    od: vec4<f32>,         // rgb: Od
    os: vec4<f32>,         // rgb: Os
    coeffs: vec4<f32>,     // ka, kd, ks, n
    lights: array<Light, 4>,
    light_count: u32,
    layer_count: u32,
    frames: u32,           // 0 vertex frames, 1 heightfield analytic, 2 Mitsuba (mesh), 3 Mitsuba (heightfield)
    aov: u32,              // 0 shading, 1 world normal
    hf_size: vec4<u32>,    // heightfield width, height; colour grid width, height (0: none)
    hf_cell: vec4<f32>,    // dx, dy (metres), exaggeration, unused
    layers: array<LayerInfo, 8>,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> elevation: array<f32>;
@group(0) @binding(2) var<storage, read> layer_texels: array<vec4<f32>>; // dx, dy, F, 0
@group(0) @binding(3) var<storage, read> color_t: array<f32>;
@group(0) @binding(4) var<storage, read> lut: array<vec4<f32>>;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) tangent: vec4<f32>,
    @location(4) dpdu: vec3<f32>,
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) tangent: vec3<f32>,
    @location(4) @interpolate(flat) handedness: f32,
    @location(5) @interpolate(flat) dpdu: vec3<f32>,
}

@vertex
fn vs(v: VertexIn) -> VertexOut {
    var o: VertexOut;
    o.clip = P.view_proj * vec4<f32>(v.position, 1.0);
    o.world = v.position;
    o.normal = v.normal;
    o.uv = v.uv;
    o.tangent = v.tangent.xyz;
    o.handedness = v.tangent.w;
    o.dpdu = v.dpdu;
    return o;
}

// ---- grids (src/grid.rs) ----

struct Footprint {
    index: vec4<u32>,
    weight: vec4<f32>,
}

fn footprint(width: u32, height: u32, uv: vec2<f32>) -> Footprint {
    let x = clamp(uv.x * f32(width) - 0.5, 0.0, f32(width - 1u));
    let y = clamp(uv.y * f32(height) - 0.5, 0.0, f32(height - 1u));
    let i0 = u32(floor(x));
    let j0 = u32(floor(y));
    let i1 = min(i0 + 1u, width - 1u);
    let j1 = min(j0 + 1u, height - 1u);
    let fx = x - f32(i0);
    let fy = y - f32(j0);
    var f: Footprint;
    f.index = vec4<u32>(j0 * width + i0, j0 * width + i1, j1 * width + i0, j1 * width + i1);
    f.weight = vec4<f32>((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy);
    return f;
}

// ---- heightfield (src/surface/heightfield.rs) ----

fn valid(z: f32) -> bool {
    return z > HOLE;
}

fn hf_z(i: u32, j: u32) -> f32 {
    return elevation[j * P.hf_size.x + i];
}

fn diff(lo_ok: bool, lo: f32, hi_ok: bool, hi: f32, z0: f32, step: f32) -> f32 {
    if (lo_ok && hi_ok) {
        return (hi - lo) / (2.0 * step);
    }
    if (lo_ok) {
        return (z0 - lo) / step;
    }
    if (hi_ok) {
        return (hi - z0) / step;
    }
    return 0.0;
}

// Gradient at cell (i, j); w = 0 in a hole.
fn hf_gradient(i: u32, j: u32) -> vec3<f32> {
    let w = P.hf_size.x;
    let h = P.hf_size.y;
    let z0 = hf_z(i, j);
    if (!valid(z0)) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    var left = HOLE * 2.0;
    var right = HOLE * 2.0;
    var up = HOLE * 2.0;
    var down = HOLE * 2.0;
    if (i > 0u) { left = hf_z(i - 1u, j); }
    if (i + 1u < w) { right = hf_z(i + 1u, j); }
    if (j > 0u) { up = hf_z(i, j - 1u); }
    if (j + 1u < h) { down = hf_z(i, j + 1u); }
    let gx = diff(valid(left), left, valid(right), right, z0, P.hf_cell.x);
    let gy = diff(valid(up), up, valid(down), down, z0, P.hf_cell.y);
    return vec3<f32>(gx, gy, 1.0);
}

// Bilinear gradient from valid cells; w = 0 where all four are holes.
fn hf_gradient_at_uv(uv: vec2<f32>) -> vec3<f32> {
    let fp = footprint(P.hf_size.x, P.hf_size.y, uv);
    var sum = vec2<f32>(0.0, 0.0);
    var wsum = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let idx = fp.index[k];
        let g = hf_gradient(idx % P.hf_size.x, idx / P.hf_size.x);
        if (g.z > 0.0) {
            sum = sum + g.xy * fp.weight[k];
            wsum = wsum + fp.weight[k];
        }
    }
    if (wsum > 0.0) {
        return vec3<f32>(sum / wsum, 1.0);
    }
    return vec3<f32>(0.0, 0.0, 0.0);
}

// ---- frames (src/surface/mod.rs, src/tangent.rs) ----

fn any_orthonormal(n: vec3<f32>) -> vec3<f32> {
    // glam's Vec3::any_orthonormal_vector
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(b, s + n.y * n.y * a, -n.y);
}

fn normalize_or(v: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let l2 = dot(v, v);
    if (l2 > 0.0 && l2 < 3.0e38) {
        return v * inverseSqrt(l2);
    }
    return fallback;
}

// tangent.rs orthonormal_tangent
fn orthonormal_tangent(n: vec3<f32>, t: vec3<f32>) -> vec3<f32> {
    let g = t - n * dot(n, t);
    let gl2 = dot(g, g);
    if (gl2 > 1e-12 * max(dot(t, t), 1e-30) && gl2 > 0.0) {
        return g * inverseSqrt(gl2);
    }
    return any_orthonormal(n);
}

struct Frame {
    t: vec3<f32>,
    b: vec3<f32>,
    n: vec3<f32>,
}

fn heightfield_frame(n: vec3<f32>) -> Frame {
    var f: Frame;
    f.t = normalize_or(vec3<f32>(n.y, -n.x, 0.0), vec3<f32>(1.0, 0.0, 0.0));
    f.b = cross(n, f.t);
    f.n = n;
    return f;
}

fn shading_frame(v: VertexOut) -> Frame {
    let n_interp = normalize_or(v.normal, vec3<f32>(0.0, 1.0, 0.0));
    var n = n_interp;
    if (P.frames == 1u || P.frames == 3u) {
        let g = hf_gradient_at_uv(v.uv);
        if (g.z > 0.0) {
            let e = P.hf_cell.z;
            n = normalize(vec3<f32>(-e * g.x, 1.0, -e * g.y));
        }
    }
    if (P.frames == 2u || P.frames == 3u) {
        var f: Frame;
        f.t = orthonormal_tangent(n, v.dpdu);
        f.b = cross(n, f.t);
        f.n = n;
        return f;
    }
    if (P.frames == 1u) {
        return heightfield_frame(n);
    }
    var f: Frame;
    let w = select(1.0, -1.0, v.handedness < 0.0);
    let t = v.tangent;
    f.t = normalize_or(t - n * dot(n, t), any_orthonormal(n));
    f.b = cross(n, f.t) * w;
    f.n = n;
    return f;
}

// ---- layers (src/perturb.rs) ----

fn tangent_normal(uv: vec2<f32>) -> vec3<f32> {
    var s = vec2<f32>(0.0, 0.0);
    for (var l = 0u; l < P.layer_count; l = l + 1u) {
        let info = P.layers[l];
        let fp = footprint(info.width, info.height, uv);
        var f = 0.0;
        var d = vec2<f32>(0.0, 0.0);
        for (var k = 0u; k < 4u; k = k + 1u) {
            let texel = layer_texels[info.offset + fp.index[k]];
            d = d + texel.xy * fp.weight[k];
            f = f + texel.z * fp.weight[k];
        }
        s = s + (info.gain * f) * d;
    }
    return normalize(vec3<f32>(s.x, s.y, 1.0));
}

// ---- colour (src/cpu/mod.rs, src/colormap.rs) ----

fn od_at(uv: vec2<f32>) -> vec3<f32> {
    if (P.hf_size.z == 0u) {
        return P.od.xyz;
    }
    let fp = footprint(P.hf_size.z, P.hf_size.w, uv);
    var sum = 0.0;
    var wsum = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let t = color_t[fp.index[k]];
        if (valid(t)) {
            sum = sum + t * fp.weight[k];
            wsum = wsum + fp.weight[k];
        }
    }
    if (wsum <= 0.0) {
        return P.od.xyz;
    }
    let t = sum / wsum;
    let x = clamp(t, 0.0, 1.0) * 255.0;
    let i = min(u32(floor(x)), 254u);
    let frac = x - f32(i);
    return mix(lut[i].xyz, lut[i + 1u].xyz, frac);
}

// ---- Phong (src/shade.rs) ----

fn phong(n: vec3<f32>, v: vec3<f32>, od: vec3<f32>) -> vec3<f32> {
    let ka = P.coeffs.x;
    let kd = P.coeffs.y;
    let ks = P.coeffs.z;
    let shininess = P.coeffs.w;
    var c = P.ambient.xyz * ka * od;
    for (var l = 0u; l < P.light_count; l = l + 1u) {
        let dir = P.lights[l].dir.xyz;
        let ndl = dot(n, dir);
        if (ndl > 0.0) {
            let r = 2.0 * ndl * n - dir;
            let rdv = max(dot(r, v), 0.0);
            c = c + P.lights[l].intensity.xyz * (kd * od * ndl + ks * P.os.xyz * pow(rdv, shininess));
        }
    }
    return c;
}

@fragment
fn fs(v: VertexOut) -> @location(0) vec4<f32> {
    let frame = shading_frame(v);
    var view = -P.forward.xyz;
    if (P.forward.w == 0.0) {
        view = normalize(P.eye.xyz - v.world);
    }
    let ts = tangent_normal(v.uv);
    var n = normalize(frame.t * ts.x + frame.b * ts.y + frame.n * ts.z);
    if (dot(frame.n, view) < 0.0) {
        n = n - 2.0 * dot(n, frame.n) * frame.n;
    }
    if (P.aov == 1u) {
        return vec4<f32>(n, 1.0);
    }
    return vec4<f32>(phong(n, view, od_at(v.uv)), 1.0);
}
