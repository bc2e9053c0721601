//! The GPU renderer (wgpu, `shaders/drape.wgsl`): the surface rasterised at pixel centres
//! (N x N stratified sub-pixel positions for supersampling, the same as the CPU
//! renderer's), shaded per fragment from the same per-layer maps and heightfield with the
//! same math. Headless: renders to an offscreen float target and reads it back.

mod params;

use glam::{Mat4, Vec3, Vec4};
use wgpu::util::DeviceExt;

pub use params::{GpuParams, LayerInfo, LightGpu, MAX_LAYERS, MAX_LIGHTS};

use crate::camera::{Camera, Projection};
use crate::cpu::{Aov, Image, RenderOptions, Shading};
use crate::error::{Error, Result};
use crate::perturb::LayerStack;
use crate::surface::{Source, Surface};
use crate::tangent::FrameMethod;

/// The WGSL source, embedded at build time.
pub const SHADER: &str = include_str!("../../shaders/drape.wgsl");

/// Sentinel for holes and missing data on the GPU (WGSL may assume there is no NaN).
pub const HOLE: f32 = -3.0e38;

/// A device to render with.
pub struct GpuContext {
    /// The wgpu device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter is (name, backend, device type).
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// Opens the first adapter wgpu finds (`WGPU_BACKEND=vulkan|gl` picks a backend);
    /// `Err` says why there is none.
    pub fn new() -> std::result::Result<GpuContext, String> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| format!("no GPU adapter: {e}"))?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("drape"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| format!("cannot open {}: {e}", info.name))?;
        Ok(GpuContext { device, queue, info })
    }

    /// One line describing the adapter.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
    uv: [f32; 2],
    tangent: [f32; 4],
    dpdu: [f32; 3],
}

/// World-to-clip matrix reproducing the camera's rays for a depth range [near, far]
/// (wgpu clip space: z in 0..1).
pub fn view_projection(cam: &Camera, near: f32, far: f32) -> Mat4 {
    let e = cam.eye;
    // rows: x = (p - eye) . right, y = (p - eye) . up, d = (p - eye) . forward
    let row = |a: Vec3| a.extend(-a.dot(e));
    let (rx, ry, rd) = (row(cam.right), row(cam.up), row(cam.forward));
    let aspect = cam.width as f32 / cam.height as f32;
    let rows = match cam.projection {
        Projection::Orthographic { height } => {
            let (hw, hh) = (0.5 * height * aspect, 0.5 * height);
            [
                rx / hw,
                ry / hh,
                (rd - Vec4::new(0.0, 0.0, 0.0, near)) / (far - near),
                Vec4::W,
            ]
        }
        Projection::Perspective { fov_y } => {
            let t = (0.5 * fov_y.to_radians()).tan();
            let a = far / (far - near);
            [
                rx / (t * aspect),
                ry / t,
                rd * a - Vec4::new(0.0, 0.0, 0.0, a * near),
                rd,
            ]
        }
    };
    Mat4::from_cols(rows[0], rows[1], rows[2], rows[3]).transpose()
}

/// Depth range that holds the whole surface in front of the camera.
fn depth_range(cam: &Camera, bounds: (Vec3, Vec3)) -> (f32, f32) {
    let (lo, hi) = bounds;
    let mut far = 0.0f32;
    let mut near = f32::INFINITY;
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let d = (c - cam.eye).dot(cam.forward);
        far = far.max(d);
        near = near.min(d);
    }
    let far = far.max(1e-3) * 1.01 + 1e-3;
    let near = match cam.projection {
        Projection::Orthographic { .. } => near.min(0.0) - 0.01 * far,
        Projection::Perspective { .. } => (near * 0.5).max(far * 1e-5),
    };
    (near, far)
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

