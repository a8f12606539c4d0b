//! The eigenmotion panel: the leading eigenmotion curves of A, A' and B (and B aligned
//! to A in aligned mode), explained-variance bars and L. Hovering shows the frame;
//! clicking a curve moves the timeline there.

use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
use egui_plot::{Bar, BarChart, HoverPosition, Legend, Line, Plot, PlotPoints, VLine};

const BARS: usize = 8;

pub fn eigenmotion_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let Some(view) = state.solve().eigen() else {
        ui.weak("Load A, A' and B to see their eigenmotions.");
        return;
    };
    ui.label(format!(
        "The transfer uses L = {} eigenmotions of A'.",
        view.components
    ));
    let fps = state.fps();
    let now_frame = state.playback().time_secs() * fps;
    egui::ScrollArea::vertical().show(ui, |ui| {
        for s in &view.series {
            ui.strong(&s.name);
            let response = Plot::new(("eigen", s.name.as_str()))
                .height(110.0)
                .legend(Legend::default())
                .allow_scroll(false)
                .x_axis_label("frame")
                .label_formatter(|h| {
                    Some(match h {
                        HoverPosition::NearDataPoint {
                            plot_name,
                            position,
                            ..
                        } => {
                            format!(
                                "{plot_name}\nframe {:.0}\nvalue {:.3}",
                                position.x, position.y
                            )
                        }
                        HoverPosition::Elsewhere { position } => format!("frame {:.0}", position.x),
                    })
                })
                .show(ui, |plot| {
                    for (k, curve) in s.curves.iter().enumerate() {
                        // Frames of the curve's own rate shown on the common timeline.
                        let scale = fps / s.fps;
                        let pts: PlotPoints = curve
                            .iter()
                            .enumerate()
                            .map(|(t, v)| [t as f64 * scale, *v])
                            .collect();
                        plot.line(Line::new(format!("n{}", k + 1), pts));
                    }
                    plot.vline(VLine::new("now", now_frame));
                    (plot.response().clicked(), plot.pointer_coordinate())
                });
            if let (true, Some(p)) = response.inner {
                out.push(Command::Seek(p.x.max(0.0).round() / fps));
            }
            let bars: Vec<Bar> = s
                .explained
                .iter()
                .take(BARS)
                .enumerate()
                .map(|(k, e)| Bar::new((k + 1) as f64, 100.0 * e).width(0.7))
                .collect();
            Plot::new(("variance", s.name.as_str()))
                .height(60.0)
                .allow_scroll(false)
                .allow_drag(false)
                .allow_zoom(false)
                .show_axes([true, false])
                .show(ui, |plot| {
                    plot.bar_chart(BarChart::new("explained %", bars));
                    plot.vline(VLine::new("L", view.components as f64 + 0.5));
                });
            let shown: f64 = s.explained.iter().take(view.components).sum();
            ui.small(format!(
                "first {} components explain {:.1} % of {}'s marker variance",
                view.components,
                100.0 * shown,
                s.name
            ));
            ui.separator();
        }
    });
}
