//! Uploading a scene: the surface's vertices, the heightfield's gradients, each layer's
//! maps, the colour data and its table, the uniform block, and the pipeline that reads
//! them ([`GpuScene::new`]). Setting the view, material and gains later only rewrites
//! the uniform.

use glam::Vec3;
use wgpu::util::DeviceExt;

use super::context::{shader_and_layout, GpuContext};
use super::shared::{
    GpuParams, LayerInfo, LightGpu, Vertex, AOV_NORMAL, AOV_SHADING, FRAMES_HEIGHTFIELD, FRAMES_MITSUBA_HEIGHTFIELD,
    FRAMES_MITSUBA_MESH, FRAMES_VERTEX, HOLE, LAYER_BAKED, LAYER_MAPS, MAX_LAYERS, MAX_LIGHTS,
};
use super::view::{depth_range, view_projection};
use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::image::Aov;
use crate::perturb::LayerStack;
use crate::shade::{Material, Shading};
use crate::surface::tangent::FrameMethod;
use crate::surface::{Source, Surface};

/// The WGSL source, embedded at build time.
pub const SHADER: &str = include_str!("../../shaders/drape.wgsl");

/// Everything the shader reads, built once per scene.
pub struct GpuScene {
    pub(super) pipeline: wgpu::RenderPipeline,
    pub(super) bind_group: wgpu::BindGroup,
    params_buffer: wgpu::Buffer,
    pub(super) vertices: wgpu::Buffer,
    pub(super) indices: Option<(wgpu::Buffer, u32)>,
    pub(super) vertex_count: u32,
    /// The parameters last uploaded.
    pub params: GpuParams,
    bounds: (Vec3, Vec3),
}

/// The textures and buffers the bind group points at.
struct Resources {
    gradients: wgpu::Texture,
    color: wgpu::Texture,
    material: wgpu::Texture,
    lut: wgpu::Buffer,
    layers: Vec<wgpu::Texture>,
    params: wgpu::Buffer,
}

