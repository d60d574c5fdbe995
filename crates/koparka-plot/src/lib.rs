//! Figures as PNG (plotters into an RGB buffer, text in the bundled Ubuntu font egui ships): curves of recorded runs against time, their impacts marked, and `koparka plot`'s choice of them.

#![warn(missing_docs)]

pub mod figures;
pub mod series;

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::series::Quantity;
use koparka_model::Model;
use koparka_record::Recording;
use koparka_sim::StateRecord;

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The size asked for, width × height in pixels, is outside 200 to 8192 a side.
    #[error("a figure is 200 to 8192 pixels a side, not {0}×{1}")]
    Size(u32, u32),
    /// plotters failed to draw; its message.
    #[error("drawing the figure failed: {0}")]
    Draw(String),
    /// No finite point in the span shown, or the joint asked for is not the machine's: which.
    #[error("nothing to plot: {0}")]
    Empty(String),
}

/// One curve, with the impacts of its run (seconds, on the curve's time axis).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Its entry in the legend.
    pub label: String,
    /// `[t, value]` in drawing order: time, s, and the value in the y axis's unit; a value that
    /// is not finite is skipped.
    pub points: Vec<[f64; 2]>,
    /// Its run's impacts, s on the curve's time axis: each drawn as a dashed line.
    pub impacts_s: Vec<f64>,
}

/// A figure to draw: curves against time, a caption and the axes' labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The caption above the plot.
    pub title: String,
    /// The time axis's label, with its unit.
    pub x_label: String,
    /// The value axis's label, with its unit.
    pub y_label: String,
    /// The curves, each in the next of [`colour`]'s eight colours, dashed for the second eight.
    pub series: Vec<Series>,
    /// The time span shown; all the data when `None`.
    pub x_range: Option<(f64, f64)>,
}

/// A drawn figure and where its plotting area and data ranges lie, so that a value's pixel can be found.
pub struct Drawn {
    /// The figure's pixels.
    pub image: image::RgbImage,
    /// The plotting area in pixels: left, top, right, bottom.
    pub area: [i32; 4],
    /// The time span at the plotting area's left and right edges, s.
    pub x: (f64, f64),
    /// The value span at its bottom and top edges: the points' own, padded.
    pub y: (f64, f64),
}

impl Drawn {
    /// The pixel a data point lands on.
    pub fn to_px(&self, t: f64, v: f64) -> (i32, i32) {
        let [l, top, r, b] = self.area;
        let fx = (t - self.x.0) / (self.x.1 - self.x.0);
        let fy = (v - self.y.0) / (self.y.1 - self.y.0);
        (l + ((r - l) as f64 * fx).floor() as i32, b - ((b - top) as f64 * fy).floor() as i32)
    }
}

/// The colour of the `i`-th curve: a palette that stays apart in print and for colour-blind eyes.
pub fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(86, 180, 233),
        RGBColor(230, 159, 0),
        RGBColor(0, 0, 0),
        RGBColor(240, 228, 66),
    ];
    C[i % C.len()]
}

