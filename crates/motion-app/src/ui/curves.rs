//! Under the timeline, on its time axis: B''s curves beside B's own (each foot's height
//! with its contacts, the body's speed, the worst joint's turning speed), and a strip
//! of marks where a measure of the last solve is off. A click on a mark goes to its
//! worst frame; the viewport rings the joint it names (`overlays::result_marks_ui`).

use super::overlays::mark_color;
use crate::state::{AppState, Command};
use eframe::egui::{self, Color32, Rect, Sense, Stroke, Ui};
use motion_engine::curves::{Curves, Mark, MarkKind, Series};

/// The timeline's time axis: seconds to x over the scrubber's track.
#[derive(Clone, Copy)]
pub(super) struct TimeAxis {
    pub left: f32,
    pub width: f32,
    pub duration_secs: f64,
}

impl TimeAxis {
    fn x(&self, secs: f64) -> f32 {
        if self.duration_secs <= 0.0 {
            self.left
        } else {
            self.left + (secs / self.duration_secs) as f32 * self.width
        }
    }
}

const LANE: f32 = 7.0;
/// A row's scale reaches this much over its largest value (room for its label).
const HEADROOM: f64 = 1.8;
const FOOT_ROW: f32 = 20.0;
const SPEED_ROW: f32 = 30.0;
const EXAMPLE: Color32 = Color32::from_gray(130);
const FOOT_COLORS: [Color32; 6] = [
    Color32::from_rgb(90, 200, 120),
    Color32::from_rgb(90, 170, 255),
    Color32::from_rgb(250, 160, 60),
    Color32::from_rgb(200, 120, 255),
    Color32::from_rgb(80, 210, 210),
    Color32::from_rgb(240, 110, 150),
];

/// Draws the curves of the last solve, if any, under the scrubber; `head_secs` is the
/// playhead.
pub(super) fn curves_ui(
    ui: &mut Ui,
    state: &AppState,
    axis: TimeAxis,
    head_secs: f64,
    out: &mut Vec<Command>,
) {
    let Some(curves) = state.solve().last_solve().map(|s| s.curves.clone()) else {
        return;
    };
    if curves.frames == 0 {
        return;
    }
    let stale = state.solve().is_stale() || state.is_solving();
    ui.spacing_mut().item_spacing.y = 1.0;
    marks_strip(ui, &curves, axis, head_secs, stale, out);
    for (i, foot) in curves.feet.iter().enumerate() {
        let color = FOOT_COLORS[i % FOOT_COLORS.len()];
        let rect = row(
            ui,
            FOOT_ROW,
            &format!("{}: height and contact", foot.marker),
        );
        let painter = ui.painter_at(rect);
        let plot = Rect::from_min_max(rect.min, egui::pos2(rect.max.x, rect.max.y - 5.0));
        for m in curves
            .marks
            .iter()
            .filter(|m| m.kind == MarkKind::Sliding && m.joint == foot.joint)
        {
            let span = Rect::from_x_y_ranges(
                axis.x(m.first as f64 / curves.fps)..=axis.x((m.last + 1) as f64 / curves.fps),
                rect.y_range(),
            );
            painter.rect_filled(span, 0.0, mark_color(m.kind).gamma_multiply(0.25));
        }
        let top = foot
            .height_h
            .result
            .iter()
            .chain(&foot.height_h.example)
            .fold(0.05_f64, |a, &b| a.max(b));
        series(
            &painter,
            plot,
            axis,
            curves.fps,
            &foot.height_h,
            0.0,
            top,
            color,
        );
        contacts(
            &painter,
            rect,
            axis,
            curves.fps,
            &foot.example_contact,
            2.0,
            EXAMPLE,
        );
        contacts(&painter, rect, axis, curves.fps, &foot.contact, 0.0, color);
        label(&painter, rect, &foot.marker);
        playhead(&painter, rect, axis, head_secs);
    }
    let rows = SpeedRows {
        axis,
        fps: curves.fps,
        head_secs,
    };
    let speed = &curves.body_speed_h_per_sec;
    let top = max_of(speed).max(0.1);
    rows.show(
        ui,
        speed,
        top,
        Color32::from_rgb(90, 170, 255),
        "Body speed over the ground (h/s): B' coloured, B grey",
        &format!("body speed (to {top:.2} h/s)"),
    );
    if let Some((_, name)) = &curves.worst_joint {
        let turn = &curves.worst_joint_deg_per_sec;
        let top = max_of(turn).max(1.0);
        rows.show(
            ui,
            turn,
            top,
            mark_color(MarkKind::FastTurn),
            &format!("'{name}' turning speed (°/s), the joint furthest over B's own: B' coloured, B grey"),
            &format!("'{name}' turn (to {top:.0}°/s)"),
        );
    }
}

