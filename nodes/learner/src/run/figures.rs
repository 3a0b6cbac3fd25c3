//! Figures shared by reports (plotters, PNG): trials drawn on the world map, written
//! atomically, with text in an embedded DejaVu Sans so they look the same on a machine
//! without fonts.

use std::path::Path;

use plotters::prelude::*;

use crate::{env::Outcome, eval::Trial};

pub(crate) fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_err()
        {
            tracing::warn!("could not register the embedded font; figures will lack text");
        }
    });
}

pub(crate) fn draw_err(e: impl std::fmt::Display) -> String {
    format!("drawing: {e}")
}

/// Renders to a temporary file beside `path`, then renames it over `path`.
pub(crate) fn atomic_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), String> {
    font();
    let name = path
        .file_name()
        .map_or_else(|| "figure.png".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".partial-{}-{name}", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Time as colour along viridis (purple early, teal, yellow late), `t` in [0, 1].
pub(crate) fn time_colour(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 3] = [
        (68.0, 1.0, 84.0),
        (33.0, 145.0, 140.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (i, f) = if t < 0.5 {
        (0, 2.0 * t)
    } else {
        (1, 2.0 * t - 1.0)
    };
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The caption's font size, 15 px at most, smaller where the caption would not fit the
/// figure's width (plotters draws a caption on one line and clips it at the edges).
fn caption_font(caption: &str, width: u32) -> f64 {
    // A sans-serif glyph averages about 0.55 em.
    let fit = f64::from(width.saturating_sub(20)) / (0.55 * caption.chars().count().max(1) as f64);
    fit.clamp(9.0, 15.0)
}

/// The recorded paths of `trials` on the map of `world`, coloured by outcome; where the
/// world has movers, each trial's mover tracks under them, time as colour (viridis: purple
/// at the trial's start, yellow at its end).
///
/// # Errors
/// The world cannot be read, or the PNG cannot be drawn or written.
pub fn trials_on_map(
    path: &Path,
    world: &str,
    caption: &str,
    trials: &[Trial],
) -> Result<(), String> {
    let world = sim_stub::World::load(world).map_err(|e| format!("world {world:?}: {e}"))?;
    let b = &world.spec.bounds;
    let (w, h) = (b.max[0] - b.min[0], b.max[1] - b.min[1]);
    let px = 800.0 / w.max(h);
    let size = ((w * px) as u32 + 80, (h * px) as u32 + 110);
    // Cells within a cell (at least 2 cm) of a surface are drawn solid, so thin walls show.
    let res = (w.max(h) / 300.0).max(0.005);
    let mut cells = vec![];
    let mut y = b.min[1];
    while y < b.max[1] {
        let mut x = b.min[0];
        while x < b.max[0] {
            if world.distance_to_obstacles([x + res / 2.0, y + res / 2.0]) < res.max(0.02) {
                cells.push((x, y));
            }
            x += res;
        }
        y += res;
    }
    let caption = if trials.iter().any(|t| !t.result.movers.is_empty()) {
        format!("{caption}; movers: purple → yellow over time")
    } else {
        caption.to_string()
    };
    let font = caption_font(&caption, size.0);
    atomic_png(path, size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&caption, ("sans-serif", font))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(b.min[0]..b.max[0], b.min[1]..b.max[1])
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(draw_err)?;
        chart
            .draw_series(cells.iter().map(|&(x, y)| {
                Rectangle::new([(x, y), (x + res, y + res)], RGBColor(90, 90, 90).filled())
            }))
            .map_err(draw_err)?;
        for t in trials.iter().filter(|t| !t.result.movers.is_empty()) {
            let steps = t.result.movers.len().max(2) - 1;
            chart
                .draw_series(t.result.movers.iter().enumerate().flat_map(|(k, at)| {
                    let c = time_colour(k as f64 / steps as f64);
                    at.iter()
                        .map(move |p| Circle::new((p[0], p[1]), 2, c.mix(0.6).filled()))
                }))
                .map_err(draw_err)?;
        }
        for t in trials.iter().filter(|t| !t.result.path.is_empty()) {
            let c = match t.result.outcome {
                Some(Outcome::Goal) => RGBColor(30, 150, 60),
                Some(Outcome::Collision) => RGBColor(210, 40, 40),
                _ => RGBColor(240, 150, 20),
            };
            let pts: Vec<(f64, f64)> = t.result.path.iter().map(|p| (p[0], p[1])).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(draw_err)?;
            if let Some(&(x, y)) = pts.first() {
                chart
                    .draw_series(std::iter::once(Circle::new((x, y), 5, c.filled())))
                    .map_err(draw_err)?;
            }
            if let Some(g) = t.result.goal {
                chart
                    .draw_series(std::iter::once(Cross::new(
                        (g[0], g[1]),
                        7,
                        c.stroke_width(3),
                    )))
                    .map_err(draw_err)?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::caption_font;

    #[test]
    fn a_long_caption_is_set_smaller_to_fit_and_a_short_one_is_not() {
        assert_eq!(caption_font("Fig. 3", 880), 15.0);
        let long = "x".repeat(130);
        let font = caption_font(&long, 880);
        assert!(font < 15.0 && 0.55 * font * 130.0 <= 860.0 + 1e-9, "{font}");
        assert_eq!(caption_font(&"x".repeat(1000), 880), 9.0);
    }
}
