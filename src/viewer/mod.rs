//! The interactive viewer: a winit window showing the GPU renderer's image, an orbit /
//! pan / zoom camera ([`orbit`]), and egui controls for each layer's gain and sign, sigma,
//! the light directions and every Phong parameter ([`panel`]). The scene is drawn
//! offscreen exactly as `drape render --backend gpu` draws it, then shown in the window
//! ([`gfx`]); screenshots (key S, or `--frames N --screenshot OUT.png`) are that
//! offscreen image.

pub mod gfx;
pub mod orbit;
pub mod panel;

use std::path::PathBuf;

use glam::Vec2;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::WindowId;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::gpu::GpuScene;
use crate::image::Aov;
use crate::model::LegendPlace;
use crate::pipeline::{edit_layers, LayerEdit, Prepared};
use gfx::Gfx;
use orbit::Orbit;
use panel::PanelState;

/// How the viewer runs.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    /// Render this many frames, save the screenshot (if any) and exit.
    pub frames: Option<u32>,
    /// Where screenshots go (default `out/screenshot.png`).
    pub screenshot: Option<PathBuf>,
}

/// The run state: the scene, the camera, the panel, and the graphics once the window is up.
struct App {
    prepared: Prepared,
    opts: ViewOptions,
    gfx: Option<Gfx>,
    orbit: Orbit,
    /// The prepared camera is used as is until the user moves the view.
    moved: bool,
    panel: PanelState,
    frames: u32,
    drag: Option<(MouseButton, Vec2)>,
    cursor: Vec2,
    error: Option<Error>,
    egui: egui::Context,
    /// The legend shown in the panel, and what it was drawn from (gains, sigmas, camera,
    /// material and lights), so it is redrawn only when one changes.
    legend: Option<(egui::TextureHandle, [usize; 2])>,
    legend_of: String,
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

    /// Starts orbiting from the prepared camera around the surface's centre.
    fn start_moving(&mut self) {
        if !self.moved {
            let (lo, hi) = self.prepared.surface.mesh().bounds();
            self.orbit = Orbit::from_camera(&self.prepared.camera, (lo + hi) * 0.5);
            self.moved = true;
        }
    }

    /// The panel's sigmas and gains (in stack order) as edits of the settings' layers.
    fn layer_edits(&self) -> Vec<LayerEdit> {
        let stack = self.prepared.stack.layers();
        stack
            .iter()
            .zip(self.panel.sigmas.iter().zip(&self.panel.gains))
            .map(|(l, (&sigma, &gain))| LayerEdit {
                name: l.name.clone(),
                sigma,
                gain,
            })
            .collect()
    }

    /// Applies the panel's sigmas and gains when they changed: the settings are edited
    /// and planned again as `drape render` plans them ([`edit_layers`]), and the layer
    /// maps rebuilt and uploaded when a sigma or a pick changed. An edit that cannot be
    /// made (two layers with one sigma) is reported and undone.
    fn apply_layer_edits(&mut self) -> Result<()> {
        let edits = self.layer_edits();
        let unchanged = self
            .prepared
            .stack
            .layers()
            .iter()
            .zip(&edits)
            .all(|(l, e)| l.sigma == e.sigma && l.gain == e.gain);
        if unchanged {
            return Ok(());
        }
        match edit_layers(&mut self.prepared, &edits) {
            Ok(rebuilt) => {
                if rebuilt {
                    let gfx = self.gfx.as_mut().expect("initialised");
                    let p = &self.prepared;
                    gfx.scene = GpuScene::new(&gfx.ctx, &p.surface, &p.stack, &p.shading)?;
                }
            }
            Err(e) => eprintln!("error: {e}"),
        }
        self.panel = PanelState {
            want_screenshot: self.panel.want_screenshot,
            ..PanelState::of(&self.prepared.stack)
        };
        Ok(())
    }

    /// Writes what `drape render --backend gpu` renders of the current view: the
    /// planned samples a pixel (the window shows one a pixel while it is moved).
    fn screenshot(&mut self) -> Result<PathBuf> {
        let camera = self.camera();
        let options = self.prepared.options();
        let gfx = self.gfx.as_mut().expect("initialised");
        let mut image = crate::gpu::render_scene(&gfx.ctx, &mut gfx.scene, &self.prepared.shading, &camera, options)?;
        if let Some(tone) = &self.prepared.tone {
            tone.apply_pixels(&mut image.pixels);
        }
        let path = self
            .opts
            .screenshot
            .clone()
            .unwrap_or_else(|| PathBuf::from("out/screenshot.png"));
        crate::output::write_image(&image, Aov::Shading, &path)?;
        Ok(path)
    }