impl GpuScene {
    /// Uploads the surface, its layers and shading. Fails ([`Error::Device`]) if there are
    /// more layers or lights than the shader holds or a buffer or texture exceeds the
    /// device's limits.
    pub fn new(ctx: &GpuContext, surface: &Surface, stack: &LayerStack, shading: &Shading) -> Result<GpuScene> {
        check_capacity(stack, shading)?;
        let (verts, indices) = vertex_data(surface);
        let (vertices, indices) = upload_geometry(ctx, &verts, indices)?;
        let mut params = GpuParams {
            frames: frame_kind(surface),
            ..GpuParams::default()
        };
        let gradients = gradient_texture(ctx, surface, &mut params)?;
        let layers = layer_textures(ctx, stack, &mut params)?;
        let (color, material, lut) = color_resources(ctx, shading, &mut params)?;
        set_material(&mut params, &shading.material);
        params.ambient = shading.lighting_view.ambient.extend(0.0).to_array();
        let resources = Resources {
            gradients,
            color,
            material,
            lut,
            layers,
            params: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("params"),
                size: std::mem::size_of::<GpuParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        let layout = bind_group_layout(&ctx.device);
        let bind_group = bind_group(&ctx.device, &layout, &resources);
        Ok(GpuScene {
            pipeline: render_pipeline(&ctx.device, &layout, ctx.caps),
            bind_group,
            params_buffer: resources.params,
            vertices,
            indices,
            vertex_count: verts.len() as u32,
            params,
            bounds: surface.mesh().bounds(),
        })
    }

    /// Sets camera, lights and AOV for the next render (no rebuild of anything else).
    pub fn set_view(&mut self, ctx: &GpuContext, camera: &Camera, shading: &Shading, aov: Aov) {
        let (near, far) = depth_range(camera, self.bounds);
        let p = &mut self.params;
        p.view_proj = view_projection(camera, near, far).to_cols_array_2d();
        p.eye = camera.eye.extend(1.0).to_array();
        let ortho = matches!(camera.projection, Projection::Orthographic { .. });
        p.forward = camera.forward.extend(if ortho { 1.0 } else { 0.0 }).to_array();
        let world = shading.lighting_world(camera);
        p.light_count = world.lights.len() as u32;
        for (k, l) in world.lights.iter().enumerate() {
            p.lights[k] = LightGpu {
                dir: l.dir.extend(0.0).to_array(),
                intensity: l.intensity.extend(0.0).to_array(),
            };
        }
        p.aov = match aov {
            Aov::Shading => AOV_SHADING,
            Aov::Normal => AOV_NORMAL,
        };
        ctx.queue
            .write_buffer(&self.params_buffer, 0, bytemuck::bytes_of(&self.params));
    }

    /// Sets the Phong material for the next [`GpuScene::set_view`].
    pub fn set_material(&mut self, m: &Material) {
        set_material(&mut self.params, m);
    }

    /// Sets the layers' gains (in stack order) for the next [`GpuScene::set_view`].
    pub fn set_gains(&mut self, gains: &[f32]) {
        for (k, g) in gains.iter().enumerate().take(MAX_LAYERS) {
            self.params.layers[k].gain = *g;
        }
    }
}

fn set_material(p: &mut GpuParams, m: &Material) {
    p.od = m.od.extend(0.0).to_array();
    p.os = m.os.extend(0.0).to_array();
    let (model, fourth) = match m.brdf {
        crate::shade::Brdf::Phong => (super::shared::BRDF_PHONG, m.n),
        crate::shade::Brdf::CookTorrance => (super::shared::BRDF_COOK_TORRANCE, m.roughness),
    };
    p.coeffs = [m.ka, m.kd, m.ks, fourth];
    p.brdf = [model, 0.0, 0.0, 0.0];
}

fn check_capacity(stack: &LayerStack, shading: &Shading) -> Result<()> {
    if stack.layers().len() > MAX_LAYERS {
        return Err(Error::Device(format!(
            "the GPU renderer holds at most {MAX_LAYERS} layers"
        )));
    }
    if shading.lighting_view.lights.len() > MAX_LIGHTS {
        return Err(Error::Device(format!(
            "the GPU renderer holds at most {MAX_LIGHTS} lights"
        )));
    }
    Ok(())
}

/// The `FRAMES_*` kind the shader builds for `surface`.
fn frame_kind(surface: &Surface) -> u32 {
    match (&surface.source, surface.frames) {
        (Source::HeightField(_), FrameMethod::Mitsuba) => FRAMES_MITSUBA_HEIGHTFIELD,
        (Source::HeightField(_), _) => FRAMES_HEIGHTFIELD,
        (Source::Mesh(_), FrameMethod::Mitsuba) => FRAMES_MITSUBA_MESH,
        (Source::Mesh(_), _) => FRAMES_VERTEX,
    }
}

/// The vertex buffer's contents and, for indexed drawing, the indices. Mitsuba frames
/// need one dp/du per triangle, so there each triangle gets its own three vertices.
fn vertex_data(surface: &Surface) -> (Vec<Vertex>, Option<Vec<u32>>) {
    let m = surface.mesh();
    let vertex = |i: usize, dpdu: Vec3| Vertex {
        position: m.positions[i].to_array(),
        normal: m.normals[i].to_array(),
        uv: m.uvs[i].to_array(),
        tangent: m.tangents[i].to_array(),
        dpdu: dpdu.to_array(),
    };
    if surface.frames == FrameMethod::Mitsuba {
        let v = m
            .triangles
            .iter()
            .enumerate()
            .flat_map(|(t, tri)| tri.map(|i| vertex(i as usize, surface.dpdu[t])))
            .collect();
        (v, None)
    } else {
        let v = (0..m.positions.len()).map(|i| vertex(i, Vec3::ZERO)).collect();
        (v, Some(m.triangles.iter().flatten().copied().collect()))
    }
}

type Geometry = (wgpu::Buffer, Option<(wgpu::Buffer, u32)>);

fn upload_geometry(ctx: &GpuContext, verts: &[Vertex], indices: Option<Vec<u32>>) -> Result<Geometry> {
    let device = &ctx.device;
    let limits = device.limits();
    let vbytes: &[u8] = bytemuck::cast_slice(verts);
    if vbytes.len() as u64 > limits.max_buffer_size {
        return Err(Error::Device(format!(
            "the mesh needs {} MB of vertex data, more than the GPU's {} MB buffer limit",
            vbytes.len() >> 20,
            limits.max_buffer_size >> 20
        )));
    }
    let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("vertices"),
        contents: vbytes,
        usage: wgpu::BufferUsages::VERTEX,
    });
    let indices = indices.map(|ix| {
        let b = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: bytemuck::cast_slice(&ix),
            usage: wgpu::BufferUsages::INDEX,
        });
        (b, ix.len() as u32)
    });
    Ok((vertices, indices))
}