/// Makes the bundled font the figures' `sans-serif` (once).
pub fn register_font() {
    static ONCE: Once = Once::new();
    // The font is compiled in: no lookup of system fonts, which a bare machine may not have.
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

/// Draws `fig` into a `width × height` picture.
pub fn draw(fig: &Figure, width: u32, height: u32) -> Result<Drawn, PlotError> {
    if !(200..=8192).contains(&width) || !(200..=8192).contains(&height) {
        return Err(PlotError::Size(width, height));
    }
    register_font();
    let all = || fig.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1) =
        fig.x_range.unwrap_or_else(|| all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[0]), b.max(p[0]))));
    if !(x0.is_finite() && x1.is_finite()) {
        return Err(PlotError::Empty(format!("`{}` has no points", fig.title)));
    }
    if x1 <= x0 {
        (x0, x1) = (x0 - 0.5, x0 + 0.5);
    }
    let inside = || all().filter(|p| p[0] >= x0 && p[0] <= x1 && p[1].is_finite());
    let (lo, hi) = inside().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(PlotError::Empty(format!("`{}` has no points between {x0} s and {x1} s", fig.title)));
    }
    let pad = if hi > lo { 0.08 * (hi - lo) } else { lo.abs().max(1.0) * 0.1 };
    let (y0, y1) = (lo - pad, hi + pad);
    let scale = (height as f64 / 750.0).clamp(0.5, 4.0);
    let px = |v: f64| (v * scale).round() as i32;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    let area;
    {
        let err = |e: &dyn std::fmt::Display| PlotError::Draw(e.to_string());
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&fig.title, ("sans-serif", px(26.0)))
            .margin(px(18.0))
            .x_label_area_size(px(60.0))
            .y_label_area_size(px(95.0))
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(&fig.x_label)
            .y_desc(&fig.y_label)
            .label_style(("sans-serif", px(16.0)))
            .axis_desc_style(("sans-serif", px(18.0)))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(|e| err(&e))?;
        let stroke = px(2.0).max(1) as u32;
        for (i, s) in fig.series.iter().enumerate() {
            let c = colour(i);
            for &t in s.impacts_s.iter().filter(|t| **t >= x0 && **t <= x1) {
                let style = ShapeStyle { color: c.mix(0.55), filled: false, stroke_width: 1 };
                chart.draw_series(DashedLineSeries::new([(t, y0), (t, y1)], px(6.0), px(5.0), style)).map_err(|e| err(&e))?;
            }
            // The points in the window and one either side, so the curve runs to its edges.
            let inside = |p: &[f64; 2]| p[0] >= x0 && p[0] <= x1;
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .enumerate()
                .filter(|(i, p)| inside(p) || s.points.get(i + 1).is_some_and(inside) || (*i > 0 && inside(&s.points[i - 1])))
                .filter(|(_, p)| p[1].is_finite())
                .map(|(_, p)| (p[0], p[1]))
                .collect();
            let style = ShapeStyle { color: c.to_rgba(), filled: false, stroke_width: stroke };
            // Past the palette's eight colours, curves are dashed: a second run's terms stay apart.
            let dashed = (i / 8) % 2 == 1;
            let drawn = if dashed {
                chart.draw_series(DashedLineSeries::new(pts, px(9.0), px(5.0), style)).map_err(|e| err(&e))?
            } else {
                chart.draw_series(LineSeries::new(pts, style)).map_err(|e| err(&e))?
            };
            let (a, b) = if dashed { ((0, 8), (13, 22)) } else { ((0, 11), (11, 22)) };
            drawn.label(s.label.clone()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(a.0, 0), (a.1, 0)], style)
                    + PathElement::new(vec![(b.0, 0), (b.1, 0)], style)
            });
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", px(16.0)))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(&e))?;
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        area = [xr.start, yr.start, xr.end - 1, yr.end - 1];
        root.present().map_err(|e| err(&e))?;
    }
    let image = image::RgbImage::from_raw(width, height, buf).ok_or_else(|| PlotError::Draw("short buffer".into()))?;
    Ok(Drawn { image, area, x: (x0, x1), y: (y0, y1) })
}

/// Writes a figure as PNG, whole or not at all.
pub fn save(drawn: &Drawn, path: &Path, inputs: &[&Path]) -> Result<(), koparka_record::output::OutputError> {
    koparka_record::output::save_png(&drawn.image, path, inputs)
}

/// A run to plot: its model, states, impacts and how it differs from the scene.
#[derive(Clone)]
pub struct PlotRun {
    /// The model the run was made from.
    pub model: Model,
    /// Its recorded states, in order.
    pub states: Vec<StateRecord>,
    /// Its impacts' times, s, in order.
    pub impacts_s: Vec<f64>,
    /// The `--set` overrides it was made with, as given: the legend names those that change the
    /// physics.
    pub overrides: Vec<String>,
}

impl PlotRun {
    /// The run a recording holds, its model made again from the attached scene
    /// ([`Recording::model`]).
    pub fn from_recording(rec: &Recording) -> Result<Self, koparka_record::RecordError> {
        Ok(Self {
            model: rec.model()?,
            states: rec.states.clone(),
            impacts_s: rec.impacts().iter().map(|e| e.t_s).collect(),
            overrides: rec.overrides(),
        })
    }

