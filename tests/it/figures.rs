//! Figures: a plot's curves land on the pixels its data says, `koparka plot` draws recordings as asked and refuses what it cannot, and `paper-figures` writes the nine figures and their index.

use std::path::Path;
use std::process::Command;

use koparka_plot::series::Quantity;
use koparka_plot::{self as plot, Choice, Figure, PlotRun, Series};
use koparka_record::Recording;

/// Whether a pixel of the series' colour lies within `reach` rows of `(x, y)` in column `x`: a
/// pixel that is the colour blended over white by at least 30 % (lines are antialiased), and not
/// the grey of the grid.
fn colour_near(img: &image::RgbImage, (x, y): (i32, i32), reach: i32, c: plotters::style::RGBColor) -> bool {
    let d = [255.0 - c.0 as f64, 255.0 - c.1 as f64, 255.0 - c.2 as f64];
    (y - reach..=y + reach).filter(|&r| r >= 0 && (r as u32) < img.height()).any(|r| {
        let p = img.get_pixel(x as u32, r as u32).0;
        let e = [255.0 - p[0] as f64, 255.0 - p[1] as f64, 255.0 - p[2] as f64];
        let alpha = (0..3).map(|k| d[k] * e[k]).sum::<f64>() / (0..3).map(|k| d[k] * d[k]).sum::<f64>();
        let residual = (0..3).map(|k| (e[k] - alpha * d[k]).abs()).fold(0.0, f64::max);
        alpha > 0.3 && residual < 40.0
    })
}

/// Checks `n` columns across the figure: each curve's colour is at its value's pixel, and not at
/// the mirror image of it about the plot's middle (so a curve drawn elsewhere would fail).
fn curves_lie_on_their_data(drawn: &plot::Drawn, fig: &Figure, n: usize) {
    let (x0, x1) = drawn.x;
    for (i, s) in fig.series.iter().enumerate() {
        let c = plot::colour(i);
        let mut checked = 0;
        for k in 1..n {
            let t = x0 + (x1 - x0) * k as f64 / n as f64;
            // The data's value at t, between its points.
            let j = s.points.partition_point(|p| p[0] <= t);
            if j == 0 || j >= s.points.len() {
                continue;
            }
            let (a, b) = (s.points[j - 1], s.points[j]);
            let v = a[1] + (b[1] - a[1]) * (t - a[0]) / (b[0] - a[0]);
            let at = drawn.to_px(t, v);
            // The dashed impact markers share the curves' colours: keep clear of their columns.
            if fig.series.iter().flat_map(|s| &s.impacts_s).any(|&ti| (drawn.to_px(ti, 0.0).0 - at.0).abs() <= 3) {
                continue;
            }
            assert!(colour_near(&drawn.image, at, 3, c), "{}: no curve at t = {t}, v = {v} (pixel {at:?})", s.label);
            let mirror = drawn.to_px(t, drawn.y.0 + drawn.y.1 - v);
            if (mirror.1 - at.1).abs() > 12 {
                assert!(!colour_near(&drawn.image, mirror, 1, c), "{}: the curve is also at {mirror:?}", s.label);
            }
            checked += 1;
        }
        assert!(checked >= n / 2, "{}: only {checked} columns checked", s.label);
    }
}

#[test]
fn a_figure_has_the_asked_size_and_its_curves_lie_where_the_data_says() {
    let sine: Vec<[f64; 2]> = (0..=400).map(|i| i as f64 / 400.0).map(|t| [t, (6.0 * t).sin()]).collect();
    let ramp: Vec<[f64; 2]> = vec![[0.0, -0.8], [1.0, 0.4]];
    let fig = Figure {
        title: "test".into(),
        x_label: "t [s]".into(),
        y_label: "v [1]".into(),
        series: vec![
            Series { label: "sine".into(), points: sine, impacts_s: vec![0.5] },
            Series { label: "ramp".into(), points: ramp, impacts_s: vec![] },
        ],
        x_range: None,
    };
    for (w, h) in [(900, 560), (333, 201)] {
        let drawn = plot::draw(&fig, w, h).unwrap();
        assert_eq!(drawn.image.dimensions(), (w, h));
        curves_lie_on_their_data(&drawn, &fig, 12);
    }
    assert!(matches!(plot::draw(&fig, 100, 500), Err(plot::PlotError::Size(100, 500))));
    let empty = Figure { series: vec![], ..fig };
    assert!(matches!(plot::draw(&empty, 800, 500), Err(plot::PlotError::Empty(_))));
}

