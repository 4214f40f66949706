//! The egui frame: the 3D view (the last frame, upscaled), mouse and keys on it, the
//! wireframe, the frame-time overlay and the settings panel.

use egui::{Color32, Pos2, Rect, Sense, Stroke};

use super::App;
use crate::keys::Key;
use crate::script::Settings;
use crate::stats;

/// Points of wheel scroll per zoom step (egui scrolls 50 points per wheel line).
const POINTS_PER_STEP: f32 = 50.0;

/// Draws one frame of UI; returns a key to act on.
pub(super) fn ui(app: &mut App, ui: &mut egui::Ui) -> Option<Key> {
    let rect = ui.max_rect();
    let ppp = ui.ctx().pixels_per_point();
    if let Some(t) = &app.texture {
        let uv = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
        ui.painter().image(t.id(), rect, uv, Color32::WHITE);
    } else if let Some(f) = &app.device_frame {
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            crate::device_frame::FrameCallback(f.clone()),
        ));
    }
    view_input(app, ui, rect, ppp);
    if app.wireframe {
        wireframe(app, ui, rect, ppp);
    }
    if app.overlay {
        overlay(app, ui);
    }
    let mut settings = Settings::default();
    let shown = egui::Window::new("nerf-asset")
        .default_open(true)
        .resizable(false)
        .show(ui.ctx(), |ui| panel(app, ui, &mut settings));
    if let Some(r) = shown {
        // Rounded outwards, with a margin for the window's shadow.
        let r = r.response.rect.expand(32.0);
        app.panel_rect = [
            (r.min.x * ppp).floor().max(0.0) as u32,
            (r.min.y * ppp).floor().max(0.0) as u32,
            (r.max.x * ppp).ceil().max(0.0) as u32,
            (r.max.y * ppp).ceil().max(0.0) as u32,
        ];
    }
    if settings != Settings::default() {
        app.apply(&settings);
    }
    if ui.ctx().egui_wants_keyboard_input() {
        return None;
    }
    ui.input(|i| {
        [
            (egui::Key::R, Key::Reset),
            (egui::Key::S, Key::Screenshot),
            (egui::Key::F, Key::Overlay),
            (egui::Key::Q, Key::Quit),
            (egui::Key::Escape, Key::Quit),
        ]
        .into_iter()
        .find(|(k, _)| i.key_pressed(*k))
        .map(|(_, key)| key)
    })
}

/// Left-drag orbits, right-drag or the wheel zooms, middle- or shift-drag pans.
fn view_input(app: &mut App, ui: &mut egui::Ui, rect: Rect, ppp: f32) {
    let response = ui.interact(rect, egui::Id::unique("3d view"), Sense::click_and_drag());
    let (_, h) = app.view_size();
    let Some(c) = &mut app.controller else { return };
    let d = response.drag_delta() * ppp;
    let shift = ui.input(|i| i.modifiers.shift);
    let mut changed = false;
    if d != egui::Vec2::ZERO {
        if response.dragged_by(egui::PointerButton::Middle)
            || (shift && response.dragged_by(egui::PointerButton::Primary))
        {
            changed |= c.pan(d.x, d.y, h);
        } else if response.dragged_by(egui::PointerButton::Primary) {
            changed |= c.drag(d.x, d.y);
        } else if response.dragged_by(egui::PointerButton::Secondary) {
            changed |= c.zoom(-d.y / POINTS_PER_STEP);
        }
    }
    if response.hovered() {
        let s = ui.input(|i| i.smooth_scroll_delta.y);
        if s != 0.0 {
            changed |= c.zoom(s / POINTS_PER_STEP);
        }
    }
    if changed {
        app.input();
    }
}

/// The coarse mesh's edges projected with the current camera.
fn wireframe(app: &App, ui: &egui::Ui, rect: Rect, ppp: f32) {
    let (Some(c), Some(l)) = (&app.controller, &app.loaded) else {
        return;
    };
    let (w, h) = app.view_size();
    let cam = c.camera(w, h);
    let aspect = w as f32 / h as f32;
    let project = |p: glam::Vec3| -> Option<Pos2> {
        let d = p - cam.eye;
        let z = d.dot(cam.forward);
        if z <= 1e-3 {
            return None;
        }
        let x = d.dot(cam.right) / z / (cam.tan_half_fov * aspect);
        let y = d.dot(cam.up) / z / cam.tan_half_fov;
        Some(Pos2::new(
            rect.min.x + (x + 1.0) * 0.5 * w as f32 / ppp,
            rect.min.y + (1.0 - y) * 0.5 * h as f32 / ppp,
        ))
    };
    let stroke = Stroke::new(1.0, Color32::from_rgba_unmultiplied(80, 255, 120, 140));
    let painter = ui.painter();
    for [a, b] in &l.edges {
        if let (Some(p), Some(q)) = (project(*a), project(*b)) {
            painter.line_segment([p, q], stroke);
        }
    }
}

