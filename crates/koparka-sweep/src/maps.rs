//! A sweep's pictures and index: heatmaps over two numeric axes (peak force per cylinder, the impulse) with a colour bar in units, line plots over one, a pose map with the linkage at a reachable pose, and `index.md` with the extremes and the command that remakes the worst run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::prelude::*;

use super::file::Plan;
use super::results::{Row, columns};
use koparka_model::Model;
use koparka_scene::{self as scene, Source};

/// A picture drawn, with what it shows.
pub struct Map {
    pub path: PathBuf,
    pub caption: String,
}

/// A quantity mapped: its column, its name in words, its unit and the factor into it.
struct Quantity {
    column: usize,
    words: String,
    unit: &'static str,
    scale: f64,
}

fn quantities(plan: &Plan) -> Vec<Quantity> {
    let cols = columns(plan);
    let at = |name: &str| cols.iter().position(|c| c == name);
    let mut q: Vec<Quantity> = plan
        .links
        .iter()
        .filter_map(|l| {
            Some(Quantity { column: at(&format!("{l}_force_max_n"))?, words: format!("peak force, {l} cylinder"), unit: "kN", scale: 1e-3 })
        })
        .collect();
    // An oil column's peak pressures and relief loss (docs/model.md §9), where the results have them.
    for l in &plan.links {
        for (name, words, unit, scale) in [
            ("p_cap_max_pa", "peak cap-side pressure", "MPa", 1e-6),
            ("p_rod_max_pa", "peak rod-side pressure", "MPa", 1e-6),
            ("relief_loss_j", "energy let go by the reliefs", "J", 1.0),
            ("stiffness_start_n_per_m", "oil column's stiffness K_h at the start", "MN/m", 1e-6),
        ] {
            if let Some(column) = at(&format!("{l}_{name}")) {
                q.push(Quantity { column, words: format!("{words}, {l} cylinder"), unit, scale });
            }
        }
    }
    if let Some(c) = at("impulse_n_s") {
        q.push(Quantity { column: c, words: "impulse of the first impact".into(), unit: "N·s", scale: 1.0 });
    }
    q
}

/// A row's number in `column`, when the run struck (and so has one).
fn value(plan: &Plan, row: &Row, column: usize) -> Option<f64> {
    if row.cells.get(1 + plan.axes.len()).is_none_or(|c| c != "true") {
        return None;
    }
    row.cells.get(column)?.parse::<f64>().ok().filter(|x| x.is_finite())
}

const SIZE: (u32, u32) = (1100, 820);

/// Draws the sweep's maps into `out`.
pub fn draw(plan: &Plan, rows: &[Row], out: &Path, inputs: &[&Path]) -> Result<Vec<Map>> {
    let numeric: Vec<usize> = (0..plan.axes.len()).filter(|&i| plan.axes[i].numeric()).collect();
    let mut maps = Vec::new();
    if plan.axes.len() == 2 && numeric.len() == 2 {
        let linkage = linkage_at(plan, rows);
        for q in quantities(plan) {
            let name = format!("map_{}.png", columns(plan)[q.column]);
            let path = out.join(&name);
            heatmap(plan, rows, &q, linkage.as_ref().filter(|_| is_edge_plane(plan)), &path, inputs)?;
            maps.push(Map { path, caption: format!("{} [{}] over {} and {}", q.words, q.unit, plan.axes[0].key, plan.axes[1].key) });
        }
    } else if numeric.len() == 1 {
        let along = numeric[0];
        let combos: usize = plan.axes.iter().enumerate().filter(|(i, _)| *i != along).map(|(_, a)| a.values.len()).product();
        if combos <= 16 {
            for q in quantities(plan) {
                let name = format!("plot_{}.png", columns(plan)[q.column]);
                let path = out.join(&name);
                if line_plot(plan, rows, &q, along, &path, inputs)? {
                    maps.push(Map { path, caption: format!("{} [{}] against {}", q.words, q.unit, plan.axes[along].key) });
                }
            }
        }
    }
    if let Some(l) = linkage_at(plan, rows) {
        let path = out.join("pose_map.png");
        pose_map(plan, rows, &l, &path, inputs)?;
        maps.push(Map { path, caption: format!("the linkage at run {}'s impact pose, and where each run's edge is", l.run) });
    }
    Ok(maps)
}

