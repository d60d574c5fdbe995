//! `koparka_sim::modes` (docs/model.md §10): a single link on a cylinder against its closed form, the six-coordinate machine's undamped frequencies against the spectrum of a small undamped kick, and the report's JSON.

use koparka_scene::modes::Report;
use koparka_sim::{self as sim, Observer, Sample};
use koparka_testkit::*;

/// One link of case a's boom on its cylinder, gravity off: the static balance is the working
/// angle with the cylinder unloaded, so the joint's stiffness is exactly `K L'(a)²` and its
/// damping `C L'(a)²`, about the pin's inertia `I_O = B + m c²`.
const ONE_LINK: &str = r#"
title = "one link on one cylinder"
[simulation]
duration_s = 0.01
gravity_m_per_s2 = 0.0
[machine]
bucket_width_m = 1.0
[[machine.links]]
name = "boom"
length_m = 5.6
mass_kg = 4200
inertia_kg_m2 = 5600
com_m = 2.96
com_angle_rad = 0.242
[machine.links.cylinder]
parent_point_m = [0.218668040691, -0.934764295414]
child_point_m = [2.34, 0.0]
stiffness_n_per_m = 9.8e8
damping_n_s_per_m = 4.9e6
[pose]
q_deg = [-23.7]
"#;

#[test]
fn a_single_link_on_a_cylinder_rings_at_its_closed_form() {
    let model = inline(ONE_LINK).unwrap();
    let a = model.working_angles(0.0)[0];
    // L'(a) from the cylinder's length itself, by central differences on the geometry (not on the forces the modes difference).
    let length = |q: f64| sim::cylinder_lengths(&model, &[q]).unwrap()[0].unwrap();
    let h = 1e-6;
    let dl = (length(a + h) - length(a - h)) / (2.0 * h);
    let l = &model.machine.links[0];
    let inertia = l.inertia_kg_m2 + l.mass_kg * l.com_m * l.com_m;
    let (k, c) = (9.8e8 * dl * dl, 4.9e6 * dl * dl);
    let omega = (k / inertia).sqrt();
    let zeta = c / (2.0 * (k * inertia).sqrt());
    let modes = sim::modes(&model).unwrap();
    assert_eq!(modes.coordinates, ["boom"]);
    assert_eq!(modes.undamped.len(), 1);
    let f = omega / (2.0 * std::f64::consts::PI);
    assert!(
        (modes.undamped[0].frequency_hz - f).abs() < 1e-7 * f,
        "undamped {} Hz, want √(K L'²/I_O)/2π = {f} Hz",
        modes.undamped[0].frequency_hz
    );
    assert_eq!(modes.modes.len(), 1, "one underdamped pair: ζ = {zeta}");
    let m = &modes.modes[0];
    assert!((m.natural_frequency_hz - f).abs() < 1e-7 * f, "{} Hz", m.natural_frequency_hz);
    assert!((m.damping_ratio - zeta).abs() < 1e-7 * zeta, "ζ {} want C L'²/(2√(K L'² I_O)) = {zeta}", m.damping_ratio);
    assert!((m.frequency_hz - f * (1.0 - zeta * zeta).sqrt()).abs() < 1e-7 * f, "damped {} Hz", m.frequency_hz);
    assert_eq!((m.dominant, m.shape.as_slice()), (0, &[1.0][..]));
    assert!(modes.overdamped.is_empty() && modes.linear.stability.is_none());
    // The JSON of a fixed chassis: the links' coordinates only, no stability.
    let json = serde_json::to_value(Report::new(&modes)).unwrap();
    assert_eq!(json["coordinates"], serde_json::json!(["boom"]));
    assert!(json.get("stability").is_none());
    assert_eq!(json["modes"][0]["shape"]["boom"], 1.0);
    // Overdamped: ten times the damping leaves two real roots and no mode, λ = −ω(ζ ± √(ζ² − 1)).
    let heavy = ONE_LINK.replace("damping_n_s_per_m = 4.9e6", "damping_n_s_per_m = 4.9e7");
    let modes = sim::modes(&inline(&heavy).unwrap()).unwrap();
    let z = 10.0 * zeta;
    assert!(modes.modes.is_empty() && modes.overdamped.len() == 2, "{modes:?}");
    let want = [omega * (z - (z * z - 1.0).sqrt()), omega * (z + (z * z - 1.0).sqrt())];
    for (r, w) in modes.overdamped.iter().zip(want) {
        assert!((r.rate_per_s - w).abs() < 1e-6 * w, "rate {} 1/s, want {w}", r.rate_per_s);
    }
}