fn overlay(app: &App, ui: &egui::Ui) {
    let last = app.stats.frames.last();
    let text = match last {
        None => "no frame yet".to_string(),
        Some(f) => format!(
            "{:.1} ms  {}x{}  {} spp  {}\n{}",
            f.render_ms,
            f.width,
            f.height,
            f.spp,
            f.stage,
            app.sched
                .rays_per_s()
                .map_or(String::new(), |r| format!("{:.2} Mrays/s", r / 1e6)),
        ),
    };
    egui::Area::new(egui::Id::unique("overlay"))
        .fixed_pos(Pos2::new(8.0, 8.0))
        .interactable(false)
        .show(ui.ctx(), |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| ui.monospace(text));
        });
}

/// The settings panel: every change lands in `out`, applied after the frame.
fn panel(app: &App, ui: &mut egui::Ui, out: &mut Settings) {
    let Some(l) = &app.loaded else {
        ui.label("loading...");
        return;
    };
    ui.label(
        l.path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
    );
    let mut backend = l.backend.to_string();
    ui.horizontal(|ui| {
        ui.label("backend");
        for b in ["cpu", "wgpu"] {
            if ui.radio_value(&mut backend, b.to_string(), b).changed() {
                out.backend = Some(b.to_string());
            }
        }
    });
    if l.nodes.len() > 1 {
        let mut node = l.node;
        egui::ComboBox::from_label("node")
            .selected_text(node.to_string())
            .show_ui(ui, |ui| {
                for n in &l.nodes {
                    ui.selectable_value(&mut node, *n, n.to_string());
                }
            });
        if node != l.node {
            out.node = Some(node);
        }
    }
    if let Some(c) = &app.controller {
        let mut p = c.orbit();
        let clamped = if c.unclamped() { "" } else { " (clamped)" };
        ui.label(format!("camera{clamped}"));
        let drag = |ui: &mut egui::Ui, v: &mut f32, name: &str, speed: f64| {
            ui.horizontal(|ui| {
                ui.label(name);
                ui.add(egui::DragValue::new(v).speed(speed).max_decimals(3))
                    .changed()
            })
            .inner
        };
        if drag(ui, &mut p.dist, "dist", 0.01) {
            out.dist = Some(p.dist);
        }
        if drag(ui, &mut p.elev, "elev", 0.5) {
            out.elev = Some(p.elev);
        }
        if drag(ui, &mut p.azim, "azim", 0.5) {
            out.azim = Some(p.azim);
        }
        if ui
            .add(egui::Slider::new(&mut p.fov_deg, 5.0..=120.0).text("fov"))
            .changed()
        {
            out.fov = Some(p.fov_deg);
        }
    }
    let mut o = app.options.clone();
    if ui
        .add(egui::Slider::new(&mut o.exposure, -6.0..=6.0).text("exposure"))
        .changed()
    {
        out.exposure = Some(o.exposure);
    }
    if ui
        .add(egui::Slider::new(&mut o.gamma, 0.2..=4.0).text("gamma"))
        .changed()
    {
        out.gamma = Some(o.gamma);
    }
    if ui
        .add(egui::Slider::new(&mut o.color_temperature, 1000.0..=15000.0).text("colour K"))
        .changed()
    {
        out.color_temperature = Some(o.color_temperature);
    }
    ui.horizontal(|ui| {
        ui.label("background");
        if ui.color_edit_button_rgb(&mut o.background).changed() {
            out.background = Some(o.background);
        }
    });
    let mut skips = o.distance_skip && o.occupancy_skip;
    if ui.checkbox(&mut skips, "skips").changed() {
        out.skips = Some(skips);
    }
    let mut spp = o.spp;
    egui::ComboBox::from_label("spp")
        .selected_text(spp.to_string())
        .show_ui(ui, |ui| {
            for s in [1, 4, 9, 16, 25] {
                ui.selectable_value(&mut spp, s, s.to_string());
            }
        });
    if spp != o.spp {
        out.spp = Some(spp);
    }
    if !l.edges.is_empty() {
        let mut w = app.wireframe;
        if ui.checkbox(&mut w, "mesh wireframe").changed() {
            out.wireframe = Some(w);
        }
    }
    if let Some(f) = app.stats.frames.last() {
        ui.small(format!(
            "{}x{} {} ({:.0} ms)",
            f.width,
            f.height,
            stats::stage_name(app.sched.stage()),
            f.render_ms
        ));
    }
    if let Some(m) = &app.message {
        ui.small(m.as_str());
    }
    if let Some(e) = &app.error {
        ui.colored_label(Color32::from_rgb(255, 90, 90), e.as_str());
    }
}