/// Whether the two axes are the impact pose's edge coordinates: then a map is a picture of the workspace.
fn is_edge_plane(plan: &Plan) -> bool {
    plan.axes.len() == 2 && plan.axes[0].key == "pose.impact.edge_m[0]" && plan.axes[1].key == "pose.impact.edge_m[1]"
}

/// The machine drawn for orientation: its pins and edge at one run's impact pose (x, y in m).
struct Linkage {
    run: usize,
    points: Vec<(f64, f64)>,
    edges: Vec<(f64, f64, Option<bool>)>,
}

/// The linkage at the worst run's pose (or the first that was set up), rebuilt from its scene and overrides.
fn linkage_at(plan: &Plan, rows: &[Row]) -> Option<Linkage> {
    let ok = |r: &&Row| r.cells.last().is_some_and(|e| e.is_empty());
    let run = worst(plan, rows).or_else(|| rows.iter().find(ok).map(|r| r.run))?;
    let model = model_of(plan, run)?;
    let a: Vec<f64> = match &model.impact_pose {
        Some(p) => p.a_rad.clone(),
        None => model.drive.iter().map(|d| d.a0_rad).collect(),
    };
    let poses = model.machine.tree.poses(&a).ok()?;
    let mut points: Vec<(f64, f64)> = poses.iter().map(|p| (p.translation.x, p.translation.y)).collect();
    let edge = model.machine.edge_pose(&poses).translation;
    points.push((edge.x, edge.y));
    // Where each run put the edge: the edge-plane axes' values, struck or not, or not set up.
    let edges = if is_edge_plane(plan) {
        rows.iter()
            .filter_map(|r| {
                let x = r.cells.get(1)?.parse().ok()?;
                let y = r.cells.get(2)?.parse().ok()?;
                let failed = r.cells.last().is_some_and(|e| !e.is_empty());
                Some((x, y, if failed { None } else { Some(r.cells.get(3).is_some_and(|c| c == "true")) }))
            })
            .collect()
    } else {
        Vec::new()
    };
    Some(Linkage { run, points, edges })
}

fn model_of(plan: &Plan, run: usize) -> Option<Model> {
    let p = plan.point(run);
    let s = &plan.scenes[plan.scene_of(&p)];
    scene::from_source(&Source::file(&s.text, &s.path), &plan.overrides(&p)).ok()
}

/// The run with the largest peak cylinder force of any cylinder.
pub fn worst(plan: &Plan, rows: &[Row]) -> Option<usize> {
    let force_cols: Vec<usize> = quantities(plan).iter().filter(|q| q.unit == "kN").map(|q| q.column).collect();
    rows.iter()
        .filter_map(|r| force_cols.iter().filter_map(|&c| value(plan, r, c)).reduce(f64::max).map(|f| (r.run, f)))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(run, _)| run)
}

/// Dark blue through green to yellow, for `t` in [0, 1] (viridis's look, from five of its colours).
fn sequential(t: f64) -> RGBColor {
    const C: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * (C.len() - 1) as f64;
    let i = (t.floor() as usize).min(C.len() - 2);
    let f = t - i as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(mix(C[i].0, C[i + 1].0), mix(C[i].1, C[i + 1].1), mix(C[i].2, C[i + 1].2))
}