/// Rows of one speed each, on the time axis.
struct SpeedRows {
    axis: TimeAxis,
    fps: f64,
    head_secs: f64,
}

impl SpeedRows {
    /// B''s `s` in `color` beside B's in grey, from 0 to `top` (with headroom for the
    /// row's `label`); `hover` is its tooltip.
    fn show(&self, ui: &mut Ui, s: &Series, top: f64, color: Color32, hover: &str, text: &str) {
        let rect = row(ui, SPEED_ROW, hover);
        let painter = ui.painter_at(rect);
        series(
            &painter,
            rect,
            self.axis,
            self.fps,
            s,
            0.0,
            HEADROOM * top,
            color,
        );
        label(&painter, rect, text);
        playhead(&painter, rect, self.axis, self.head_secs);
    }
}

fn max_of(s: &Series) -> f64 {
    s.result
        .iter()
        .chain(&s.example)
        .fold(0.0_f64, |a, &b| a.max(b))
}

/// A row the width of the panel, `height` tall, with `hover` as its tooltip.
fn row(ui: &mut Ui, height: f32, hover: &str) -> Rect {
    let (rect, response) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), height), Sense::hover());
    response.on_hover_text(hover);
    ui.painter_at(rect)
        .rect_filled(rect, 0.0, ui.visuals().extreme_bg_color);
    rect
}

fn label(painter: &egui::Painter, rect: Rect, text: &str) {
    painter.text(
        rect.left_top() + egui::vec2(2.0, 1.0),
        egui::Align2::LEFT_TOP,
        text,
        egui::FontId::proportional(10.0),
        Color32::from_gray(200),
    );
}

fn playhead(painter: &egui::Painter, rect: Rect, axis: TimeAxis, secs: f64) {
    let x = axis.x(secs);
    painter.line_segment(
        [egui::pos2(x, rect.top()), egui::pos2(x, rect.bottom())],
        Stroke::new(1.5, Color32::from_rgb(90, 170, 255)),
    );
}