    /// Redraws the panel's legend (the PNG legend, `crate::legend`) when the gains,
    /// sigmas, camera, material or lights it shows have changed.
    fn update_legend(&mut self, camera: &Camera) -> Result<()> {
        let p = &self.prepared;
        let of = format!(
            "{:?}{:?}{:?}{:?}{:?}",
            self.panel.gains, self.panel.sigmas, camera, p.shading.material, p.shading.lighting_view
        );
        if of == self.legend_of {
            return Ok(());
        }
        self.legend_of = of;
        // the panel's gains, by layer name
        let mut keys = p.keys.clone();
        for key in keys.iter_mut() {
            if let Some(k) = p.stack.layers().iter().position(|l| l.name == key.name) {
                key.gain = self.panel.gains[k];
            }
        }
        let inputs = crate::legend::LegendInputs {
            place: LegendPlace::Right,
            camera,
            bounds: p.surface.bounds(),
            keys: &keys,
            shading: &p.shading,
            georeferenced: p.surface.georeferenced(),
            exaggeration: p.surface.exaggeration(),
            tone: p.tone.as_ref(),
        };
        self.legend = match crate::legend::legend_of(inputs) {
            Some(l) => {
                let panel = crate::legend::draw(&l, (0, 0))?;
                let size = [panel.width as usize, panel.height as usize];
                let image = egui::ColorImage::from_rgba_unmultiplied(size, &panel.rgba);
                let tex = self.egui.load_texture("legend", image, egui::TextureOptions::NEAREST);
                Some((tex, size))
            }
            None => None,
        };
        Ok(())
    }

    fn frame(&mut self) -> Result<()> {
        self.apply_layer_edits()?;
        let camera = self.camera();
        self.update_legend(&camera)?;
        let legend = self.legend.clone();
        let gfx = self.gfx.as_mut().expect("initialised");
        let raw = gfx.egui_state.take_egui_input(&gfx.window);
        let names: Vec<String> = self.prepared.stack.layers().iter().map(|l| l.name.clone()).collect();
        let (panel, shading) = (&mut self.panel, &mut self.prepared.shading);
        let output = self.egui.run_ui(raw, |ui| {
            egui::Panel::right("controls").exact_size(300.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    panel::controls(ui, panel, &names, shading);
                    if let Some((tex, size)) = &legend {
                        ui.separator();
                        ui.label("Legend");
                        let size = egui::vec2(size[0] as f32, size[1] as f32);
                        ui.image(egui::load::SizedTexture::new(tex.id(), size));
                    }
                });
            });
        });
        let shading = &self.prepared.shading;
        gfx.scene.set_material(&shading.material);
        gfx.scene.set_gains(&self.panel.gains);
        gfx.scene.params.ambient = shading.lighting_view.ambient.extend(0.0).to_array();
        gfx.scene.set_view(&gfx.ctx, &camera, shading, Aov::Shading);
        if gfx.present(&self.egui, output) {
            self.frames += 1;
        }
        Ok(())
    }

    fn on_key(&mut self, event_loop: &ActiveEventLoop, key: Key) {
        match key {
            Key::Character(c) if c.eq_ignore_ascii_case("s") => match self.screenshot() {
                Ok(p) => eprintln!("screenshot: {}", p.display()),
                Err(e) => eprintln!("error: {e}"),
            },
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            _ => {}
        }
    }

    fn on_cursor(&mut self, p: Vec2) {
        if let Some((button, last)) = self.drag {
            self.start_moving();
            match button {
                MouseButton::Left => self.orbit.rotate(p - last),
                _ => {
                    let c = self.prepared.camera;
                    self.orbit.pan(p - last, c.width, c.height);
                }
            }
            self.drag = Some((button, p));
        }
        self.cursor = p;
    }

    /// After a redraw: the screenshot asked for, and the exit after `--frames N` (true
    /// when it exits).
    fn after_frame(&mut self, event_loop: &ActiveEventLoop) -> bool {
        if std::mem::take(&mut self.panel.want_screenshot) {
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
            return true;
        }
        false
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_none() {
            match Gfx::new(event_loop, &self.prepared, &self.egui) {
                Ok(gfx) => {
                    gfx.window.request_redraw();
                    self.gfx = Some(gfx);
                }
                Err(e) => {
                    self.error = Some(e);
                    event_loop.exit();
                }
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(gfx) = self.gfx.as_mut() else { return };
        let consumed = gfx.egui_state.on_window_event(&gfx.window, &event).consumed;
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => gfx.resize(size.width, size.height),
            WindowEvent::KeyboardInput { event, .. } if !consumed && event.state == ElementState::Pressed => {
                self.on_key(event_loop, event.logical_key)
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.on_cursor(Vec2::new(position.x as f32, position.y as f32))
            }
            WindowEvent::MouseInput { state, button, .. } if !consumed => {
                self.drag = (state == ElementState::Pressed).then_some((button, self.cursor));
            }
            WindowEvent::MouseWheel { delta, .. } if !consumed => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.start_moving();
                self.orbit.zoom(lines);
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame() {
                    self.error = Some(e);
                    event_loop.exit();
                    return;
                }
                if self.after_frame(event_loop) {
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
pub fn run(prepared: Prepared, opts: ViewOptions) -> Result<()> {
    let event_loop = EventLoop::new().map_err(|e| Error::Window(format!("cannot open a window (no display?): {e}")))?;
    let (lo, hi) = prepared.surface.mesh().bounds();
    let orbit = Orbit::from_camera(&prepared.camera, (lo + hi) * 0.5);
    let mut app = App {
        panel: PanelState::of(&prepared.stack),
        prepared,
        opts,
        gfx: None,
        orbit,
        moved: false,
        frames: 0,
        drag: None,
        cursor: Vec2::ZERO,
        error: None,
        egui: egui::Context::default(),
        legend: None,
        legend_of: String::new(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::Window(format!("viewer: {e}")))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