/// A float texture (`Rgba32Float`, `Rg32Float` or `R32Float` for 4, 2 or 1 channels) holding `data`,
/// read with textureLoad (no filtering: the shader filters exactly as the CPU does).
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
        return Err(Error::Usage(format!(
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

/// Everything the shader reads, built once per scene.
pub struct GpuScene {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    params_buffer: wgpu::Buffer,
    vertices: wgpu::Buffer,
    indices: Option<(wgpu::Buffer, u32)>,
    vertex_count: u32,
    /// The parameters last uploaded.
    pub params: GpuParams,
    bounds: (Vec3, Vec3),
}

impl GpuScene {
    /// Uploads the surface, its layers and shading. Fails if there are more layers or
    /// lights than the shader holds or a buffer exceeds the device's limits.
    pub fn new(ctx: &GpuContext, surface: &Surface, stack: &LayerStack, shading: &Shading) -> Result<GpuScene> {
        let device = &ctx.device;
        if stack.layers().len() > MAX_LAYERS {
            return Err(Error::Usage(format!(
                "the GPU renderer holds at most {MAX_LAYERS} layers"
            )));
        }
        if shading.lighting_view.lights.len() > MAX_LIGHTS {
            return Err(Error::Usage(format!(
                "the GPU renderer holds at most {MAX_LIGHTS} lights"
            )));
        }
        let m = &surface.mesh;
        let mitsuba = surface.frames == FrameMethod::Mitsuba;
        let vertex = |i: usize, dpdu: Vec3| Vertex {
            position: m.positions[i].to_array(),
            normal: m.normals[i].to_array(),
            uv: m.uvs[i].to_array(),
            tangent: m.tangents[i].to_array(),
            dpdu: dpdu.to_array(),
        };
        // Mitsuba frames need one dp/du per triangle: give each triangle its own vertices.
        let (verts, indices): (Vec<Vertex>, Option<Vec<u32>>) = if mitsuba {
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
        };
        let limits = device.limits();
        let vbytes: &[u8] = bytemuck::cast_slice(&verts);
        if vbytes.len() as u64 > limits.max_buffer_size {
            return Err(Error::Usage(format!(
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

        let mut params = GpuParams::default();
        let (elev, hf_size, hf_cell) = match &surface.source {
            Source::HeightField(hf) => (
                hf.gradients
                    .iter()
                    .flat_map(|g| if g[0].is_nan() { [HOLE, HOLE] } else { *g })
                    .collect::<Vec<f32>>(),
                [hf.width as u32, hf.height as u32],
                [hf.dx, hf.dy, hf.exaggeration, 0.0],
            ),
            Source::Mesh(_) => (vec![0.0, 0.0], [1, 1], [1.0, 1.0, 1.0, 0.0]),
        };
        params.frames = match (&surface.source, surface.frames) {
            (Source::HeightField(_), FrameMethod::Mitsuba) => 3,
            (Source::HeightField(_), _) => 1,
            (Source::Mesh(_), FrameMethod::Mitsuba) => 2,
            (Source::Mesh(_), _) => 0,
        };
        params.hf_cell = hf_cell;
        let mut layer_textures = Vec::new();
        for (k, l) in stack.layers().iter().enumerate() {
            let (w, h) = (l.perturbation.width as u32, l.perturbation.height as u32);
            params.layers[k] = LayerInfo {
                width: w,
                height: h,
                kind: 0,
                gain: l.gain,
            };
            let texels: Vec<f32> = l
                .perturbation
                .data
                .iter()
                .zip(&l.modulation.data)
                .flat_map(|(d, f)| [d[0], d[1], *f, 0.0])
                .collect();
            layer_textures.push(float_texture(ctx, &format!("layer {}", l.name), w, h, 4, &texels)?);
        }
        if let Some(map) = stack.baked_map() {
            let (w, h) = (map.width as u32, map.height as u32);
            params.layers[0] = LayerInfo {
                width: w,
                height: h,
                kind: 1,
                gain: 1.0,
            };
            let texels: Vec<f32> = map.data.iter().flat_map(|n| [n.x, n.y, n.z, 0.0]).collect();
            layer_textures.push(float_texture(ctx, "baked normal map", w, h, 4, &texels)?);
        }
        while layer_textures.len() < MAX_LAYERS {
            layer_textures.push(float_texture(ctx, "unused layer", 1, 1, 4, &[0.0; 4])?);
        }
        params.layer_count = stack.layers().len().max(usize::from(stack.baked_map().is_some())) as u32;
        let (color, color_size, lut) = match &shading.color {
            Some(c) => (
                c.t.data
                    .iter()
                    .map(|t| if t.is_finite() { *t } else { HOLE })
                    .collect::<Vec<f32>>(),
                [c.t.width as u32, c.t.height as u32],
                c.map
                    .lut
                    .iter()
                    .map(|v| v.extend(0.0).to_array())
                    .collect::<Vec<[f32; 4]>>(),
            ),
            None => (vec![HOLE], [0, 0], vec![[0.0; 4]; 2]),
        };
        params.hf_size = [hf_size[0], hf_size[1], color_size[0], color_size[1]];
        let mat = &shading.material;
        params.ambient = shading.lighting_view.ambient.extend(0.0).to_array();
        params.od = mat.od.extend(0.0).to_array();
        params.os = mat.os.extend(0.0).to_array();
        params.coeffs = [mat.ka, mat.kd, mat.ks, mat.n];
        let elev_tex = float_texture(ctx, "gradients", hf_size[0], hf_size[1], 2, &elev)?;
        let (cw, ch) = (color_size[0].max(1), color_size[1].max(1));
        let color_tex = float_texture(ctx, "colour", cw, ch, 1, &color)?;
        let lut_buf = storage(device, "lut", bytemuck::cast_slice(&lut));
        let params_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: std::mem::size_of::<GpuParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });

        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("drape.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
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
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("drape"),
            entries: &entries,
        });
        let views: Vec<wgpu::TextureView> = [&elev_tex, &color_tex]
            .into_iter()
            .chain(layer_textures.iter())
            .map(|t| t.create_view(&Default::default()))
            .collect();
        let mut bindings = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params_buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&views[0]),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::TextureView(&views[1]),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: lut_buf.as_entire_binding(),
            },
        ];
        for k in 0..MAX_LAYERS {
            bindings.push(wgpu::BindGroupEntry {
                binding: 4 + k as u32,
                resource: wgpu::BindingResource::TextureView(&views[2 + k]),
            });
        }
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("drape"),
            layout: &layout,
            entries: &bindings,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("drape"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let attrs =
            wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Float32x3];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("drape"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attrs,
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
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: wgpu::TextureFormat::Rgba32Float,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Ok(GpuScene {
            pipeline,
            bind_group,
            params_buffer,
            vertices,
            indices,
            vertex_count: verts.len() as u32,
            params,
            bounds: m.bounds(),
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
        p.aov = (aov == Aov::Normal) as u32;
        ctx.queue
            .write_buffer(&self.params_buffer, 0, bytemuck::bytes_of(&self.params));
    }

    /// Sets the Phong material for the next [`GpuScene::set_view`].
    pub fn set_material(&mut self, m: &crate::shade::Material) {
        self.params.od = m.od.extend(0.0).to_array();
        self.params.os = m.os.extend(0.0).to_array();
        self.params.coeffs = [m.ka, m.kd, m.ks, m.n];
    }

    /// Sets the layers' gains (in stack order) for the next [`GpuScene::set_view`].
    pub fn set_gains(&mut self, gains: &[f32]) {
        for (k, g) in gains.iter().enumerate().take(MAX_LAYERS) {
            self.params.layers[k].gain = *g;
        }
    }

    /// Records a draw of the surface into `color`/`depth` views (cleared first).
    pub fn draw(&self, encoder: &mut wgpu::CommandEncoder, color: &wgpu::TextureView, depth: &wgpu::TextureView) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("drape"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        match &self.indices {
            Some((ix, n)) => {
                pass.set_index_buffer(ix.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*n, 0, 0..1);
            }
            None => pass.draw(0..self.vertex_count, 0..1),
        }
    }
}

/// Renders one image headless: draws at `supersample` times the resolution (the same
/// stratified sample positions as the CPU renderer) and averages each N x N block.
pub fn render(
    ctx: &GpuContext,
    surface: &Surface,
    stack: &LayerStack,
    shading: &Shading,
    camera: &Camera,
    opts: RenderOptions,
) -> Result<Image> {
    let mut scene = GpuScene::new(ctx, surface, stack, shading)?;
    render_scene(ctx, &mut scene, shading, camera, opts)
}

/// Renders an uploaded scene (see [`render`]).
pub fn render_scene(
    ctx: &GpuContext,
    scene: &mut GpuScene,
    shading: &Shading,
    camera: &Camera,
    opts: RenderOptions,
) -> Result<Image> {
    let ss = opts.supersample.max(1);
    let (w, h) = (camera.width * ss, camera.height * ss);
    let max = ctx.device.limits().max_texture_dimension_2d;
    if w > max || h > max {
        return Err(Error::Usage(format!(
            "{w} x {h} sample target exceeds the GPU's {max} px texture limit; lower --size or --supersample, or use --backend cpu"
        )));
    }
    // A camera of the full sample resolution puts samples exactly where the CPU's are.
    let sample_cam = Camera {
        width: w,
        height: h,
        ..*camera
    };
    scene.set_view(ctx, &sample_cam, shading, opts.aov);
    let (target, depth) = offscreen_targets(ctx, w, h);
    let mut encoder = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("drape") });
    scene.draw(
        &mut encoder,
        &target.create_view(&Default::default()),
        &depth.create_view(&Default::default()),
    );
    ctx.queue.submit([encoder.finish()]);
    let samples = read_texture(ctx, &target)?.pixels;
    Ok(downsample(&samples, camera.width, camera.height, ss, opts.aov))
}

/// Reads an `Rgba32Float` texture back into an [`Image`] (one sample per pixel).
pub fn read_texture(ctx: &GpuContext, texture: &wgpu::Texture) -> Result<Image> {
    let (w, h) = (texture.width(), texture.height());
    let row = (w as u64 * 16).div_ceil(256) * 256;
    let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: row * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row as u32),
                rows_per_image: Some(h),
            },
        },
        wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
    );
    ctx.queue.submit([encoder.finish()]);
    readback.map_async(wgpu::MapMode::Read, .., |_| {});
    ctx.device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| Error::Usage(format!("GPU readback failed: {e}")))?;
    let mut pixels = Vec::with_capacity((w * h) as usize);
    {
        let view = readback
            .get_mapped_range(..)
            .map_err(|e| Error::Usage(format!("GPU readback failed: {e}")))?;
        for y in 0..h as usize {
            let floats: Vec<f32> =
                bytemuck::pod_collect_to_vec(&view[y * row as usize..y * row as usize + w as usize * 16]);
            pixels.extend(floats.chunks_exact(4).map(|c| Vec4::new(c[0], c[1], c[2], c[3])));
        }
    }
    readback.unmap();
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// An offscreen colour (`Rgba32Float`, copyable) and depth target pair.
pub fn offscreen_targets(ctx: &GpuContext, width: u32, height: u32) -> (wgpu::Texture, wgpu::Texture) {
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let make = |format, usage| {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    (
        make(
            wgpu::TextureFormat::Rgba32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        ),
        make(
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        ),
    )
}

/// Times `n` frames of an uploaded scene drawn to an offscreen target (draw, submit,
/// wait; no readback): what an interactive view costs per frame.
pub fn time_frames(
    ctx: &GpuContext,
    scene: &mut GpuScene,
    shading: &Shading,
    camera: &Camera,
    n: usize,
) -> Vec<std::time::Duration> {
    scene.set_view(ctx, camera, shading, Aov::Shading);
    let (color, depth) = offscreen_targets(ctx, camera.width, camera.height);
    let (cv, dv) = (
        color.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    (0..n)
        .map(|_| {
            let t = std::time::Instant::now();
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            scene.draw(&mut encoder, &cv, &dv);
            ctx.queue.submit([encoder.finish()]);
            let _ = ctx.device.poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            });
            t.elapsed()
        })
        .collect()
}

/// Averages N x N sample blocks like the CPU renderer: colour sums over hit samples
/// divided by N², alpha = coverage; normals are the normalised sum over hits.
fn downsample(samples: &[Vec4], width: u32, height: u32, ss: u32, aov: Aov) -> Image {
    let (w, h, ss) = (width as usize, height as usize, ss as usize);
    let mut pixels = vec![Vec4::ZERO; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut sum = Vec3::ZERO;
            let mut hits = 0u32;
            for sy in 0..ss {
                for sx in 0..ss {
                    let s = samples[(y * ss + sy) * w * ss + x * ss + sx];
                    if s.w > 0.0 {
                        sum += s.truncate();
                        hits += 1;
                    }
                }
            }
            let n = (ss * ss) as f32;
            pixels[y * w + x] = match aov {
                Aov::Shading => (sum / n).extend(hits as f32 / n),
                Aov::Normal if hits > 0 => sum.normalize_or_zero().extend(hits as f32 / n),
                Aov::Normal => Vec4::ZERO,
            };
        }
    }
    Image { width, height, pixels }
}