fn example() -> PlotRun {
    let rec = Recording::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap")).unwrap();
    PlotRun::from_recording(&rec).unwrap()
}

#[test]
fn a_recordings_curves_are_its_states_relative_to_the_impact() {
    let run = example();
    let choice = Choice { quantity: Quantity::PhiDot, joint: Some("bucket".into()), from_impact: true, window_s: Some(0.03), title: None };
    let fig = plot::figure(std::slice::from_ref(&run), &choice).unwrap();
    assert_eq!(fig.series.len(), 1);
    assert_eq!(fig.series[0].label, "k = 0.8");
    assert_eq!(fig.series[0].impacts_s, [0.0], "time from the impact");
    let (a, b) = fig.x_range.unwrap();
    assert!((a + 0.0015).abs() < 1e-12 && (b - 0.03).abs() < 1e-12, "{a} {b}");
    // The points are the recorded φ̇ of the bucket, shifted by the impact time.
    let t0 = run.impacts_s[0];
    let j = run.model.machine.links.iter().position(|l| l.name == "bucket").unwrap();
    let s = &run.states[run.states.len() / 2];
    assert!(fig.series[0].points.iter().any(|p| p[0] == s.t_s - t0 && p[1] == s.phidot_rad_per_s[j]));
    let drawn = plot::draw(&fig, 1000, 600).unwrap();
    curves_lie_on_their_data(&drawn, &fig, 20);

    let all = plot::figure(&[run.clone(), run.clone()], &Choice { joint: None, ..choice }).unwrap();
    assert_eq!(all.series.len(), 6, "two runs × three joints");
    let bad = plot::figure(
        &[run],
        &Choice { quantity: Quantity::PhiDot, joint: Some("stick".into()), from_impact: false, window_s: None, title: None },
    );
    let Err(e) = bad else { panic!("an unknown joint") };
    assert!(e.to_string().contains("no joint `stick`") && e.to_string().contains("boom, arm, bucket"), "{e}");
}