/// Keeps every coordinate at every step.
#[derive(Default)]
struct Coordinates(Vec<(f64, Vec<f64>)>);
impl Observer for Coordinates {
    fn sample(&mut self, s: &Sample) {
        self.0.push((s.t_s, s.coordinates()));
    }
}

/// The peak of the Hann-windowed spectrum of `x(t)` within ±5 % of `f0`.
fn spectral_peak(x: &[(f64, f64)], f0: f64) -> f64 {
    let end = x.last().map_or(1.0, |p| p.0);
    let power = |f: f64| {
        let (mut re, mut im) = (0.0, 0.0);
        for &(t, v) in x {
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * t / end).cos();
            let (s, c) = (2.0 * std::f64::consts::PI * f * t).sin_cos();
            re += w * v * c;
            im -= w * v * s;
        }
        re * re + im * im
    };
    let grid: Vec<f64> = (0..=200).map(|i| f0 * (0.95 + 0.1 * i as f64 / 200.0)).collect();
    let powers: Vec<f64> = grid.iter().map(|&f| power(f)).collect();
    let i = (1..grid.len() - 1).max_by(|&a, &b| powers[a].total_cmp(&powers[b])).unwrap();
    // A parabola through the three points round the largest.
    let (a, b, c) = (powers[i - 1].ln(), powers[i].ln(), powers[i + 1].ln());
    grid[i] + 0.5 * (a - c) / (a - 2.0 * b + c) * (grid[1] - grid[0])
}

#[test]
fn the_machines_undamped_frequencies_are_where_a_small_undamped_kick_rings() {
    // The kick's machine on its stabilizers, the slew ring ahead of O1 so that every coordinate
    // moves, every damper off and a kick small enough to leave every support pressing.
    let sets = [
        "machine.undercarriage.supports=stabilizers",
        "machine.platform.swing_axis_m=[0.35, 0]",
        "machine.undercarriage.stabilizers.damping_n_s_per_m=0",
        "machine.links.0.cylinder.damping_n_s_per_m=0",
        "machine.links.1.cylinder.damping_n_s_per_m=0",
        "machine.links.2.cylinder.damping_n_s_per_m=0",
        "pose.phidot_rad_per_s=[1e-3, -1e-3, 1e-3]",
        "simulation.dt_s=1e-4",
        "simulation.duration_s=4",
    ];
    let model = load("vujic2017_kick.toml", &sets);
    let modes = sim::modes(&model).unwrap();
    assert_eq!(modes.coordinates, ["heave", "roll", "pitch", "boom", "arm", "bucket"]);
    assert!(modes.linear.asymmetry < 1e-6, "K is symmetric to round-off: {}", modes.linear.asymmetry);
    assert_eq!(modes.linear.pressing, Some([true; 4]));
    // Undamped, every mode is a pair on the imaginary axis at its undamped frequency.
    assert_eq!(modes.modes.len(), 6);
    for (m, u) in modes.modes.iter().zip(&modes.undamped) {
        assert!(m.damping_ratio.abs() < 1e-9, "{m:?}");
        assert!(
            (m.natural_frequency_hz - u.frequency_hz).abs() < 1e-8 * u.frequency_hz,
            "{} vs {}",
            m.natural_frequency_hz,
            u.frequency_hz
        );
    }
    let mut seen = Coordinates::default();
    let out = sim::run(&model, &mut seen).unwrap();
    assert!(out.support_events.is_empty(), "every support presses throughout: {:?}", out.support_events);
    let q0 = &modes.linear.q;
    for (i, q) in out.initial.coordinates().iter().enumerate() {
        assert!((q - q0[i]).abs() < 1e-12, "the run starts at the balance the modes are taken at");
    }
    let m = &modes.linear.mass;
    for u in &modes.undamped {
        // The mode's own coordinate, vᵀ M (q − q*): in the linear machine a pure sine at its frequency.
        let eta: Vec<(f64, f64)> = seen
            .0
            .iter()
            .map(|(t, q)| {
                let dq: Vec<f64> = q.iter().zip(q0).map(|(a, b)| a - b).collect();
                let e = (0..6).map(|i| (0..6).map(|j| u.vector[i] * m[(i, j)] * dq[j]).sum::<f64>()).sum::<f64>();
                (*t, e)
            })
            .collect();
        let f = spectral_peak(&eta, u.frequency_hz);
        assert!((f - u.frequency_hz).abs() < 2e-3 * u.frequency_hz, "the run rings at {f} Hz where the modes say {} Hz", u.frequency_hz);
    }
}

