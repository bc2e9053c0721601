//! Everything the Rust side shares with the WGSL shaders: named constants (the same name
//! and value in `shaders/drape.wgsl`), the uniform structs of both shaders and the vertex
//! layout, laid out to WGSL's rules. `tests/gpu.rs` reads the shaders with naga and checks
//! every constant, struct and vertex attribute against [`WGSL_CONSTANTS`],
//! [`struct_layouts`] and [`Vertex::ATTRIBUTES`] (docs/design.md §7).

use std::mem::{offset_of, size_of};

/// Lights the shader holds.
pub const MAX_LIGHTS: usize = 4;
/// Layers the shader holds: the one limit CPU and GPU share.
pub use crate::perturb::MAX_LAYERS;

/// Sentinel for holes and missing data on the GPU (WGSL may assume there is no NaN): a
/// value is valid when it is greater than `HOLE`.
pub const HOLE: f32 = -1.0e37;

/// Entries of a colour map's table ([`crate::colormap::LUT_SIZE`]).
pub const LUT_SIZE: u32 = crate::colormap::LUT_SIZE as u32;

/// `Params.frames`: frames from the interpolated vertex normal and tangent (MikkTSpace,
/// analytic shapes).
pub const FRAMES_VERTEX: u32 = 0;
/// `Params.frames`: the heightfield's analytic frame from its per-cell gradients.
pub const FRAMES_HEIGHTFIELD: u32 = 1;
/// `Params.frames`: Mitsuba's per-triangle frame on a mesh.
pub const FRAMES_MITSUBA_MESH: u32 = 2;
/// `Params.frames`: Mitsuba's per-triangle frame around the heightfield's normal.
pub const FRAMES_MITSUBA_HEIGHTFIELD: u32 = 3;

/// `LayerInfo.kind`: the texture holds a layer's maps (dx, dy, F).
pub const LAYER_MAPS: u32 = 0;
/// `LayerInfo.kind`: the texture holds a baked tangent-space normal map (x, y, z;
/// [`crate::perturb::LayerStack::baked`]).
pub const LAYER_BAKED: u32 = 1;

/// `Params.aov`: linear Phong radiance.
pub const AOV_SHADING: u32 = 0;
/// `Params.aov`: world-space unit shading normal.
pub const AOV_NORMAL: u32 = 1;

/// A constant's value as WGSL declares it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WgslValue {
    /// `const NAME: u32 = ...u;`
    U32(u32),
    /// `const NAME: f32 = ...;`
    F32(f32),
}

/// Every constant `shaders/drape.wgsl` declares, with the value the Rust side uses.
pub const WGSL_CONSTANTS: &[(&str, WgslValue)] = &[
    ("HOLE", WgslValue::F32(HOLE)),
    ("MAX_LIGHTS", WgslValue::U32(MAX_LIGHTS as u32)),
    ("MAX_LAYERS", WgslValue::U32(MAX_LAYERS as u32)),
    ("LUT_SIZE", WgslValue::U32(LUT_SIZE)),
    ("FRAMES_VERTEX", WgslValue::U32(FRAMES_VERTEX)),
    ("FRAMES_HEIGHTFIELD", WgslValue::U32(FRAMES_HEIGHTFIELD)),
    ("FRAMES_MITSUBA_MESH", WgslValue::U32(FRAMES_MITSUBA_MESH)),
    ("FRAMES_MITSUBA_HEIGHTFIELD", WgslValue::U32(FRAMES_MITSUBA_HEIGHTFIELD)),
    ("LAYER_MAPS", WgslValue::U32(LAYER_MAPS)),
    ("LAYER_BAKED", WgslValue::U32(LAYER_BAKED)),
    ("AOV_SHADING", WgslValue::U32(AOV_SHADING)),
    ("AOV_NORMAL", WgslValue::U32(AOV_NORMAL)),
    ("BRDF_PHONG", WgslValue::F32(BRDF_PHONG)),
    ("BRDF_COOK_TORRANCE", WgslValue::F32(BRDF_COOK_TORRANCE)),
];

/// One light: unit direction toward it (world) and intensity (`struct Light`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightGpu {
    /// xyz: direction toward the light.
    pub dir: [f32; 4],
    /// rgb: Ip.
    pub intensity: [f32; 4],
}

/// One layer's texture and gain (`struct LayerInfo`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LayerInfo {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// What the layer's texture holds: [`LAYER_MAPS`] or [`LAYER_BAKED`].
    pub kind: u32,
    /// Gain g_k.
    pub gain: f32,
}