fn koparka(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_koparka")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

#[test]
fn koparka_plot_writes_the_figure_asked_for_and_refuses_the_rest() {
    let dir = koparka_testkit::tempdir("figures-test-cli");
    let png = dir.join("f.png");
    let out = koparka(&[
        "plot",
        "recordings/example_case_a.mcap",
        "--quantity",
        "cylinder-force",
        "--from-impact",
        "--window",
        "0.02",
        "--size",
        "800x500",
        "-o",
        &png.display().to_string(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(image::open(&png).unwrap().to_rgb8().dimensions(), (800, 500));
    for (args, says) in [
        (vec!["--quantity", "speed"], "--quantity speed"),
        (vec!["--joint", "stick"], "no joint `stick`"),
        (vec!["--window=-1"], "--window"),
        (vec!["--size", "50x50"], "200 to 8192"),
    ] {
        let mut a = vec!["plot", "recordings/example_case_a.mcap", "-o", "/nonexistent/never.png"];
        a.extend(args);
        let out = koparka(&a);
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{a:?}: {err}");
    }
    let out = koparka(&["plot", "Cargo.toml", "-o", &png.display().to_string()]);
    assert_eq!(out.status.code(), Some(1), "not a recording");
}

#[test]
fn paper_figures_on_a_short_run_writes_both_papers_figures_and_their_index() {
    let dir = koparka_testkit::tempdir("figures-test-paper");
    let w = koparka_plot::figures::make(&dir, Some(0.02), 0.01, (600, 400)).unwrap();
    // The first paper's nine runs, then the second's kick on the stabilizers, damped and undamped, and on tyres.
    assert_eq!(w.recordings.len(), 12);
    assert!(w.recordings[9].ends_with("vujic2017_kick.mcap") && w.recordings[10].ends_with("vujic2017_kick_undamped.mcap"));
    assert!(w.recordings[11].ends_with("wheeled_tipping.mcap"));
    // Nine of the first paper; Vujić's Figs. 4–21 over 0.1 s and over the whole run (every
    // coordinate moves, with the slew ring ahead of O1); the smallest margin of the three runs.
    assert_eq!(w.figures.len(), 9 + 2 * 18 + 1);
    assert!(w.figures[45].ends_with("vujic_stability_margin.png"));
    let index = std::fs::read_to_string(&w.index).unwrap();
    for (n, f) in (4..=12).zip(&w.figures) {
        assert_eq!(image::open(f).unwrap().to_rgb8().dimensions(), (600, 400), "{}", f.display());
        let name = f.file_name().unwrap().to_string_lossy();
        assert!(index.contains(&format!("![Fig. {n}]({name})")), "the index shows {name}");
    }
    assert!(w.figures[0].ends_with("fig04_case_a_bucket.png") && w.figures[8].ends_with("fig12_case_c_boom.png"));
    assert!(index.contains("### Fig. 12 — case c, boom"));
    // The paper's findings, each with numbers from these runs.
    assert!(index.contains("## Against the paper"));
    let spread: f64 = index
        .split("varies by at most ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("the 1 + k finding");
    assert!(spread < 1e-9, "the impact map is linear in 1 + k: {spread}");
    assert!(!index.contains("(no value)"), "a finding without its number");
    // Each recording says how to make it again.
    let rec = Recording::open(&w.recordings[4]).unwrap();
    assert_eq!(rec.overrides(), ["contact.restitution=0.8", "recording.interval_s=5e-5", "simulation.duration_s=0.02"]);
    assert!(index.contains("`koparka run scenes/krajewski2012_case_b.toml --set contact.restitution=0.8 --set recording.interval_s=5e-5 --set simulation.duration_s=0.02`"));
    // Vujić's: 18 per span, heave first, the bucket's acceleration last; each in the index.
    assert!(!index.contains("Identically 0"), "every coordinate of the kick moves");
    for (n, f) in (4..=21).cycle().zip(&w.figures[9..45]) {
        let name = f.file_name().unwrap().to_string_lossy();
        assert!(name.starts_with(&format!("vujic_fig{n:02}_")), "{name}");
        assert!(index.contains(&format!("![Fig. {n}]({name})")), "the index shows {name}");
    }
    assert!(w.figures[9].ends_with("vujic_fig04_heave_value_0.1s.png"));
    assert!(w.figures[44].ends_with("vujic_fig21_bucket_acceleration_full.png"));
    // The verdict on the growing motion, run by run, with its numbers: undamped, nothing is lost
    // and the ledger closes far below 1e-8; each run's smallest margin.
    let verdict =
        |label: &str| index.lines().find(|l| l.starts_with(&format!("- *{label}*"))).unwrap_or_else(|| panic!("{label}:\n{index}"));
    let undamped = verdict("on its stabilizers, undamped");
    assert!(undamped.contains("**rings**"), "{undamped}");
    let error: f64 = undamped
        .split("The ledger's total stays within ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("the undamped ledger's finding");
    assert!(error < 1e-8, "{error}");
    for label in ["on its stabilizers, damped", "on its stabilizers, undamped", "on tyres, damped"] {
        assert!(verdict(label).contains("smallest margin to a tipping line is"), "{}", verdict(label));
    }
}
