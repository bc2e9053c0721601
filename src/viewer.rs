//! The interactive viewer: a winit window showing the GPU renderer's image, an orbit /
//! pan / zoom camera, and egui controls for each layer's gain and sign, sigma, the light
//! directions and every Phong parameter. The scene is drawn offscreen exactly as
//! `drape render --backend gpu` draws it, then shown in the window; screenshots (key S, or
//! `--frames N --screenshot OUT.png`) are that offscreen image.

use std::path::PathBuf;
use std::sync::Arc;

use glam::{Vec2, Vec3};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use crate::camera::{view_direction, Camera, Projection};
use crate::cpu::Aov;
use crate::error::{Error, Result};
use crate::gpu::{offscreen_targets, read_texture, GpuContext, GpuScene};
use crate::pipeline::{build_layers, Prepared};
use crate::scene::LoadedScene;

/// How the viewer runs.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    /// Render this many frames, save the screenshot (if any) and exit.
    pub frames: Option<u32>,
    /// Where screenshots go (default `out/screenshot.png`).
    pub screenshot: Option<PathBuf>,
}

/// Orbit camera state around a target.
#[derive(Clone, Copy, Debug)]
struct Orbit {
    target: Vec3,
    azimuth: f32,
    elevation: f32,
    distance: f32,
    projection: Projection,
}

impl Orbit {
    fn from_camera(cam: &Camera, target: Vec3) -> Orbit {
        let d = cam.eye - target;
        let dir = d.normalize_or(Vec3::Y);
        Orbit {
            target,
            azimuth: dir.x.atan2(-dir.z).to_degrees(),
            elevation: dir.y.clamp(-1.0, 1.0).asin().to_degrees(),
            distance: d.length().max(1e-6),
            projection: cam.projection,
        }
    }

    fn camera(&self, width: u32, height: u32) -> Camera {
        let dir = view_direction(self.azimuth, self.elevation);
        let up = if self.elevation.abs() > 89.0 {
            -Vec3::new(self.azimuth.to_radians().sin(), 0.0, -self.azimuth.to_radians().cos())
        } else {
            Vec3::Y
        };
        Camera::look_at(
            self.target + dir * self.distance,
            self.target,
            up,
            self.projection,
            width,
            height,
        )
    }
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: GpuContext,
    scene: GpuScene,
    color: wgpu::Texture,
    depth: wgpu::Texture,
    blit: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    blit_uniform: wgpu::Buffer,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
}

struct App {
    prepared: Prepared,
    scene_file: LoadedScene,
    opts: ViewOptions,
    gfx: Option<Gfx>,
    orbit: Orbit,
    /// The prepared camera is used as is until the user moves the view.
    moved: bool,
    gains: Vec<f32>,
    sigmas: Vec<f64>,
    rebuild: bool,
    frames: u32,
    drag: Option<(MouseButton, Vec2)>,
    cursor: Vec2,
    error: Option<Error>,
    egui: egui::Context,
    /// Save the offscreen image after the next frame.
    want_screenshot: bool,
}

fn install_fonts(ctx: &egui::Context) {
    let mut fonts = egui::FontDefinitions::empty();
    for (name, bytes) in [
        ("ubuntu", epaint_default_fonts::UBUNTU_LIGHT),
        ("hack", epaint_default_fonts::HACK_REGULAR),
    ] {
        fonts
            .font_data
            .insert(name.into(), Arc::new(egui::FontData::from_static(bytes)));
    }
    fonts
        .families
        .insert(egui::FontFamily::Proportional, vec!["ubuntu".into()]);
    fonts.families.insert(egui::FontFamily::Monospace, vec!["hack".into()]);
    ctx.set_fonts(fonts);
}

impl App {
    fn camera(&self) -> Camera {
        let c = self.prepared.camera;
        if self.moved {
            self.orbit.camera(c.width, c.height)
        } else {
            c
        }
    }