#[test]
fn the_kick_on_tyres_has_the_frequencies_its_spectrum_showed_and_its_margins() {
    // The issue's DFT of the kick on tyres found about 1.1, 2.3, 2.8, 5.1, 27 and 33 Hz.
    let model = load("vujic2017_kick.toml", &["machine.undercarriage.supports=tyres", "machine.platform.swing_axis_m=[0, 0]"]);
    let modes = sim::modes(&model).unwrap();
    let f: Vec<f64> = modes.undamped.iter().map(|u| u.frequency_hz).collect();
    for (got, want) in f.iter().zip([1.1, 2.3, 2.8, 5.1, 27.0, 33.0]) {
        assert!((got - want).abs() < 0.1 * want, "{f:?}");
    }
    // Damped, each mode's dominant coordinate has the largest share of its kinetic energy, the shares summing to 1.
    for m in &modes.modes {
        let total: f64 = m.energy_share.iter().sum();
        assert!((total - 1.0).abs() < 1e-9, "{m:?}");
        let top = m.energy_share.iter().cloned().fold(f64::MIN, f64::max);
        assert_eq!(m.energy_share[m.dominant], top);
        assert!(m.shape.contains(&1.0) && m.shape.iter().all(|s| s.abs() <= 1.0), "{:?}", m.shape);
        assert!(m.damping_ratio > 0.0 && m.damping_ratio < 1.0 && m.frequency_hz < m.natural_frequency_hz);
    }
    // The margins at rest: the run's at its start.
    let st = modes.linear.stability.unwrap();
    let out = run(&load(
        "vujic2017_kick.toml",
        &["machine.undercarriage.supports=tyres", "machine.platform.swing_axis_m=[0, 0]", "simulation.duration_s=1e-5"],
    ));
    let start = out.stability.unwrap().start_margins_m;
    for k in 0..4 {
        assert!((st.margins_m[k] - start[k]).abs() < 1e-12, "{:?} vs {start:?}", st.margins_m);
    }
    // The JSON has the issue's schema.
    let json = serde_json::to_value(Report::new(&modes)).unwrap();
    let keys: Vec<&str> = json.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    assert_eq!(keys.len(), 4, "{keys:?}");
    for key in ["coordinates", "undamped_frequencies_hz", "modes", "stability"] {
        assert!(json.get(key).is_some(), "{key}");
    }
    let mode = &json["modes"][0];
    for key in ["natural_frequency_hz", "frequency_hz", "damping_ratio", "dominant", "shape"] {
        assert!(mode.get(key).is_some(), "modes[0].{key}");
    }
    // The shape in the coordinates' order, as written (a JSON value read back sorts its keys).
    let written = Report::new(&modes).to_json();
    let shape = &written[written.find("\"shape\"").unwrap()..];
    let at: Vec<usize> =
        ["heave", "roll", "pitch", "boom", "arm", "bucket"].iter().map(|n| shape.find(&format!("\"{n}\"")).unwrap()).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{shape}");
    for key in ["front", "rear", "left", "right"] {
        assert!(json["stability"]["margins_m"][key].is_number(), "{key}");
    }
    assert_eq!(json["stability"]["smallest"]["line"], "left");
    let text = koparka_scene::modes::to_text("kick", &model, &modes);
    assert!(text.contains("undamped frequencies") && text.contains("smallest") && text.contains("dominant"), "{text}");
}