/// Cell edges round sorted centres: halfway between neighbours, half a step beyond the ends.
fn edges(centres: &[f64]) -> Vec<f64> {
    let n = centres.len();
    if n == 1 {
        return vec![centres[0] - 0.5, centres[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(centres[0] - (centres[1] - centres[0]) / 2.0);
    e.extend(centres.windows(2).map(|w| (w[0] + w[1]) / 2.0));
    e.push(centres[n - 1] + (centres[n - 1] - centres[n - 2]) / 2.0);
    e
}

fn draw_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("drawing a sweep's map failed: {e}")
}

fn heatmap(plan: &Plan, rows: &[Row], q: &Quantity, linkage: Option<&Linkage>, path: &Path, inputs: &[&Path]) -> Result<()> {
    koparka_plot::register_font();
    let (ax, ay) = (&plan.axes[0], &plan.axes[1]);
    let xs: Vec<f64> = ax.values.iter().filter_map(|v| v.number).collect();
    let ys: Vec<f64> = ay.values.iter().filter_map(|v| v.number).collect();
    // Values in the order given; cells drawn between sorted neighbours.
    let sorted = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s
    };
    let (sx, sy) = (sorted(&xs), sorted(&ys));
    let (ex, ey) = (edges(&sx), edges(&sy));
    let cell = |e: &[f64], s: &[f64], v: f64| s.iter().position(|x| *x == v).map(|i| (e[i], e[i + 1]));
    let values: Vec<(usize, f64)> = rows.iter().filter_map(|r| Some((r.run, value(plan, r, q.column)? * q.scale))).collect();
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, v)| (a.min(*v), b.max(*v)));
    let (lo, hi) = if lo.is_finite() { if hi > lo { (lo, hi) } else { (lo - 0.5, hi + 0.5) } } else { (0.0, 1.0) };
    let (w, h) = SIZE;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(w - 170);
        let title = format!("{} — {}", q.words, plan.title);
        let mut chart = ChartBuilder::on(&left)
            .caption(&title, ("sans-serif", 24))
            .margin(18)
            .x_label_area_size(75)
            .y_label_area_size(90)
            .build_cartesian_2d(ex[0]..ex[ex.len() - 1], ey[0]..ey[ey.len() - 1])
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&ax.key)
            .y_desc(&ay.key)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(draw_err)?;
        let mut cells = Vec::new();
        for (run, v) in &values {
            let p = plan.point(*run);
            let (Some(x), Some(y)) = (ax.values[p.at[0]].number, ay.values[p.at[1]].number) else { continue };
            let (Some((x0, x1)), Some((y0, y1))) = (cell(&ex, &sx, x), cell(&ey, &sy, y)) else { continue };
            cells.push(Rectangle::new([(x0, y0), (x1, y1)], sequential((v - lo) / (hi - lo)).filled()));
        }
        chart.draw_series(cells).map_err(draw_err)?;
        if let Some(l) = linkage {
            let line = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 3 };
            let inside = |p: &(f64, f64)| p.0 >= ex[0] && p.0 <= ex[ex.len() - 1] && p.1 >= ey[0] && p.1 <= ey[ey.len() - 1];
            chart.draw_series(LineSeries::new(l.points.clone(), line)).map_err(draw_err)?;
            chart.draw_series(l.points.iter().filter(|p| inside(p)).map(|p| Circle::new(*p, 5, WHITE.filled()))).map_err(draw_err)?;
            chart
                .draw_series(l.points.iter().filter(|p| inside(p)).map(|p| Circle::new(*p, 5, BLACK.stroke_width(2))))
                .map_err(draw_err)?;
        }
        let note = if linkage.is_some() {
            format!("white: no strike or not set up; the linkage at run {}'s pose", linkage.map_or(0, |l| l.run))
        } else {
            "white: no strike, or the run failed".to_string()
        };
        left.draw(&Text::new(note, (610, h as i32 - 22), ("sans-serif", 15).into_font().color(&RGBColor(90, 90, 90)))).map_err(draw_err)?;
        // The colour bar, in the quantity's unit.
        let mut bar = ChartBuilder::on(&right)
            .margin_top(70)
            .margin_bottom(78)
            .margin_right(18)
            .y_label_area_size(95)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(draw_err)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(format!("{} [{}]", if q.unit == "kN" { "peak force" } else { "impulse" }, q.unit))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(draw_err)?;
        let steps = 200;
        bar.draw_series((0..steps).map(|i| {
            let (a, b) = (lo + (hi - lo) * i as f64 / steps as f64, lo + (hi - lo) * (i + 1) as f64 / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], sequential((i as f64 + 0.5) / steps as f64).filled())
        }))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    let image = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow::anyhow!("drawing a sweep's map: short buffer"))?;
    koparka_record::output::save_png(&image, path, inputs)?;
    Ok(())
}