    fn init(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let cam = self.prepared.camera;
        let attrs = Window::default_attributes()
            .with_title("drape")
            .with_inner_size(winit::dpi::PhysicalSize::new(cam.width + 320, cam.height.max(480)));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .map_err(|e| Error::Usage(format!("cannot open a window: {e}")))?,
        );
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| Error::Usage(format!("cannot create a surface: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| Error::Usage(format!("no GPU adapter for the window: {e}")))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("drape viewer"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| Error::Usage(format!("cannot open {}: {e}", info.name)))?;
        let ctx = GpuContext { device, queue, info };
        let size = window.inner_size();
        let config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| Error::Usage("the window surface is not supported by the adapter".into()))?;
        surface.configure(&ctx.device, &config);
        let p = &self.prepared;
        let scene = GpuScene::new(&ctx, &p.surface, &p.stack, &p.shading)?;
        let (color, depth) = offscreen_targets(&ctx, cam.width, cam.height);
        let module = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("blit.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../shaders/blit.wgsl").into()),
        });
        let blit_layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit = ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("blit"),
            layout: Some(&layout),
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
                    format: config.format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let blit_uniform = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("blit"),
            size: 32,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        install_fonts(&self.egui);
        let egui_state = egui_winit::State::new(
            self.egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.device.limits().max_texture_dimension_2d as usize),
        );
        let egui_renderer = egui_wgpu::Renderer::new(&ctx.device, config.format, Default::default());
        eprintln!("viewer: {}", ctx.describe());
        self.gfx = Some(Gfx {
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
            egui_state,
            egui_renderer,
        });
        Ok(())
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("drape");
        ui.label("drag: orbit, right-drag: pan, wheel: zoom, S: screenshot");
        if ui.button("Save screenshot").clicked() {
            self.want_screenshot = true;
        }
        ui.separator();
        ui.label("Layers");
        let names: Vec<String> = self.prepared.stack.layers().iter().map(|l| l.name.clone()).collect();
        for (k, name) in names.iter().enumerate() {
            ui.horizontal(|ui| {
                ui.label(name);
                ui.add(egui::Slider::new(&mut self.gains[k], -3.0..=3.0).text("gain"));
                if ui.button("±").on_hover_text("bumps <-> dimples").clicked() {
                    self.gains[k] = -self.gains[k];
                }
            });
            let before = self.sigmas[k];
            ui.add(
                egui::DragValue::new(&mut self.sigmas[k])
                    .speed(before * 0.01)
                    .prefix("sigma ")
                    .range(1e-6..=1e9),
            );
            if self.sigmas[k] != before {
                self.rebuild = true;
            }
        }
        ui.separator();
        ui.label("Lights (view space: x right, y up, z toward you)");
        let lights = &mut self.prepared.shading.lighting_view.lights;
        for (k, l) in lights.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                ui.label(format!("{k}"));
                let mut d = l.dir;
                ui.add(egui::DragValue::new(&mut d.x).speed(0.01).prefix("x "));
                ui.add(egui::DragValue::new(&mut d.y).speed(0.01).prefix("y "));
                ui.add(egui::DragValue::new(&mut d.z).speed(0.01).prefix("z "));
                if let Some(n) = d.try_normalize() {
                    l.dir = n;
                }
                let mut i = l.intensity.x;
                if ui.add(egui::Slider::new(&mut i, 0.0..=2.0).text("Ip")).changed() {
                    l.intensity = Vec3::splat(i);
                }
            });
        }
        ui.separator();
        ui.label("Phong");
        let m = &mut self.prepared.shading.material;
        ui.add(egui::Slider::new(&mut m.ka, 0.0..=1.0).text("ka"));
        ui.add(egui::Slider::new(&mut m.kd, 0.0..=1.0).text("kd"));
        ui.add(egui::Slider::new(&mut m.ks, 0.0..=1.0).text("ks"));
        ui.add(egui::Slider::new(&mut m.n, 1.0..=200.0).text("n"));
        let mut ia = self.prepared.shading.lighting_view.ambient.x;
        if ui.add(egui::Slider::new(&mut ia, 0.0..=2.0).text("Ia")).changed() {
            self.prepared.shading.lighting_view.ambient = Vec3::splat(ia);
        }
        ui.horizontal(|ui| {
            let mut od = m.od.to_array();
            ui.label("Od");
            if ui.color_edit_button_rgb(&mut od).changed() {
                m.od = Vec3::from(od);
            }
            let mut os = m.os.to_array();
            ui.label("Os");
            if ui.color_edit_button_rgb(&mut os).changed() {
                m.os = Vec3::from(os);
            }
        });
    }

    fn rebuild_layers(&mut self) -> Result<()> {
        let gfx = self.gfx.as_mut().expect("initialised");
        let mut specs = self.prepared.specs.clone();
        // the stack is in descending-sigma order; map back to specs by name
        for (l, sigma) in self.prepared.stack.layers().iter().zip(&self.sigmas) {
            if let Some(s) = specs
                .iter_mut()
                .find(|s| s.name.as_deref() == Some(l.name.as_str()) || s.sigma == l.sigma)
            {
                s.sigma = *sigma;
            }
        }
        let mut notes = Vec::new();
        let stack = build_layers(
            &self.scene_file,
            &specs,
            &self.prepared.surface,
            self.prepared.derivative,
            &mut notes,
        )?;
        self.prepared.specs = specs;
        self.prepared.stack = stack;
        self.gains = self.prepared.stack.layers().iter().map(|l| l.gain).collect();
        self.sigmas = self.prepared.stack.layers().iter().map(|l| l.sigma).collect();
        let p = &self.prepared;
        gfx.scene = GpuScene::new(&gfx.ctx, &p.surface, &p.stack, &p.shading)?;
        Ok(())
    }

    fn screenshot(&self) -> Result<PathBuf> {
        let gfx = self.gfx.as_ref().expect("initialised");
        let image = read_texture(&gfx.ctx, &gfx.color)?;
        let path = self
            .opts
            .screenshot
            .clone()
            .unwrap_or_else(|| PathBuf::from("out/screenshot.png"));
        crate::output::write_image(&image, Aov::Shading, &path)?;
        Ok(path)
    }

    fn frame(&mut self) -> Result<()> {
        if self.rebuild {
            self.rebuild = false;
            self.rebuild_layers()?;
        }
        let camera = self.camera();
        let raw = {
            let gfx = self.gfx.as_mut().expect("initialised");
            gfx.egui_state.take_egui_input(&gfx.window)
        };
        let egui_ctx = self.egui.clone();
        let output = egui_ctx.run_ui(raw, |ui| {
            egui::Panel::right("controls").exact_size(300.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
            });
        });
        let gfx = self.gfx.as_mut().expect("initialised");
        gfx.egui_state
            .handle_platform_output(&gfx.window, output.platform_output);
        gfx.scene.set_material(&self.prepared.shading.material);
        gfx.scene.set_gains(&self.gains);
        gfx.scene.params.ambient = self.prepared.shading.lighting_view.ambient.extend(0.0).to_array();
        gfx.scene
            .set_view(&gfx.ctx, &camera, &self.prepared.shading, Aov::Shading);

        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            _ => {
                gfx.surface.configure(&gfx.ctx.device, &gfx.config);
                return Ok(());
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let device = &gfx.ctx.device;
        let mut encoder = device.create_command_encoder(&Default::default());
        gfx.scene.draw(
            &mut encoder,
            &gfx.color.create_view(&Default::default()),
            &gfx.depth.create_view(&Default::default()),
        );

        let srgb_surface = gfx.config.format.is_srgb();
        let uniform: [f32; 8] = [
            gfx.color.width() as f32,
            gfx.color.height() as f32,
            (gfx.config.width as f32 - 320.0).max(1.0),
            gfx.config.height as f32,
            f32::from_bits(if srgb_surface { 0 } else { 1 }),
            0.0,
            0.1,
            0.0,
        ];
        gfx.ctx
            .queue
            .write_buffer(&gfx.blit_uniform, 0, bytemuck::cast_slice(&uniform));
        let color_view = gfx.color.create_view(&Default::default());
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("blit"),
            layout: &gfx.blit_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: gfx.blit_uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&color_view),
                },
            ],
        });
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [gfx.config.width, gfx.config.height],
            pixels_per_point: output.pixels_per_point,
        };
        let tris = self.egui.tessellate(output.shapes, output.pixels_per_point);
        for (id, deltas) in &output.textures_delta.set {
            for delta in deltas {
                gfx.egui_renderer.update_texture(device, &gfx.ctx.queue, *id, delta);
            }
        }
        gfx.egui_renderer
            .update_buffers(device, &gfx.ctx.queue, &mut encoder, &tris, &screen);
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
            pass.set_pipeline(&gfx.blit);
            pass.set_bind_group(0, &bind, &[]);
            pass.draw(0..3, 0..1);
            gfx.egui_renderer.render(&mut pass, &tris, &screen);
        }
        for id in &output.textures_delta.free {
            gfx.egui_renderer.free_texture(id);
        }
        gfx.ctx.queue.submit([encoder.finish()]);
        gfx.ctx.queue.present(frame);
        self.frames += 1;
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_none() {
            if let Err(e) = self.init(event_loop) {
                self.error = Some(e);
                event_loop.exit();
                return;
            }
            self.gfx.as_ref().unwrap().window.request_redraw();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(gfx) = self.gfx.as_mut() else { return };
        let consumed = gfx.egui_state.on_window_event(&gfx.window, &event).consumed;
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                gfx.config.width = size.width.max(1);
                gfx.config.height = size.height.max(1);
                gfx.surface.configure(&gfx.ctx.device, &gfx.config);
            }
            WindowEvent::KeyboardInput { event, .. } if !consumed && event.state == ElementState::Pressed => {
                match event.logical_key {
                    Key::Character(c) if c.eq_ignore_ascii_case("s") => match self.screenshot() {
                        Ok(p) => eprintln!("screenshot: {}", p.display()),
                        Err(e) => eprintln!("error: {e}"),
                    },
                    Key::Named(NamedKey::Escape) => event_loop.exit(),
                    _ => {}
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let p = Vec2::new(position.x as f32, position.y as f32);
                if let Some((button, last)) = self.drag {
                    let d = p - last;
                    if !self.moved {
                        let (lo, hi) = self.prepared.surface.mesh.bounds();
                        self.orbit = Orbit::from_camera(&self.prepared.camera, (lo + hi) * 0.5);
                        self.moved = true;
                    }
                    match button {
                        MouseButton::Left => {
                            self.orbit.azimuth -= 0.3 * d.x;
                            self.orbit.elevation = (self.orbit.elevation + 0.3 * d.y).clamp(-89.9, 90.0);
                        }
                        _ => {
                            let cam = self
                                .orbit
                                .camera(self.prepared.camera.width, self.prepared.camera.height);
                            let scale = match cam.projection {
                                Projection::Orthographic { height } => height / cam.height as f32,
                                Projection::Perspective { .. } => self.orbit.distance / cam.height as f32,
                            };
                            self.orbit.target += (-cam.right * d.x + cam.up * d.y) * scale;
                        }
                    }
                    self.drag = Some((button, p));
                }
                self.cursor = p;
            }
            WindowEvent::MouseInput { state, button, .. } if !consumed => {
                self.drag = (state == ElementState::Pressed).then_some((button, self.cursor));
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                if !self.moved {
                    let (lo, hi) = self.prepared.surface.mesh.bounds();
                    self.orbit = Orbit::from_camera(&self.prepared.camera, (lo + hi) * 0.5);
                    self.moved = true;
                }
                let f = 0.9f32.powf(lines);
                match &mut self.orbit.projection {
                    Projection::Orthographic { height } => *height *= f,
                    Projection::Perspective { .. } => self.orbit.distance *= f,
                }
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame() {
                    self.error = Some(e);
                    event_loop.exit();
                    return;
                }
                if std::mem::take(&mut self.want_screenshot) {
                    match self.screenshot() {
                        Ok(p) => eprintln!("screenshot: {}", p.display()),
                        Err(e) => eprintln!("error: {e}"),
                    }
                }
                if self.opts.frames.is_some_and(|n| self.frames >= n) {
                    if self.opts.screenshot.is_some() {
                        match self.screenshot() {
                            Ok(p) => println!("wrote {}", p.display()),
                            Err(e) => self.error = Some(e),
                        }
                    }
                    event_loop.exit();
                    return;
                }
            }
            _ => {}
        }
        if let Some(gfx) = self.gfx.as_ref() {
            gfx.window.request_redraw();
        }
    }
}

/// Opens the viewer on a prepared scene; returns when the window closes (or after
/// `opts.frames` frames).
pub fn run(prepared: Prepared, scene_file: LoadedScene, opts: ViewOptions) -> Result<()> {
    let event_loop = EventLoop::new().map_err(|e| Error::Usage(format!("cannot open a window (no display?): {e}")))?;
    let gains = prepared.stack.layers().iter().map(|l| l.gain).collect();
    let sigmas = prepared.stack.layers().iter().map(|l| l.sigma).collect();
    let (lo, hi) = prepared.surface.mesh.bounds();
    let orbit = Orbit::from_camera(&prepared.camera, (lo + hi) * 0.5);
    let mut app = App {
        prepared,
        scene_file,
        opts,
        gfx: None,
        orbit,
        moved: false,
        gains,
        sigmas,
        rebuild: false,
        frames: 0,
        drag: None,
        cursor: Vec2::ZERO,
        error: None,
        egui: egui::Context::default(),
        want_screenshot: false,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::Usage(format!("viewer: {e}")))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
