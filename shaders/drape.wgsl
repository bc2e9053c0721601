// drape's GPU shading: the same math as the CPU renderer, line for line; every function
// names its Rust twin. Conventions: docs/design.md (§3 frames, §4 layers, §5 shading,
// §7 what is shared with Rust).
//
//   frames      src/surface/mod.rs (Surface::frame_at), src/surface/heightfield.rs
//               (gradient_at_uv; per-cell gradients come from the CPU), src/surface/tangent.rs
//   layers      src/perturb.rs (LayerMaps::sample, LayerStack::tangent_normal), src/grid.rs (footprint)
//   colour      src/shade/mod.rs (Shading::od_at), src/colormap.rs (ColorMap::eval)
//   shading     src/shade/mod.rs (world_shading_normal, shade_point), src/shade/phong.rs (phong)
//
// The constants and structs below are mirrored by src/gpu/shared.rs (same names, same
// values and layouts; tests/gpu.rs checks them with naga).

// Holes and missing data are this sentinel or below (WGSL may assume NaN never occurs).
const HOLE: f32 = -1.0e37;
const MAX_LIGHTS: u32 = 4u;
const MAX_LAYERS: u32 = 8u;
// entries of a colour map's table (src/colormap.rs LUT_SIZE)
const LUT_SIZE: u32 = 256u;
// Params.frames
const FRAMES_VERTEX: u32 = 0u;
const FRAMES_HEIGHTFIELD: u32 = 1u;
const FRAMES_MITSUBA_MESH: u32 = 2u;
const FRAMES_MITSUBA_HEIGHTFIELD: u32 = 3u;
// LayerInfo.kind
const LAYER_MAPS: u32 = 0u;
const LAYER_BAKED: u32 = 1u;
// Params.brdf.x
const BRDF_PHONG: f32 = 0.0;
const BRDF_COOK_TORRANCE: f32 = 1.0;
// Params.aov
const AOV_SHADING: u32 = 0u;
const AOV_NORMAL: u32 = 1u;

struct Light {
    dir: vec4<f32>,        // xyz: unit direction toward the light, world space
    intensity: vec4<f32>,  // rgb: Ip
}

struct LayerInfo {
    width: u32,
    height: u32,
    kind: u32,             // LAYER_MAPS: (dx, dy, F); LAYER_BAKED: tangent-space normal (x, y, z)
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
    lights: array<Light, MAX_LIGHTS>,
    light_count: u32,
    layer_count: u32,
    frames: u32,           // one of FRAMES_*
    aov: u32,              // AOV_SHADING or AOV_NORMAL
    hf_size: vec4<u32>,    // heightfield width, height; colour grid width, height (0: none)
    hf_cell: vec4<f32>,    // dx, dy (metres), exaggeration; 1 when material_t holds data, else 0
    layers: array<LayerInfo, MAX_LAYERS>,
    vary_lo: vec4<f32>,    // ka, kd, ks, n at t = 0 (material_t; the constants where not driven)
    vary_hi: vec4<f32>,    // ka, kd, ks, n at t = 1
    brdf: vec4<f32>,       // x: BRDF_PHONG or BRDF_COOK_TORRANCE (coeffs.w, vary_*.w: n or roughness)
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var gradients: texture_2d<f32>;   // rg: (dz/dX, dz/dZ) per cell (r = HOLE in holes)
@group(0) @binding(2) var color_t: texture_2d<f32>;     // r: Od's t, g: Os's t, 0..1 (HOLE: no data)
@group(0) @binding(3) var<storage, read> lut: array<vec4<f32>>;  // Od's table, then Os's
@group(0) @binding(12) var material_t: texture_2d<f32>; // ka, kd, ks, n t, 0..1 (HOLE: constant)
// one texture per layer: r, g = (dx, dy), b = F, a = spread (0 unless filtered)
@group(0) @binding(4) var layer0: texture_2d<f32>;
@group(0) @binding(5) var layer1: texture_2d<f32>;
@group(0) @binding(6) var layer2: texture_2d<f32>;
@group(0) @binding(7) var layer3: texture_2d<f32>;
@group(0) @binding(8) var layer4: texture_2d<f32>;
@group(0) @binding(9) var layer5: texture_2d<f32>;
@group(0) @binding(10) var layer6: texture_2d<f32>;
@group(0) @binding(11) var layer7: texture_2d<f32>;

fn layer_texel(l: u32, at: vec2<i32>) -> vec4<f32> {
    switch l {
        case 0u: { return textureLoad(layer0, at, 0); }
        case 1u: { return textureLoad(layer1, at, 0); }
        case 2u: { return textureLoad(layer2, at, 0); }
        case 3u: { return textureLoad(layer3, at, 0); }
        case 4u: { return textureLoad(layer4, at, 0); }
        case 5u: { return textureLoad(layer5, at, 0); }
        case 6u: { return textureLoad(layer6, at, 0); }
        default: { return textureLoad(layer7, at, 0); }
    }
}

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
    i: vec2<i32>,          // columns i0, i1
    j: vec2<i32>,          // rows j0, j1
    weight: vec4<f32>,     // (i0,j0), (i1,j0), (i0,j1), (i1,j1)
}