/// One curve per combination of the other axes' values; `false` when nothing struck.
fn line_plot(plan: &Plan, rows: &[Row], q: &Quantity, along: usize, path: &Path, inputs: &[&Path]) -> Result<bool> {
    let mut series: Vec<koparka_plot::Series> = Vec::new();
    for r in rows {
        let p = plan.point(r.run);
        let label: Vec<String> =
            plan.axes
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != along)
                .map(|(i, a)| {
                    if a.is_scene() { plan.scenes[p.at[i]].short_title.clone() } else { format!("{} = {}", a.key, a.values[p.at[i]].text) }
                })
                .collect();
        let label = if label.is_empty() { q.words.clone() } else { label.join(", ") };
        let Some(x) = plan.axes[along].values[p.at[along]].number else { continue };
        let y = value(plan, r, q.column).map_or(f64::NAN, |v| v * q.scale);
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push([x, y]),
            None => series.push(koparka_plot::Series { label, points: vec![[x, y]], impacts_s: Vec::new() }),
        }
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a[0].total_cmp(&b[0]));
    }
    if !series.iter().any(|s| s.points.iter().any(|p| p[1].is_finite())) {
        return Ok(false);
    }
    let figure = koparka_plot::Figure {
        title: format!("{} — {}", q.words, plan.title),
        x_label: plan.axes[along].key.clone(),
        y_label: format!("{} [{}]", q.words, q.unit),
        series,
        x_range: None,
    };
    let drawn = koparka_plot::draw(&figure, 1200, 750)?;
    koparka_plot::save(&drawn, path, inputs)?;
    Ok(true)
}

/// The linkage at a reachable pose in the plane of motion, with where each run's edge was.
fn pose_map(plan: &Plan, _rows: &[Row], l: &Linkage, path: &Path, inputs: &[&Path]) -> Result<()> {
    koparka_plot::register_font();
    let all = l.points.iter().copied().chain(l.edges.iter().map(|e| (e.0, e.1)));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in all {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    // Equal scales on both axes, so the linkage is not distorted.
    let (w, h) = (1000u32, 900u32);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half = ((x1 - x0).max(y1 - y0) / 2.0 + 0.5).max(1.0);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let title = format!("{} — the linkage at run {}'s impact pose", plan.title, l.run);
        let mut chart = ChartBuilder::on(&root)
            .caption(&title, ("sans-serif", 22))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(70)
            .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()
            .map_err(draw_err)?;
        let colour = |s: Option<bool>| match s {
            Some(true) => RGBColor(0, 114, 178),
            Some(false) => RGBColor(230, 159, 0),
            None => RGBColor(190, 190, 190),
        };
        for (state, label) in
            [(Some(true), "edge of a run that struck"), (Some(false), "no strike"), (None, "not set up (unreachable) or failed")]
        {
            let pts: Vec<(f64, f64)> = l.edges.iter().filter(|e| e.2 == state).map(|e| (e.0, e.1)).collect();
            if pts.is_empty() {
                continue;
            }
            let c = colour(state);
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                .map_err(draw_err)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
        }
        let steel = RGBColor(200, 130, 20);
        chart
            .draw_series(LineSeries::new(l.points.clone(), ShapeStyle { color: steel.to_rgba(), filled: false, stroke_width: 6 }))
            .map_err(draw_err)?
            .label("boom, arm, bucket")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], steel.stroke_width(4)));
        chart.draw_series(l.points.iter().map(|p| Circle::new(*p, 6, BLACK.filled()))).map_err(draw_err)?;
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    let image = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow::anyhow!("drawing the pose map: short buffer"))?;
    koparka_record::output::save_png(&image, path, inputs)?;
    Ok(())
}

