//! The viewer's control panel (egui): each layer's gain, sign and sigma, the lights and
//! every Phong parameter, and the screenshot button.

use std::sync::Arc;

use glam::Vec3;

use crate::perturb::LayerStack;
use crate::shade::Shading;

/// What the panel edits besides the shading itself.
#[derive(Clone, Debug, Default)]
pub struct PanelState {
    /// Gain per layer, in stack order.
    pub gains: Vec<f32>,
    /// Sigma per layer, in stack order.
    pub sigmas: Vec<f64>,
    /// Save the offscreen image after the next frame.
    pub want_screenshot: bool,
}

impl PanelState {
    /// The gains and sigmas of `stack`.
    pub fn of(stack: &LayerStack) -> PanelState {
        PanelState {
            gains: stack.layers().iter().map(|l| l.gain).collect(),
            sigmas: stack.layers().iter().map(|l| l.sigma).collect(),
            ..PanelState::default()
        }
    }
}

/// Installs the fonts the project ships (egui has none by default).
pub fn install_fonts(ctx: &egui::Context) {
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

/// Draws the panel; edits `state` and `shading` in place.
pub fn controls(ui: &mut egui::Ui, state: &mut PanelState, names: &[String], shading: &mut Shading) {
    ui.heading("drape");
    ui.label("drag: orbit, right-drag: pan, wheel: zoom, S: screenshot");
    if ui.button("Save screenshot").clicked() {
        state.want_screenshot = true;
    }
    ui.separator();
    layer_controls(ui, state, names);
    ui.separator();
    light_controls(ui, shading);
    ui.separator();
    material_controls(ui, shading);
}

fn layer_controls(ui: &mut egui::Ui, state: &mut PanelState, names: &[String]) {
    ui.label("Layers");
    for (k, name) in names.iter().enumerate() {
        ui.horizontal(|ui| {
            ui.label(name);
            ui.add(egui::Slider::new(&mut state.gains[k], -3.0..=3.0).text("gain"));
            if ui.button("±").on_hover_text("bumps <-> dimples").clicked() {
                state.gains[k] = -state.gains[k];
            }
        });
        let before = state.sigmas[k];
        ui.add(
            egui::DragValue::new(&mut state.sigmas[k])
                .speed(before * 0.01)
                .prefix("sigma ")
                .range(1e-6..=1e9),
        );
    }
}

fn light_controls(ui: &mut egui::Ui, shading: &mut Shading) {
    ui.label("Lights (view space: x right, y up, z toward you)");
    for (k, l) in shading.lighting_view.lights.iter_mut().enumerate() {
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
}

fn material_controls(ui: &mut egui::Ui, shading: &mut Shading) {
    ui.label("Phong");
    let m = &mut shading.material;
    ui.add(egui::Slider::new(&mut m.ka, 0.0..=1.0).text("ka"));
    ui.add(egui::Slider::new(&mut m.kd, 0.0..=1.0).text("kd"));
    ui.add(egui::Slider::new(&mut m.ks, 0.0..=1.0).text("ks"));
    ui.add(egui::Slider::new(&mut m.n, 1.0..=200.0).text("n"));
    let mut ia = shading.lighting_view.ambient.x;
    if ui.add(egui::Slider::new(&mut ia, 0.0..=2.0).text("Ia")).changed() {
        shading.lighting_view.ambient = Vec3::splat(ia);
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