// Texel k of a footprint (k = 0..3 in weight order).
fn corner(f: Footprint, k: u32) -> vec2<i32> {
    return vec2<i32>(f.i[k & 1u], f.j[k >> 1u]);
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
    f.i = vec2<i32>(i32(i0), i32(i1));
    f.j = vec2<i32>(i32(j0), i32(j1));
    f.weight = vec4<f32>((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy);
    return f;
}

// ---- heightfield (src/surface/heightfield.rs) ----

fn valid(z: f32) -> bool {
    return z > HOLE;
}

// Gradient at a cell, precomputed on the CPU (HeightField::gradients); w = 0 in a hole.
fn hf_gradient(at: vec2<i32>) -> vec3<f32> {
    let g = textureLoad(gradients, at, 0).rg;
    if (!valid(g.x)) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    return vec3<f32>(g, 1.0);
}

// Bilinear gradient from valid cells; w = 0 where all four are holes.
fn hf_gradient_at_uv(uv: vec2<f32>) -> vec3<f32> {
    let fp = footprint(P.hf_size.x, P.hf_size.y, uv);
    var sum = vec2<f32>(0.0, 0.0);
    var wsum = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let g = hf_gradient(corner(fp, k));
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

// ---- frames (src/surface/mod.rs, src/surface/tangent.rs) ----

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

// src/surface/tangent.rs orthonormal_tangent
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
    if (P.frames == FRAMES_HEIGHTFIELD || P.frames == FRAMES_MITSUBA_HEIGHTFIELD) {
        let g = hf_gradient_at_uv(v.uv);
        if (g.z > 0.0) {
            let e = P.hf_cell.z;
            n = normalize(vec3<f32>(-e * g.x, 1.0, -e * g.y));
        }
    }
    if (P.frames == FRAMES_MITSUBA_MESH || P.frames == FRAMES_MITSUBA_HEIGHTFIELD) {
        var f: Frame;
        f.t = orthonormal_tangent(n, v.dpdu);
        f.b = cross(n, f.t);
        f.n = n;
        return f;
    }
    if (P.frames == FRAMES_HEIGHTFIELD) {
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

// LayerStack::tangent_normal_spread: the composed tangent-space normal (xyz) and the
// spread of the normals within the sample (w: sum (g F)^2 spread, each layer's texel w;
// 0 unless the maps are filtered to a footprint)
fn tangent_normal(uv: vec2<f32>) -> vec4<f32> {
    if (P.layer_count == 1u && P.layers[0].kind == LAYER_BAKED) {
        // LayerStack::baked: normalize(bilinear(map))
        let fp = footprint(P.layers[0].width, P.layers[0].height, uv);
        var n = vec3<f32>(0.0, 0.0, 0.0);
        for (var k = 0u; k < 4u; k = k + 1u) {
            n = n + layer_texel(0u, corner(fp, k)).xyz * fp.weight[k];
        }
        return vec4<f32>(normalize_or(n, vec3<f32>(0.0, 0.0, 1.0)), 0.0);
    }
    var s = vec2<f32>(0.0, 0.0);
    var spread = 0.0;
    for (var l = 0u; l < P.layer_count; l = l + 1u) {
        let info = P.layers[l];
        let fp = footprint(info.width, info.height, uv);
        var f = 0.0;
        var d = vec2<f32>(0.0, 0.0);
        var sp = 0.0;
        for (var k = 0u; k < 4u; k = k + 1u) {
            let texel = layer_texel(l, corner(fp, k));
            d = d + texel.xy * fp.weight[k];
            f = f + texel.z * fp.weight[k];
            sp = sp + texel.w * fp.weight[k];
        }
        let g = info.gain * f;
        s = s + g * d;
        spread = spread + (g * g) * sp;
    }
    return vec4<f32>(normalize(vec3<f32>(s.x, s.y, 1.0)), spread);
}

// ---- colour (src/shade/mod.rs, src/colormap.rs) ----

// grid::Footprint::valid_mean on channel `c` of `tex`: x the bilinear mean over the texels
// with data (weights renormalised), y their summed weight (0: none has data).
fn valid_mean(tex: texture_2d<f32>, fp: Footprint, c: u32) -> vec2<f32> {
    var sum = 0.0;
    var wsum = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let t = textureLoad(tex, corner(fp, k), 0)[c];
        if (valid(t)) {
            sum = sum + t * fp.weight[k];
            wsum = wsum + fp.weight[k];
        }
    }
    if (wsum <= 0.0) {
        return vec2<f32>(0.0, 0.0);
    }
    return vec2<f32>(sum / wsum, wsum);
}

// Shading::od_at and the Os part of Shading::material_at: channel `c` of the colour
// grid through the table at `lut0`, `fallback` without data.
fn mapped_colour(uv: vec2<f32>, c: u32, lut0: u32, fallback: vec3<f32>) -> vec3<f32> {
    if (P.hf_size.z == 0u) {
        return fallback;
    }
    let fp = footprint(P.hf_size.z, P.hf_size.w, uv);
    let mean = valid_mean(color_t, fp, c);
    if (mean.y <= 0.0) {
        return fallback;
    }
    let t = mean.x;
    let x = clamp(t, 0.0, 1.0) * f32(LUT_SIZE - 1u);
    let i = min(u32(floor(x)), LUT_SIZE - 2u);
    let frac = x - f32(i);
    return mix(lut[lut0 + i].xyz, lut[lut0 + i + 1u].xyz, frac);
}

fn od_at(uv: vec2<f32>) -> vec3<f32> {
    return mapped_colour(uv, 0u, 0u, P.od.xyz);
}

// Shading::material_at: (ka, kd, ks, n) and Os at uv, each from its data where driven.
struct PointMaterial {
    coeffs: vec4<f32>,
    os: vec3<f32>,
}

fn material_at(uv: vec2<f32>) -> PointMaterial {
    var m = PointMaterial(P.coeffs, P.os.xyz);
    if (P.hf_size.z == 0u) {
        return m;
    }
    let fp = footprint(P.hf_size.z, P.hf_size.w, uv);
    // hf_cell.w: 1 when ka, kd, ks or n is driven (material_t is then of the colour grid's size)
    for (var c = 0u; c < 4u && P.hf_cell.w > 0.5; c = c + 1u) {
        let mean = valid_mean(material_t, fp, c);
        if (mean.y > 0.0) {
            let t = clamp(mean.x, 0.0, 1.0);
            m.coeffs[c] = P.vary_lo[c] + (P.vary_hi[c] - P.vary_lo[c]) * t;
        }
    }
    m.os = mapped_colour(uv, 1u, LUT_SIZE, P.os.xyz);
    return m;
}

// ---- shading (src/shade/phong.rs, src/shade/mod.rs) ----

fn phong(n: vec3<f32>, v: vec3<f32>, od: vec3<f32>, m: PointMaterial) -> vec3<f32> {
    let ka = m.coeffs.x;
    let kd = m.coeffs.y;
    let ks = m.coeffs.z;
    let shininess = m.coeffs.w;
    var c = P.ambient.xyz * ka * od;
    for (var l = 0u; l < P.light_count; l = l + 1u) {
        let dir = P.lights[l].dir.xyz;
        let ndl = dot(n, dir);
        if (ndl > 0.0) {
            let r = 2.0 * ndl * n - dir;
            let rdv = max(dot(r, v), 0.0);
            c = c + P.lights[l].intensity.xyz * (kd * od * ndl + ks * m.os * pow(rdv, shininess));
        }
    }
    return c;
}

// lanes::cook_torrance: Beckmann D (m = coeffs.w), V-cavity G, Schlick F with F0 = Os,
// ks pi F D G / (4 N.V) per light, the diffuse and ambient terms as Phong's.
fn cook_torrance(n: vec3<f32>, v: vec3<f32>, od: vec3<f32>, m: PointMaterial) -> vec3<f32> {
    let pi = 3.14159265358979;
    var c = P.ambient.xyz * m.coeffs.x * od;
    let ndv = dot(n, v);
    let m2 = max(m.coeffs.w * m.coeffs.w, 1e-8);
    for (var l = 0u; l < P.light_count; l = l + 1u) {
        let dir = P.lights[l].dir.xyz;
        let ndl = dot(n, dir);
        if (ndl > 0.0) {
            var add = m.coeffs.y * od * ndl;
            if (ndv > 0.0) {
                let h = normalize(dir + v);
                let ndh = max(dot(n, h), 1e-6);
                let vdh = max(dot(v, h), 1e-6);
                let c2 = ndh * ndh;
                let d = exp((c2 - 1.0) / (m2 * c2)) / (pi * m2 * c2 * c2);
                let g = min(min(2.0 * ndh * ndv / vdh, 2.0 * ndh * ndl / vdh), 1.0);
                let f = m.os + (vec3<f32>(1.0) - m.os) * pow(1.0 - vdh, 5.0);
                add = add + m.coeffs.z * pi * f * (d * g / (4.0 * ndv));
            }
            c = c + P.lights[l].intensity.xyz * add;
        }
    }
    return c;
}

// lanes::shade_brdf_filtered's material: a sample whose normals spread by `spread`
// (slope variance) lights Phong's lobe by Toksvig (lanes::toksvig: n' = n / (1 + 2 n
// spread), its peak ks n'/n) and widens Cook-Torrance's roughness to sqrt(m^2 + spread)
fn filtered_material(m: PointMaterial, spread: f32) -> PointMaterial {
    var f = m;
    if (spread <= 0.0) {
        return f;
    }
    if (P.brdf.x == BRDF_COOK_TORRANCE) {
        f.coeffs.w = sqrt(m.coeffs.w * m.coeffs.w + spread);
    } else {
        let k = 1.0 / (1.0 + 2.0 * m.coeffs.w * spread);
        f.coeffs.w = m.coeffs.w * k;
        f.coeffs.z = m.coeffs.z * k;
    }
    return f;
}

// lanes::shade_brdf
fn shade_brdf(n: vec3<f32>, v: vec3<f32>, od: vec3<f32>, m: PointMaterial) -> vec3<f32> {
    if (P.brdf.x == BRDF_COOK_TORRANCE) {
        return cook_torrance(n, v, od, m);
    }
    return phong(n, v, od, m);
}

// shade::world_shading_normal: the tangent-space normal to world through the frame.
fn world_shading_normal(frame: Frame, ts: vec3<f32>) -> vec3<f32> {
    return normalize(frame.t * ts.x + frame.b * ts.y + frame.n * ts.z);
}

// shade::shade_point: the shading normal (mirrored when seen from behind) at a point.
fn shade_point_normal(frame: Frame, ts: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    var n = world_shading_normal(frame, ts);
    if (dot(frame.n, view) < 0.0) {
        n = n - 2.0 * dot(n, frame.n) * frame.n;
    }
    return n;
}

// The colour (or normal AOV) of a fragment; `fs` writes it to an Rgba32Float target,
// `fs_bits` its bits to an Rgba32Uint one where the adapter cannot render floats (wgpu's
// GL backend on llvmpipe): the same values either way.
fn fragment(v: VertexOut) -> vec4<f32> {
    let frame = shading_frame(v);
    var view = -P.forward.xyz;
    if (P.forward.w == 0.0) {
        view = normalize(P.eye.xyz - v.world);
    }
    // shade::shade_point: normal, then Phong with the diffuse colour at uv
    let ts = tangent_normal(v.uv);
    let n = shade_point_normal(frame, ts.xyz, view);
    if (P.aov == AOV_NORMAL) {
        return vec4<f32>(n, 1.0);
    }
    return vec4<f32>(shade_brdf(n, view, od_at(v.uv), filtered_material(material_at(v.uv), ts.w)), 1.0);
}

@fragment
fn fs(v: VertexOut) -> @location(0) vec4<f32> {
    return fragment(v);
}

@fragment
fn fs_bits(v: VertexOut) -> @location(0) vec4<u32> {
    return bitcast<vec4<u32>>(fragment(v));
}
