//! The uniform block of `shaders/drape.wgsl`, laid out to match WGSL's rules (checked
//! against naga's layout in the tests).

/// Lights the shader holds.
pub const MAX_LIGHTS: usize = 4;
/// Layers the shader holds.
pub const MAX_LAYERS: usize = 8;

/// One light: unit direction toward it (world) and intensity.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightGpu {
    /// xyz: direction toward the light.
    pub dir: [f32; 4],
    /// rgb: Ip.
    pub intensity: [f32; 4],
}

/// One layer's maps in the texel buffer, and its gain.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LayerInfo {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// What the layer's texture holds: 0 layer maps (dx, dy, F), 1 a baked tangent-space
    /// normal map (x, y, z; [`crate::perturb::LayerStack::baked`]).
    pub kind: u32,
    /// Gain g_k.
    pub gain: f32,
}

/// `struct Params` of the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuParams {
    /// World to clip.
    pub view_proj: [[f32; 4]; 4],
    /// Eye position.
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
    /// 0 vertex frames, 1 heightfield analytic, 2 Mitsuba mesh, 3 Mitsuba heightfield.
    pub frames: u32,
    /// 0 shading, 1 normal.
    pub aov: u32,
    /// Heightfield width, height; colour grid width, height.
    pub hf_size: [u32; 4],
    /// dx, dy, exaggeration, unused.
    pub hf_cell: [f32; 4],
    /// Layer descriptors.
    pub layers: [LayerInfo; MAX_LAYERS],
}