/// The heightfield's per-cell gradients (`HOLE` in holes); a 1 x 1 dummy for meshes.
/// Fills `hf_size.xy` and `hf_cell`.
fn gradient_texture(ctx: &GpuContext, surface: &Surface, params: &mut GpuParams) -> Result<wgpu::Texture> {
    let (grad, size, cell) = match &surface.source {
        Source::HeightField(hf) => (
            hf.gradients()
                .iter()
                .flat_map(|g| if g[0].is_nan() { [HOLE, HOLE] } else { *g })
                .collect::<Vec<f32>>(),
            [hf.width as u32, hf.height as u32],
            [hf.dx, hf.dy, hf.exaggeration, 0.0],
        ),
        Source::Mesh(_) => (vec![0.0, 0.0], [1, 1], [1.0, 1.0, 1.0, 0.0]),
    };
    params.hf_size[0] = size[0];
    params.hf_size[1] = size[1];
    params.hf_cell = cell;
    float_texture(ctx, "gradients", size[0], size[1], 2, &grad)
}

/// One texture per layer slot: (dx, dy, F) per texel, or the baked normal map in slot 0;
/// unused slots get a 1 x 1 dummy. Fills `layers` and `layer_count`.
fn layer_textures(ctx: &GpuContext, stack: &LayerStack, params: &mut GpuParams) -> Result<Vec<wgpu::Texture>> {
    let mut textures = Vec::new();
    for (k, l) in stack.layers().iter().enumerate() {
        let (w, h) = (l.perturbation.width as u32, l.perturbation.height as u32);
        params.layers[k] = LayerInfo {
            width: w,
            height: h,
            kind: LAYER_MAPS,
            gain: l.gain,
        };
        let texels: &[f32] = bytemuck::cast_slice(stack.packed_texels(k));
        textures.push(float_texture(ctx, &format!("layer {}", l.name), w, h, 4, texels)?);
    }
    if let Some(map) = stack.baked_map() {
        let (w, h) = (map.width as u32, map.height as u32);
        params.layers[0] = LayerInfo {
            width: w,
            height: h,
            kind: LAYER_BAKED,
            gain: 1.0,
        };
        let texels: Vec<f32> = map.data.iter().flat_map(|n| [n.x, n.y, n.z, 0.0]).collect();
        textures.push(float_texture(ctx, "baked normal map", w, h, 4, &texels)?);
    }
    while textures.len() < MAX_LAYERS {
        textures.push(float_texture(ctx, "unused layer", 1, 1, 4, &[0.0; 4])?);
    }
    params.layer_count = stack.layers().len().max(usize::from(stack.baked_map().is_some())) as u32;
    Ok(textures)
}

/// The data-driven colours and parameters on their common texel grid: the colour
/// texture (r: Od's t, g: Os's t, `HOLE` without data), the parameters' texture (ka, kd,
/// ks, n t; 1 x 1 when none is driven) and the two colour tables (Od's, then Os's). Fills
/// `hf_size.zw` (0 x 0: nothing driven), `hf_cell.w` and `vary_lo`/`vary_hi`.
fn color_resources(
    ctx: &GpuContext,
    shading: &Shading,
    params: &mut GpuParams,
) -> Result<(wgpu::Texture, wgpu::Texture, wgpu::Buffer)> {
    let hole = |t: f32| if t.is_finite() { t } else { HOLE };
    let size = shading
        .color
        .as_ref()
        .map(|c| (c.t.width, c.t.height))
        .or(shading.specular_color.as_ref().map(|c| (c.t.width, c.t.height)))
        .or(shading.vary.as_ref().map(|v| (v.t.width, v.t.height)));
    let (w, h) = size.unwrap_or((0, 0));
    let n = w * h;
    let channel = |c: Option<&crate::shade::ColorField>| -> Result<Vec<f32>> {
        match c {
            Some(c) if (c.t.width, c.t.height) != (w, h) => Err(Error::Internal(format!(
                "data colour grids differ: {} x {} and {w} x {h}",
                c.t.width, c.t.height
            ))),
            Some(c) => Ok(c.t.data.iter().map(|&t| hole(t)).collect()),
            None => Ok(vec![HOLE; n]),
        }
    };
    let (od, os) = (
        channel(shading.color.as_ref())?,
        channel(shading.specular_color.as_ref())?,
    );
    let color: Vec<f32> = if n == 0 {
        vec![HOLE; 2]
    } else {
        od.iter().zip(&os).flat_map(|(a, b)| [*a, *b]).collect()
    };
    let table = |c: Option<&crate::shade::ColorField>| -> Vec<[f32; 4]> {
        match c {
            Some(c) => c.map.lut.iter().map(|v| v.extend(0.0).to_array()).collect(),
            None => vec![[0.0; 4]; crate::colormap::LUT_SIZE],
        }
    };
    let mut lut = table(shading.color.as_ref());
    lut.extend(table(shading.specular_color.as_ref()));
    params.hf_size[2] = w as u32;
    params.hf_size[3] = h as u32;
    let texture = float_texture(ctx, "colour", (w as u32).max(1), (h as u32).max(1), 2, &color)?;
    let material = match &shading.vary {
        Some(v) if (v.t.width, v.t.height) != (w, h) => {
            return Err(Error::Internal(format!(
                "data parameter grid {} x {} differs from the colour's {w} x {h}",
                v.t.width, v.t.height
            )))
        }
        Some(v) => {
            params.hf_cell[3] = 1.0;
            params.vary_lo = v.lo;
            params.vary_hi = v.hi;
            let data: Vec<f32> = v.t.data.iter().flat_map(|c| c.map(hole)).collect();
            float_texture(ctx, "material", w as u32, h as u32, 4, &data)?
        }
        None => {
            params.hf_cell[3] = 0.0;
            float_texture(ctx, "material", 1, 1, 4, &[HOLE; 4])?
        }
    };
    Ok((
        texture,
        material,
        storage(&ctx.device, "lut", bytemuck::cast_slice(&lut)),
    ))
}

