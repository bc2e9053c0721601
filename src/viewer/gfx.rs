//! The viewer's window and graphics: the winit window and its wgpu surface, the scene
//! drawn offscreen exactly as `drape render --backend gpu` draws it, the blit that shows
//! that image in the window (`shaders/blit.wgsl`), and egui on top.

use std::sync::Arc;

use winit::event_loop::ActiveEventLoop;
use winit::window::Window;

use crate::error::{Error, Result};
use crate::gpu::context::shader_and_layout;
use crate::gpu::shared::BlitParams;
use crate::gpu::{offscreen_targets, read_texture, GpuContext, GpuScene};
use crate::image::Image;
use crate::pipeline::Prepared;

/// Window pixels the control panel takes on the right.
pub const PANEL_WIDTH: u32 = 320;

/// Grey level of the window behind the image.
const BACKGROUND: f32 = 0.1;

/// The window, its surface and device, the uploaded scene and the offscreen targets.
pub struct Gfx {
    /// The window.
    pub window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    /// The device.
    pub ctx: GpuContext,
    /// The uploaded scene.
    pub scene: GpuScene,
    color: wgpu::Texture,
    depth: wgpu::Texture,
    blit: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    blit_uniform: wgpu::Buffer,
    /// egui's window integration.
    pub egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
    /// The blit's relief contrast curve ([`crate::display::Tone::uniform`]).
    tone: [f32; 4],
}

impl Gfx {
    /// Opens a window for `prepared`'s image plus the panel, a device that can present to
    /// it, and uploads the scene. Window failures are [`Error::Window`], device ones
    /// [`Error::Device`].
    pub fn new(event_loop: &ActiveEventLoop, prepared: &Prepared, egui: &egui::Context) -> Result<Gfx> {
        let cam = prepared.camera;
        let attrs = Window::default_attributes()
            .with_title("drape")
            .with_inner_size(winit::dpi::PhysicalSize::new(
                cam.width + PANEL_WIDTH,
                cam.height.max(480),
            ));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .map_err(|e| Error::Window(format!("cannot open a window: {e}")))?,
        );
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| Error::Window(format!("cannot create a surface: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| Error::Device(format!("no GPU adapter for the window: {e}")))?;
        let ctx = GpuContext::open(&adapter, "drape viewer").map_err(Error::Device)?;
        let size = window.inner_size();
        let config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| Error::Window("the window surface is not supported by the adapter".into()))?;
        surface.configure(&ctx.device, &config);
        let scene = GpuScene::new(&ctx, &prepared.surface, &prepared.stack, &prepared.shading)?;
        let (color, depth) = offscreen_targets(&ctx, cam.width, cam.height);
        let bits = ctx.caps.color_format == wgpu::TextureFormat::Rgba32Uint;
        let blit_layout = blit_bind_group_layout(&ctx.device, bits);
        let blit = blit_pipeline(&ctx.device, &blit_layout, config.format, bits);
        let blit_uniform = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("blit"),
            size: std::mem::size_of::<BlitParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        super::panel::install_fonts(egui);
        let egui_state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.device.limits().max_texture_dimension_2d as usize),
        );
        let egui_renderer = egui_wgpu::Renderer::new(&ctx.device, config.format, Default::default());
        eprintln!("viewer: {}", ctx.describe());
        Ok(Gfx {
            window,
            surface,
            config,
            ctx,
            scene,
            color,
            depth,
            blit,
            blit_layout,
            blit_uniform,
            tone: crate::display::Tone::uniform(prepared.tone.as_ref()),
            egui_state,
            egui_renderer,
        })
    }

    /// Follows a window resize.
    pub fn resize(&mut self, width: u32, height: u32) {
        self.config.width = width.max(1);
        self.config.height = height.max(1);
        self.surface.configure(&self.ctx.device, &self.config);
    }

    /// The offscreen image of the last frame.
    pub fn screenshot(&self) -> Result<Image> {
        read_texture(&self.ctx, &self.color)
    }

    /// Draws the uploaded scene offscreen (its view set already), shows it in the window
    /// with egui's `output` on top, and presents. Returns false when the surface was not
    /// ready (it is reconfigured; nothing was drawn).
    pub fn present(&mut self, egui: &egui::Context, output: egui::FullOutput) -> bool {
        self.egui_state
            .handle_platform_output(&self.window, output.platform_output);
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            _ => {
                self.surface.configure(&self.ctx.device, &self.config);
                return false;
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let device = &self.ctx.device;
        let mut encoder = device.create_command_encoder(&Default::default());
        self.scene.draw(
            &mut encoder,
            &self.color.create_view(&Default::default()),
            &self.depth.create_view(&Default::default()),
        );
        self.write_blit_params();
        let color_view = self.color.create_view(&Default::default());
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("blit"),
            layout: &self.blit_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.blit_uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&color_view),
                },
            ],
        });
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [self.config.width, self.config.height],
            pixels_per_point: output.pixels_per_point,
        };
        let tris = egui.tessellate(output.shapes, output.pixels_per_point);
        for (id, deltas) in &output.textures_delta.set {
            for delta in deltas {
                self.egui_renderer.update_texture(device, &self.ctx.queue, *id, delta);
            }
        }
        self.egui_renderer
            .update_buffers(device, &self.ctx.queue, &mut encoder, &tris, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("window"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            pass.set_pipeline(&self.blit);
            pass.set_bind_group(0, &bind, &[]);
            pass.draw(0..3, 0..1);
            self.egui_renderer.render(&mut pass, &tris, &screen);
        }
        for id in &output.textures_delta.free {
            self.egui_renderer.free_texture(id);
        }
        self.ctx.queue.submit([encoder.finish()]);
        self.ctx.queue.present(frame);
        true
    }

    fn write_blit_params(&self) {
        let params = BlitParams {
            image_size: [self.color.width() as f32, self.color.height() as f32],
            window_size: [
                (self.config.width as f32 - PANEL_WIDTH as f32).max(1.0),
                self.config.height as f32,
            ],
            encode_srgb: u32::from(!self.config.format.is_srgb()),
            pad: 0,
            background: [BACKGROUND, 0.0],
            tone: self.tone,
        };
        self.ctx
            .queue
            .write_buffer(&self.blit_uniform, 0, bytemuck::bytes_of(&params));
    }
}

/// The blit's bind group: its uniform and the offscreen image (`bits`: an `Rgba32Uint` one).
fn blit_bind_group_layout(device: &wgpu::Device, bits: bool) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("blit"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: if bits {
                        wgpu::TextureSampleType::Uint
                    } else {
                        wgpu::TextureSampleType::Float { filterable: false }
                    },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
        ],
    })
}

/// The blit from the offscreen image to the window's `format`; `bits`: the image is an
/// `Rgba32Uint` target holding f32 bits (`Capabilities::color_format`), read as such.
fn blit_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    format: wgpu::TextureFormat,
    bits: bool,
) -> wgpu::RenderPipeline {
    let source = include_str!("../../shaders/blit.wgsl");
    let source = if bits {
        source
            .replace("var image: texture_2d<f32>;", "var image: texture_2d<u32>;")
            .replace(
                "let t = textureLoad(image, vec2<i32>(q), 0);",
                "let t = bitcast<vec4<f32>>(textureLoad(image, vec2<i32>(q), 0));",
            )
    } else {
        source.to_string()
    };
    let (module, pipeline_layout) = shader_and_layout(device, "blit.wgsl", &source, layout);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("blit"),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