    /// The scene's title up to its first colon ("Krajewski 2012, case a"), or its name.
    pub fn short_title(&self) -> String {
        let t = self.model.title.split(':').next().unwrap_or("").trim();
        if t.is_empty() { self.model.name.clone() } else { t.to_string() }
    }

    /// `k = 0.8`, and the other overrides that change the physics, for a legend; with the scene's
    /// short title first when `with_title`.
    pub fn legend(&self, with_title: bool) -> String {
        let mut parts = Vec::new();
        if with_title {
            parts.push(self.short_title());
        }
        parts.push(format!("k = {}", self.model.contact.restitution));
        // The restitution is already there; how often it was recorded changes no curve.
        let shown = |o: &&String| !matches!(koparka_scene::override_key(o), k if k == "contact.restitution" || k.starts_with("recording."));
        parts.extend(self.overrides.iter().filter(shown).map(|o| koparka_scene::override_label(o)));
        parts.join(", ")
    }
}

/// What `koparka plot` draws.
pub struct Choice {
    /// What to plot.
    pub quantity: Quantity,
    /// A link's name, or `None` for all.
    pub joint: Option<String>,
    /// Time from each run's first impact.
    pub from_impact: bool,
    /// Show this many seconds from (a twentieth before) the first impact.
    pub window_s: Option<f64>,
    /// The figure's caption; `None` for one made of the scenes' titles and the quantity.
    pub title: Option<String>,
}

/// The figure of `runs` as `choice` asks: one curve per run (and per joint when all are asked for).
pub fn figure(runs: &[PlotRun], choice: &Choice) -> Result<Figure, PlotError> {
    let names_differ = runs.windows(2).any(|w| w[0].model.name != w[1].model.name);
    let mut series = Vec::new();
    for r in runs {
        let shift = if choice.from_impact { r.impacts_s.first().copied().unwrap_or(0.0) } else { 0.0 };
        let curves = series::curves(&r.model, &r.states, choice.quantity, 4000);
        let mut found = false;
        for c in curves {
            // A pressure's curves are `<link> cap` and `<link> rod`: a joint asks for both.
            if let Some(j) = &choice.joint
                && choice.quantity != Quantity::Energy
                && &c.name != j
                && !c.name.strip_prefix(j.as_str()).is_some_and(|side| side.starts_with(' '))
            {
                continue;
            }
            found = true;
            let several = choice.joint.is_none() || choice.quantity == Quantity::Energy;
            let label = if several { format!("{} · {}", r.legend(names_differ), c.name) } else { r.legend(names_differ) };
            series.push(Series {
                label,
                points: c.points.iter().map(|&[t, v]| [t - shift, v]).collect(),
                impacts_s: r.impacts_s.iter().map(|t| t - shift).collect(),
            });
        }
        if !found && let Some(j) = &choice.joint {
            let names: Vec<&str> = r.model.machine.links.iter().map(|l| l.name.as_str()).collect();
            return Err(PlotError::Empty(format!("{} has no joint `{j}` (it has {})", r.model.name, names.join(", "))));
        }
    }
    let x_range = match choice.window_s {
        Some(w) => {
            let start = if choice.from_impact {
                0.0
            } else {
                runs.iter().filter_map(|r| r.impacts_s.first()).fold(f64::INFINITY, |a, &b| a.min(b))
            };
            let start = if start.is_finite() { start } else { 0.0 };
            Some((start - w / 20.0, start + w))
        }
        None => None,
    };
    let what = match (&choice.joint, choice.quantity) {
        (_, Quantity::Energy) => String::new(),
        (Some(j), _) => format!(", {j}"),
        (None, _) => String::new(),
    };
    let title = choice.title.clone().unwrap_or_else(|| {
        let scenes: Vec<String> = runs.iter().map(PlotRun::short_title).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
        format!("{} — {}{what}", scenes.join(" · "), choice.quantity.label())
    });
    let x_label = if choice.from_impact { "time from the first impact t − t_impact [s]" } else { "time t [s]" };
    Ok(Figure { title, x_label: x_label.into(), y_label: choice.quantity.label().into(), series, x_range })
}