fn storage(device: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    // bindings must not be empty
    let padded;
    let contents = if bytes.len() < 16 {
        padded = [bytes, &[0u8; 16][..16 - bytes.len()]].concat();
        &padded[..]
    } else {
        bytes
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage: wgpu::BufferUsages::STORAGE,
    })
}

/// A float texture (`Rgba32Float`, `Rg32Float` or `R32Float` for 4, 2 or 1 channels)
/// holding `data`, read with textureLoad (no filtering: the shader filters exactly as the
/// CPU does).
fn float_texture(
    ctx: &GpuContext,
    label: &str,
    width: u32,
    height: u32,
    channels: u32,
    data: &[f32],
) -> Result<wgpu::Texture> {
    let max = ctx.device.limits().max_texture_dimension_2d;
    if width > max || height > max {
        return Err(Error::Device(format!(
            "the {label} grid is {width} x {height}, more than the GPU's {max} px texture limit"
        )));
    }
    let format = match channels {
        4 => wgpu::TextureFormat::Rgba32Float,
        2 => wgpu::TextureFormat::Rg32Float,
        _ => wgpu::TextureFormat::R32Float,
    };
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    ctx.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        bytemuck::cast_slice(data),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(width * channels * 4),
            rows_per_image: Some(height),
        },
        size,
    );
    Ok(texture)
}

/// Bindings: 0 the uniform, 1 gradients, 2 colour data, 3 colour table, 4.. the layers.
fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let frag = wgpu::ShaderStages::FRAGMENT;
    let buffer_entry =
        |binding: u32, ty: wgpu::BufferBindingType, visibility: wgpu::ShaderStages| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
    let texture_entry = |binding: u32| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: frag,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    };
    let mut entries = vec![
        buffer_entry(0, wgpu::BufferBindingType::Uniform, wgpu::ShaderStages::VERTEX | frag),
        texture_entry(1),
        texture_entry(2),
        buffer_entry(3, wgpu::BufferBindingType::Storage { read_only: true }, frag),
    ];
    entries.extend((0..MAX_LAYERS as u32).map(|k| texture_entry(4 + k)));
    entries.push(texture_entry(MATERIAL_BINDING));
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("drape"),
        entries: &entries,
    })
}

/// `material_t`'s binding, after the layers'.
const MATERIAL_BINDING: u32 = 4 + MAX_LAYERS as u32;

fn bind_group(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, r: &Resources) -> wgpu::BindGroup {
    let views: Vec<wgpu::TextureView> = [&r.gradients, &r.color]
        .into_iter()
        .chain(r.layers.iter())
        .map(|t| t.create_view(&Default::default()))
        .collect();
    fn view(binding: u32, v: &wgpu::TextureView) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry {
            binding,
            resource: wgpu::BindingResource::TextureView(v),
        }
    }
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 0,
            resource: r.params.as_entire_binding(),
        },
        view(1, &views[0]),
        view(2, &views[1]),
        wgpu::BindGroupEntry {
            binding: 3,
            resource: r.lut.as_entire_binding(),
        },
    ];
    entries.extend((0..MAX_LAYERS).map(|k| view(4 + k as u32, &views[2 + k])));
    let material = r.material.create_view(&Default::default());
    entries.push(view(MATERIAL_BINDING, &material));
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("drape"),
        layout,
        entries: &entries,
    })
}

/// The surface's pipeline, writing the colour format `caps` chose.
fn render_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    caps: super::context::Capabilities,
) -> wgpu::RenderPipeline {
    let (module, pipeline_layout) = shader_and_layout(device, "drape.wgsl", SHADER, layout);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("drape"),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &Vertex::ATTRIBUTES,
            })],
        },
        primitive: wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(caps.fragment_entry()),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: caps.color_format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