/// `index.md`: what was run, the maps, the extremes, the worst run and how to remake it, what broke.
pub fn index(plan: &Plan, rows: &[Row], maps: &[Map]) -> String {
    let cols = columns(plan);
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", plan.title);
    let failed: Vec<&Row> = rows.iter().filter(|r| r.cells.last().is_some_and(|e| !e.is_empty())).collect();
    let struck = rows.iter().filter(|r| r.cells.get(1 + plan.axes.len()).is_some_and(|c| c == "true")).count();
    let _ = writeln!(
        s,
        "`{}` (SHA-256 `{}`), {} runs by koparka {}: {struck} struck, {} did not, {} could not be set up or failed.\n",
        plan.path.display(),
        plan.sha256,
        rows.len(),
        env!("CARGO_PKG_VERSION"),
        rows.len() - struck - failed.len(),
        failed.len()
    );
    let _ = writeln!(s, "Base scene{}:", if plan.scenes.len() > 1 { "s" } else { "" });
    for sc in &plan.scenes {
        let _ = writeln!(s, "- `{}` (SHA-256 `{}`)", sc.name, sc.sha256);
    }
    let _ = writeln!(s, "\nAxes:");
    for a in &plan.axes {
        let first = a.values.first().map_or("", |v| v.text.as_str());
        let last = a.values.last().map_or("", |v| v.text.as_str());
        let _ = writeln!(s, "- `{}`: {} values, {first} … {last}", a.key, a.values.len());
    }
    if !plan.sets.is_empty() {
        let sets: Vec<String> = plan.sets.iter().map(|o| format!("`{}`", o.arg)).collect();
        let _ = writeln!(s, "\nEvery run: {}.", sets.join(", "));
    }
    let _ = writeln!(s, "\nResults: [`results.csv`](results.csv), [`results.json`](results.json).\n");
    if !maps.is_empty() {
        let _ = writeln!(s, "## Maps\n");
        for m in maps {
            let name = m.path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
            let _ = writeln!(s, "### {}\n\n![{}]({name})\n", m.caption, m.caption);
        }
    } else {
        let _ =
            writeln!(s, "No maps: they are drawn for two numeric axes (heatmaps) or one (line plots, a curve per value of the others).\n");
    }
    let _ =
        writeln!(s, "## Extremes\n\nOver the runs that struck.\n\n| quantity | largest | run | smallest | run |\n|---|---|---|---|---|");
    let extreme_cols: Vec<usize> = (2 + plan.axes.len()..cols.len().saturating_sub(1)).collect();
    for &c in &extreme_cols {
        let vals: Vec<(usize, f64)> = rows.iter().filter_map(|r| Some((r.run, value(plan, r, c)?))).collect();
        let max = vals.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        let min = vals.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        if let (Some(max), Some(min)) = (max, min) {
            let _ = writeln!(
                s,
                "| `{}` | {:.6e} | {} ({}) | {:.6e} | {} ({}) |",
                cols[c],
                max.1,
                max.0,
                super::describe_run(plan, max.0),
                min.1,
                min.0,
                super::describe_run(plan, min.0)
            );
        }
    }
    if let Some(w) = worst(plan, rows) {
        let _ = writeln!(
            s,
            "\n## The worst run\n\nRun {w} ({}) loads a cylinder most. To remake it with its recording and pictures:\n\n```sh\n{}\n```\n",
            super::describe_run(plan, w),
            super::remake_command(plan, w)
        );
    }
    let broken: Vec<(usize, String)> = rows.iter().flat_map(|r| r.broken.iter().map(move |b| (r.run, b.to_string()))).collect();
    if !broken.is_empty() {
        let _ = writeln!(s, "## Broken expectations ({})\n", broken.len());
        for (run, b) in broken.iter().take(200) {
            let _ = writeln!(s, "- run {run} ({}): {b}", super::describe_run(plan, *run));
        }
        if broken.len() > 200 {
            let _ = writeln!(s, "- … and {} more (`results.json` lists them all)", broken.len() - 200);
        }
        s.push('\n');
    }
    if !failed.is_empty() {
        let _ = writeln!(s, "## Runs not set up or failed ({})\n", failed.len());
        for r in failed.iter().take(20) {
            let _ = writeln!(s, "- run {} ({}): {}", r.run, super::describe_run(plan, r.run), r.cells.last().map_or("", |e| e.as_str()));
        }
        if failed.len() > 20 {
            let _ = writeln!(s, "- … and {} more (the `error` column of `results.csv`)", failed.len() - 20);
        }
    }
    s
}