/// B's example in grey, then B' in `color`, from `lo` to `hi` over the rect's height.
#[allow(clippy::too_many_arguments)]
fn series(
    painter: &egui::Painter,
    rect: Rect,
    axis: TimeAxis,
    fps: f64,
    s: &Series,
    lo: f64,
    hi: f64,
    color: Color32,
) {
    let y = |v: f64| {
        let u = ((v - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0) as f32;
        rect.bottom() - 1.0 - u * (rect.height() - 2.0)
    };
    let right = axis.x(axis.duration_secs);
    for (values, stroke) in [
        (&s.example, Stroke::new(1.0, EXAMPLE)),
        (&s.result, Stroke::new(1.5, color)),
    ] {
        let points: Vec<egui::Pos2> = values
            .iter()
            .enumerate()
            .map(|(t, &v)| egui::pos2(axis.x(t as f64 / fps), y(v)))
            .take_while(|p| p.x <= right + 0.5)
            .collect();
        if points.len() >= 2 {
            painter.add(egui::Shape::line(points, stroke));
        }
    }
}

/// Bars under the row where `contact` holds, `lift` px above its bottom strip.
fn contacts(
    painter: &egui::Painter,
    rect: Rect,
    axis: TimeAxis,
    fps: f64,
    contact: &[bool],
    lift: f32,
    color: Color32,
) {
    let bottom = rect.bottom() - lift;
    let mut t = 0;
    while t < contact.len() {
        if !contact[t] {
            t += 1;
            continue;
        }
        let start = t;
        while t < contact.len() && contact[t] {
            t += 1;
        }
        let (x0, x1) = (axis.x(start as f64 / fps), axis.x(t as f64 / fps));
        if x0 >= axis.x(axis.duration_secs) {
            break;
        }
        painter.rect_filled(
            Rect::from_x_y_ranges(x0..=x1.min(axis.left + axis.width), bottom - 3.0..=bottom),
            0.0,
            color,
        );
    }
}

/// One lane per kind of mark, each a widget: hovering lists the marks under the
/// pointer (the most severe first), a click goes to the worst frame of the most
/// severe. Marks of many joints overlap, so a lane picks among them by severity rather
/// than by which was drawn last. Dimmed while B' is being re-solved or is stale.
fn marks_strip(
    ui: &mut Ui,
    curves: &Curves,
    axis: TimeAxis,
    head_secs: f64,
    stale: bool,
    out: &mut Vec<Command>,
) {
    let kinds = [MarkKind::Sliding, MarkKind::FastTurn, MarkKind::BeyondRange];
    let width = ui.available_width();
    for (lane, kind) in kinds.into_iter().enumerate() {
        let marks: Vec<&Mark> = curves.marks.iter().filter(|m| m.kind == kind).collect();
        let (rect, response) = ui.allocate_exact_size(egui::vec2(width, LANE), Sense::click());
        let name = format!("Marks: {} ({})", plural(kind), marks.len());
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Button, true, &name));
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, ui.visuals().extreme_bg_color);
        let mut color = mark_color(kind);
        if stale {
            color = color.gamma_multiply(0.4);
        }
        for m in &marks {
            let x0 = axis.x(m.first as f64 / curves.fps);
            let x1 = axis.x((m.last + 1) as f64 / curves.fps).max(x0 + 3.0);
            painter.rect_filled(
                Rect::from_x_y_ranges(x0..=x1, rect.top() + 1.0..=rect.bottom() - 1.0),
                1.0,
                color,
            );
        }
        if lane == kinds.len() - 1 {
            playhead(&painter, rect, axis, head_secs);
        }
        // The marks under the pointer, the most severe first.
        let under = |x: f32| {
            let secs = f64::from((x - axis.left) / axis.width.max(1.0)) * axis.duration_secs;
            let frame = (secs * curves.fps).floor().max(0.0) as usize;
            let mut at: Vec<&Mark> = marks.iter().copied().filter(|m| m.covers(frame)).collect();
            at.sort_by(|a, b| b.severity().total_cmp(&a.severity()));
            at
        };
        if response.clicked() {
            if let Some(m) = response
                .interact_pointer_pos()
                .and_then(|p| under(p.x).first().copied())
            {
                out.push(Command::Seek(m.worst_frame as f64 / curves.fps));
            }
        }
        let text = match response.hover_pos().map(|p| under(p.x)) {
            Some(at) if !at.is_empty() => {
                let mut lines: Vec<String> =
                    at.iter().take(5).map(|m| m.describe(curves.fps)).collect();
                if at.len() > 5 {
                    lines.push(format!("and {} more", at.len() - 5));
                }
                lines.push(format!(
                    "Click to go to frame {}, where the first is worst.",
                    at[0].worst_frame
                ));
                lines.join("\n")
            }
            _ if marks.is_empty() => format!("No {} in B'.", plural(kind)),
            _ => format!(
                "{} in B' ({}): hover a mark for what and how much, click it to go there.",
                capital(plural(kind)),
                marks.len()
            ),
        };
        response.on_hover_text(text);
    }
}

fn plural(kind: MarkKind) -> &'static str {
    match kind {
        MarkKind::Sliding => "sliding feet",
        MarkKind::FastTurn => "joints turning too fast",
        MarkKind::BeyondRange => "joints beyond B's range",
    }
}

fn capital(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}