/// `struct Params` of `shaders/drape.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuParams {
    /// World to clip.
    pub view_proj: [[f32; 4]; 4],
    /// Eye position, world units.
    pub eye: [f32; 4],
    /// View direction; w = 1 orthographic, 0 perspective.
    pub forward: [f32; 4],
    /// Ia.
    pub ambient: [f32; 4],
    /// Od.
    pub od: [f32; 4],
    /// Os.
    pub os: [f32; 4],
    /// ka, kd, ks, n.
    pub coeffs: [f32; 4],
    /// Lights (world space).
    pub lights: [LightGpu; MAX_LIGHTS],
    /// Lights in use.
    pub light_count: u32,
    /// Layers in use.
    pub layer_count: u32,
    /// One of the `FRAMES_*` constants.
    pub frames: u32,
    /// [`AOV_SHADING`] or [`AOV_NORMAL`].
    pub aov: u32,
    /// Heightfield width, height; colour grid width, height (0: none).
    pub hf_size: [u32; 4],
    /// dx, dy (metres), exaggeration; 1 when `material_t` holds data, else 0.
    pub hf_cell: [f32; 4],
    /// Layer descriptors.
    pub layers: [LayerInfo; MAX_LAYERS],
    /// ka, kd, ks, n at t = 0 of their data.
    pub vary_lo: [f32; 4],
    /// ka, kd, ks, n at t = 1 of their data.
    pub vary_hi: [f32; 4],
    /// x: [`BRDF_PHONG`] or [`BRDF_COOK_TORRANCE`] (then `coeffs.w` and `vary_*[3]` are
    /// the roughness).
    pub brdf: [f32; 4],
}

/// `Params.brdf.x` for Phong.
pub const BRDF_PHONG: f32 = 0.0;
/// `Params.brdf.x` for Cook–Torrance.
pub const BRDF_COOK_TORRANCE: f32 = 1.0;

/// One vertex as `struct VertexIn` reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position, world units.
    pub position: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
    /// Texture coordinates.
    pub uv: [f32; 2],
    /// Unit tangent, w = handedness.
    pub tangent: [f32; 4],
    /// Per-triangle dp/du for Mitsuba frames (zero otherwise).
    pub dpdu: [f32; 3],
}

impl Vertex {
    /// The vertex attributes, `@location(k)` in field order.
    pub const ATTRIBUTES: [wgpu::VertexAttribute; 5] =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Float32x3];

    /// Byte offset of each field, in attribute order (for the layout test).
    pub const OFFSETS: [usize; 5] = [
        offset_of!(Vertex, position),
        offset_of!(Vertex, normal),
        offset_of!(Vertex, uv),
        offset_of!(Vertex, tangent),
        offset_of!(Vertex, dpdu),
    ];
}

/// `struct Blit` of `shaders/blit.wgsl`: how the viewer shows its offscreen image.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BlitParams {
    /// Offscreen image size, pixels.
    pub image_size: [f32; 2],
    /// Size of the window area the image is fitted into, pixels.
    pub window_size: [f32; 2],
    /// 1: the window's format is linear and the shader encodes sRGB; 0: it is sRGB.
    pub encode_srgb: u32,
    /// Padding to WGSL's 8-byte alignment of `background`.
    pub pad: u32,
    /// x: grey level of the background; y unused.
    pub background: [f32; 2],
    /// The relief contrast curve ([`crate::display::Tone`]): centre L*, sharpness k, 1
    /// when on (0: radiance as computed), unused.
    pub tone: [f32; 4],
}

/// A Rust struct's size and field offsets, to compare with WGSL's layout.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StructLayout {
    /// The WGSL struct's name.
    pub name: &'static str,
    /// Size, bytes.
    pub size: usize,
    /// Field names and byte offsets, in declaration order.
    pub fields: Vec<(&'static str, usize)>,
}

macro_rules! layout {
    ($wgsl:literal, $ty:ty, [$($field:ident),* $(,)?]) => {
        StructLayout {
            name: $wgsl,
            size: size_of::<$ty>(),
            fields: vec![$((stringify!($field), offset_of!($ty, $field))),*],
        }
    };
}

/// Every uniform struct the shaders read, with the shader file it is declared in.
pub fn struct_layouts() -> Vec<(&'static str, StructLayout)> {
    vec![
        (
            "drape.wgsl",
            layout!(
                "Params",
                GpuParams,
                [
                    view_proj,
                    eye,
                    forward,
                    ambient,
                    od,
                    os,
                    coeffs,
                    lights,
                    light_count,
                    layer_count,
                    frames,
                    aov,
                    hf_size,
                    hf_cell,
                    layers,
                    vary_lo,
                    vary_hi,
                    brdf
                ]
            ),
        ),
        ("drape.wgsl", layout!("Light", LightGpu, [dir, intensity])),
        (
            "drape.wgsl",
            layout!("LayerInfo", LayerInfo, [width, height, kind, gain]),
        ),
        (
            "blit.wgsl",
            layout!(
                "Blit",
                BlitParams,
                [image_size, window_size, encode_srgb, pad, background, tone]
            ),
        ),
    ]
}
