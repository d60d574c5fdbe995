//! Oil columns (docs/model.md §9): the column's stiffness and ringing against the formulas, the static start, the reliefs' bound, the ledger, convergence in the step, both cores, spanning cylinders and equivalent springs, the end of stroke, the keys' checks.

use koparka_scene::summary::Summary;
use koparka_sim::Sample;
use koparka_testkit::*;

/// `L'(q)` of link `i`'s cylinder at the links' angles `q`, by central differences.
fn lever(model: &koparka_model::Model, q: &[f64], i: usize) -> f64 {
    let h = 1e-6;
    let at = |d: f64| {
        let mut q = q.to_vec();
        q[i] += d;
        koparka_sim::cylinder_lengths(model, &q).unwrap()[i].unwrap()
    };
    (at(h) - at(-h)) / (2.0 * h)
}

/// `K_h = β (A²/V_A + a²/V_B)` written out from the keys, apart from the model's own.
fn hand_stiffness(h: &koparka_model::Hydraulic, s: f64) -> f64 {
    let big = std::f64::consts::PI * h.bore_m * h.bore_m / 4.0;
    let small = std::f64::consts::PI * (h.bore_m * h.bore_m - h.rod_m * h.rod_m) / 4.0;
    let va = h.dead_volume_m3[0] + big * s;
    let vb = h.dead_volume_m3[1] + small * (h.stroke_m - s);
    h.bulk_modulus_pa * (big * big / va + small * small / vb)
}

/// The ringing frequency of link 0's deflection: upward zero crossings (linear between steps), first to last.
fn ringing_hz(samples: &[Sample]) -> f64 {
    let ups: Vec<f64> = samples
        .windows(2)
        .filter(|w| w[0].phi(0) < 0.0 && w[1].phi(0) >= 0.0)
        .map(|w| {
            let (a, b) = (w[0].phi(0), w[1].phi(0));
            w[0].t_s + (w[1].t_s - w[0].t_s) * (-a / (b - a))
        })
        .collect();
    assert!(ups.len() >= 5, "{} crossings", ups.len());
    (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0])
}

#[test]
fn the_linearised_oil_column_rings_at_sqrt_k_h_l_prime_squared_over_i_o() {
    // One link, no gravity, no losses, kicked a little: it rings at √(K_h L'²/I_O)/2π,
    // I_O = B + m c² about its pin, at every place in the stroke.
    for closed in [1.30, 1.0, 0.65] {
        let model = inline(&one_link_hydraulic(closed, 0.0, 0.01, 0.25)).unwrap();
        let h = *model.machine.hydraulic(0).unwrap();
        let s = 2f64.sqrt() - closed;
        let k_h = hand_stiffness(&h, s);
        assert!((h.stiffness_n_per_m(s) - k_h).abs() < 1e-12 * k_h, "K_h at s = {s}");
        let lp = lever(&model, &[0.0], 0);
        assert!((lp - 0.5f64.sqrt()).abs() < 1e-9);
        let i_o = 5.0 + 100.0 * 1.0 * 1.0;
        let want = (k_h * lp * lp / i_o).sqrt() / (2.0 * std::f64::consts::PI);
        let (out, samples) = run_samples(&model);
        let got = ringing_hz(&samples);
        assert!((got - want).abs() < 1e-3 * want, "s = {s}: rings at {got} Hz, the formula says {want} Hz");
        let summary = Summary::new("one-link", &model, &out);
        let c = summary.cylinders[0].oil.as_ref().unwrap();
        assert!((c.stiffness_start_n_per_m - k_h).abs() < 1e-9 * k_h);
        assert!((c.stroke_start_m - s).abs() < 1e-12);
        assert!(out.relative_ledger_error() < 1e-8, "{:e}", out.relative_ledger_error());
    }
}

#[test]
fn the_column_is_softest_where_the_spec_puts_its_minimum() {
    // K_h falls as the cap side fills and rises again as the rod side empties, least where
    // V_A/V_B = (A/a)^{3/2} (docs/model.md §9).
    let model = inline(&one_link_hydraulic(1.0, 0.0, 0.01, 0.01)).unwrap();
    let h = *model.machine.hydraulic(0).unwrap();
    let s_min = h.softest_stroke_m();
    assert!(s_min > 0.0 && s_min < h.stroke_m);
    let k: Vec<f64> = (0..=80).map(|j| hand_stiffness(&h, h.stroke_m * j as f64 / 80.0)).collect();
    let j_min = (0..k.len()).min_by(|&a, &b| k[a].total_cmp(&k[b])).unwrap();
    assert!((h.stroke_m * j_min as f64 / 80.0 - s_min).abs() <= h.stroke_m / 80.0, "{s_min} vs sample {j_min}");
    assert!(k[0] > k[j_min] && k[80] > k[j_min]);
}

#[test]
fn a_lossless_oil_column_keeps_the_ledger_for_a_second() {
    let model = inline(&one_link_hydraulic(1.0, 9.81, 0.1, 1.0)).unwrap();
    let (out, samples) = run_samples(&model);
    assert!(samples.last().unwrap().t_s > 0.999);
    let last = out.last.ledger;
    assert_eq!(last.relief_loss_j + last.leakage_loss_j + last.friction_loss_j + last.makeup_loss_j, 0.0);
    assert!(samples.iter().any(|s| s.ledger.kinetic_j > 0.1) && last.oil_j > 0.0, "energy moves between the link and the oil");
    assert!(out.relative_ledger_error() < 1e-8, "ledger error {:e} of the energy in play", out.relative_ledger_error());
}

#[test]
fn the_ledger_closes_on_every_bundled_hydraulic_scene() {
    let scenes = bundled_hydraulic_scenes();
    assert!(!scenes.is_empty());
    for path in scenes {
        let name = path.file_name().unwrap().to_str().unwrap();
        let out = run(&load(name, &[]));
        assert!(out.ledger_scale_j > 1.0, "{name}: energy in play");
        assert!(out.relative_ledger_error() < 1e-8, "{name}: ledger error {:e} of {} J", out.max_ledger_error_j, out.ledger_scale_j);
        let l = out.last.ledger;
        for (what, loss) in
            [("relief", l.relief_loss_j), ("leakage", l.leakage_loss_j), ("make-up", l.makeup_loss_j), ("friction", l.friction_loss_j)]
        {
            assert!(loss >= -1e-9 * out.ledger_scale_j, "{name}: {what} loss {loss} < 0");
        }
    }
}

#[test]
fn the_static_start_on_oil_holds_the_pose_against_gravity() {
    // Case a's oil columns with no drive: the oil holds q(0) = a(0), the rod sides at the back
    // pressure, and nothing accelerates; the machine stays put.
    let model = inline(&machine_only("krajewski2012_case_a_hydraulic.toml")).unwrap();
    let a0: Vec<f64> = model.drive.iter().map(|d| d.a0_rad).collect();
    let (out, samples) = run_samples(&model);
    let first = &samples[0];
    for i in 0..3 {
        assert_eq!(first.q[i], a0[i], "link {i} starts at its working angle");
        let h = model.machine.hydraulic(i).unwrap();
        let c = &first.cylinders[i];
        // Each of case a's cylinders pushes against gravity here: the rod side at p_back.
        assert_eq!(c.p_rod_pa, h.back_pressure_pa, "link {i}");
        assert!(c.p_cap_pa > h.back_pressure_pa, "link {i}");
    }
    let p_cap: Vec<f64> = first.cylinders[..3].iter().map(|c| c.p_cap_pa).collect();
    let p_rod: Vec<f64> = first.cylinders[..3].iter().map(|c| c.p_rod_pa).collect();
    let qdd = koparka_sim::accelerations(&model, 0.0, &first.q[..3], &[0.0; 3], (&p_cap, &p_rod)).unwrap();
    assert!(qdd.iter().all(|a| a.abs() < 1e-9), "at rest on the oil: q̈ = {qdd:?}");
    // Without the oil's pressures gravity pulls it down: the balance is the pressures'.
    let falling = koparka_sim::accelerations(&model, 0.0, &first.q[..3], &[0.0; 3], (&[], &[])).unwrap();
    assert!(falling.iter().any(|a| a.abs() > 0.1), "{falling:?}");
    let drift = samples.iter().flat_map(|s| (0..3).map(|i| (s.q[i] - a0[i]).abs()).collect::<Vec<_>>()).fold(0.0, f64::max);
    assert!(drift < 1e-9, "drift {drift:e} rad");
    assert!(out.relative_ledger_error() < 1e-8);
}

#[test]
fn reliefs_cap_the_strike_within_their_gain_and_without_them_it_goes_past() {
    let model = load("krajewski2012_case_a_hydraulic.toml", &[]);
    let (out, samples) = run_samples(&model);
    let mut opened = 0;
    for i in 0..3 {
        let h = model.machine.hydraulic(i).unwrap();
        let [cap, rod] = h.relief_pa.unwrap();
        let (big, small) = (h.cap_area_m2(), h.rod_area_m2());
        // The oil pushed into each chamber by the rod running ahead of (or behind) the meter.
        let inflow_cap = samples.iter().map(|s| -big * s.cylinders[i].delta_rate_m_per_s).fold(0.0, f64::max);
        let inflow_rod = samples.iter().map(|s| small * s.cylinders[i].delta_rate_m_per_s).fold(0.0, f64::max);
        let c = out.cylinders[i].as_ref().unwrap();
        let g = h.relief_gain_m3_per_s_per_pa;
        assert!(
            c.p_cap_max_pa - cap <= inflow_cap / g + 1e-6 * cap,
            "link {i}: {} over cracking, bound {}",
            c.p_cap_max_pa - cap,
            inflow_cap / g
        );
        assert!(c.p_rod_max_pa - rod <= inflow_rod / g + 1e-6 * rod, "link {i}: rod side");
        if c.relief_open_s > 0.0 {
            opened += 1;
            assert!(c.relief_loss_j > 0.0);
        }
    }
    assert!(opened >= 1, "the strike opens a relief");
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a_hydraulic.toml")).unwrap();
    let without: String = text.lines().filter(|l| !l.starts_with("relief_pa")).map(|l| format!("{l}\n")).collect();
    let free = run(&inline(&without).unwrap());
    let (capped, open) = (out.cylinders[2].as_ref().unwrap(), free.cylinders[2].as_ref().unwrap());
    assert!(open.p_cap_max_pa > 3.5e7 && open.p_cap_max_pa > capped.p_cap_max_pa, "{} vs {}", open.p_cap_max_pa, capped.p_cap_max_pa);
    assert_eq!(open.relief_open_s, 0.0);
    assert!(free.relative_ledger_error() < 1e-8);
}

#[test]
fn the_oil_response_converges_at_fourth_order_in_the_step() {
    // Steps coarse enough that the error stands well above round-off (the make-up valves made
    // slower to suit them), still in RK4's asymptotic range.
    let dts = [4e-4, 2e-4, 1e-4];
    let states: Vec<Sample> = dts
        .iter()
        .map(|dt| {
            let sets: Vec<String> = std::iter::once(format!("simulation.dt_s={dt}"))
                .chain((0..3).map(|i| format!("machine.links[{i}].cylinder.hydraulic.makeup_gain_m3_per_s_per_pa=2e-9")))
                .collect();
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            let (_, samples) = run_samples(&load("krajewski2012_case_a_hydraulic.toml", &sets));
            samples.iter().find(|s| (s.t_s - 0.04).abs() < 1e-12).copied().expect("a sample at 0.04 s")
        })
        .collect();
    let mut checked = 0;
    for link in 0..3 {
        // Each with its scale: 1 rad/s, the reliefs' 35 MPa.
        let series: [(&str, Vec<f64>, f64); 3] = [
            ("φ̇", states.iter().map(|s| s.phidot(link)).collect(), 1.0),
            ("p_A", states.iter().map(|s| s.cylinders[link].p_cap_pa).collect(), 3.5e7),
            ("p_B", states.iter().map(|s| s.cylinders[link].p_rod_pa).collect(), 3.5e7),
        ];
        for (what, x, scale) in series {
            let (e1, e2) = ((x[0] - x[1]).abs(), (x[1] - x[2]).abs());
            // A quantity the coarsest step already has to round-off tells nothing of the order.
            if e1 < 1e-10 * scale {
                continue;
            }
            let ratio = e1 / e2;
            assert!(ratio > 11.0 && ratio < 22.0, "link {link} {what} at 0.04 s: errors {e1:e}, {e2:e}, ratio {ratio}");
            checked += 1;
        }
    }
    assert!(checked >= 5, "only {checked} quantities above round-off");
}

#[test]
fn both_cores_give_the_same_oil_run() {
    let stem = "krajewski2012_case_a_hydraulic";
    let summary = |sets: &[&str]| {
        let model = load(&format!("{stem}.toml"), sets);
        serde_json::to_value(Summary::new(stem, &model, &run(&model))).unwrap()
    };
    let (planar, tree) = (summary(&[]), summary(&["simulation.dynamics=tree"]));
    let close = |a: &serde_json::Value, b: &serde_json::Value, rel: f64| {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!((a - b).abs() <= rel * a.abs().max(1.0), "{a} vs {b}");
    };
    close(&planar["impacts"][0]["t_s"], &tree["impacts"][0]["t_s"], 1e-12);
    for i in 0..3 {
        for k in ["p_cap_max_pa", "p_rod_max_pa", "p_min_pa", "relief_open_s", "relief_loss_j", "force_max_abs_n"] {
            close(&planar["cylinders"][i][k], &tree["cylinders"][i][k], 1e-7);
        }
    }
    for k in ["oil_final_j", "flow_work_j", "relief_loss_j", "friction_loss_j", "kinetic_final_j"] {
        close(&planar["energy"][k], &tree["energy"][k], 1e-7);
    }
}

#[test]
fn an_oil_column_across_several_joints_loads_each_and_keeps_the_ledger() {
    // Case a's bucket cylinder anchored on the boom instead of the arm, its point where the arm
    // carried it at the impact pose, so that it spans the arm's joint and the bucket's.
    let case_a = load("krajewski2012_case_a_hydraulic.toml", &[]);
    let q2 = case_a.impact_pose.as_ref().unwrap().a_rad[1];
    let (l1, g) = (case_a.machine.links[0].length_m, case_a.machine.links[2].cylinder.unwrap().parent_point_m);
    let (s, c) = q2.sin_cos();
    let on_boom = [l1 + c * g[0] - s * g[1], s * g[0] + c * g[1]];
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a_hydraulic.toml")).unwrap().replace(
        "parent_point_m = [0.248651573072, 0.625932016914]",
        &format!("parent_body = \"boom\"\nparent_point_m = [{:?}, {:?}]", on_boom[0], on_boom[1]),
    );
    let model = inline(&text).unwrap();
    assert!(model.machine.cylinder_spans(2));
    let out = run(&model);
    assert_eq!(out.impacts.len(), 1);
    assert!(out.relative_ledger_error() < 1e-8, "ledger error {:e}", out.relative_ledger_error());
    // The arm's joint is held by both columns at the start, and stays at its working angle.
    assert_eq!(out.initial.q[1], case_a.drive[1].a0_rad);
    let tree = run(&koparka_scene::from_source(
        &koparka_scene::Source::file(&text, &scenes_dir().join("inline-test.toml")),
        &overrides(&["simulation.dynamics=tree"]),
    )
    .unwrap());
    let (a, b) = (&out.impacts[0], &tree.impacts[0]);
    assert!((a.t_s - b.t_s).abs() < 1e-12 && (a.impulse_n_s - b.impulse_n_s).abs() < 1e-9 * a.impulse_n_s);
    for i in 0..3 {
        let (p, t) = (out.cylinders[i].as_ref().unwrap(), tree.cylinders[i].as_ref().unwrap());
        assert!((p.p_cap_max_pa - t.p_cap_max_pa).abs() < 1e-7 * p.p_cap_max_pa, "link {i}");
    }
}

#[test]
fn an_oil_column_as_its_equivalent_torsion_spring_takes_k_h_at_the_working_angle() {
    // `from_cylinder` on an oil column: a spring of K_h L'² (and the rod's friction as its
    // damper, none here), so the link rings at the oil column's own frequency.
    let text = one_link_hydraulic(1.0, 0.0, 0.01, 0.25).replace("[pose]", "[machine.links.torsion_spring]\nfrom_cylinder = true\n[pose]");
    let model = inline(&text).unwrap();
    let (out, samples) = run_samples(&model);
    let h = model.machine.hydraulic(0).unwrap();
    let lp = lever(&model, &[0.0], 0);
    let want = (hand_stiffness(h, 2f64.sqrt() - 1.0) * lp * lp / 105.0).sqrt() / (2.0 * std::f64::consts::PI);
    let got = ringing_hz(&samples);
    assert!((got - want).abs() < 1e-3 * want, "{got} Hz vs {want} Hz");
    assert!(out.relative_ledger_error() < 1e-8);
    let summary = Summary::new("spring", &model, &out);
    assert_eq!(summary.cylinders[0].law, "torsion_spring");
    // With a drive the spring's stiffness follows the stroke, and the ledger counts that as the drive's.
    let driven = format!("{text}\n[drive.boom]\nt_s = [0.0]\nrate_rad_per_s = [0.5]\n");
    let out = run(&inline(&driven).unwrap());
    assert!(out.relative_ledger_error() < 1e-8, "{:e}", out.relative_ledger_error());
}

#[test]
fn an_end_of_stroke_ends_the_run_cleanly_and_says_which() {
    // Driven out at 2 rad/s, the rod reaches its extended end (0.39 m of stroke left) after about 0.27 s.
    let text = format!("{}\n[drive.boom]\nt_s = [0.0]\nrate_rad_per_s = [2.0]\n", one_link_hydraulic(1.0, 9.81, 0.0, 0.5));
    let model = inline(&text).unwrap();
    let out = run(&model);
    let end = out.stroke_end.expect("the run ends at an end of stroke");
    assert!(end.extended && end.link == 0 && end.t_s > 0.2 && end.t_s < 0.35, "{end:?}");
    assert!(out.steps < model.steps());
    let c = out.cylinders[0].as_ref().unwrap();
    assert!((c.stroke_max_m - 0.8).abs() < 1e-9, "{}", c.stroke_max_m);
    assert!(out.relative_ledger_error() < 1e-8);
    let summary = Summary::new("stroke", &model, &out);
    assert_eq!(summary.stroke_end.as_ref().unwrap().end, "extended");
    assert!(summary.to_text(&model).contains("reached its extended end of stroke"));
    // Retracting instead, the other end.
    let out = run(&inline(&text.replace("rate_rad_per_s = [2.0]", "rate_rad_per_s = [-2.0]")).unwrap());
    assert!(!out.stroke_end.unwrap().extended);
}

#[test]
fn every_hydraulic_key_is_checked_with_its_place_and_fix() {
    let base = one_link_hydraulic(1.0, 9.81, 0.0, 0.01);
    let cases: [(&str, &str, &str, &str); 9] = [
        ("rod_m = 0.045", "rod_m = 0.08", "machine.links[0].cylinder.hydraulic.rod_m", "narrower than the bore"),
        ("closed_length_m = 1\n", "closed_length_m = 1.5\n", "machine.links[0].cylinder.hydraulic.closed_length_m", "link `boom` is 1.414"),
        ("stroke_m = 0.8", "stroke_m = 0.3", "machine.links[0].cylinder.hydraulic.stroke_m", "allow 1 to 1.3 m"),
        (
            "dead_volume_m3 = [5e-4, 5e-4]",
            "dead_volume_m3 = [-5e-4, 5e-4]",
            "machine.links[0].cylinder.hydraulic.dead_volume_m3",
            "greater than 0",
        ),
        ("bore_m = 0.08", "bore_m = nan", "machine.links[0].cylinder.hydraulic.bore_m", "finite"),
        (
            "child_point_m = [1.0, 0.0]",
            "child_point_m = [1.0, 0.0]\nstiffness_n_per_m = 1e8",
            "machine.links[0].cylinder.stiffness_n_per_m",
            "exact and linearized (Kelvin–Voigt) laws; this cylinder follows the hydraulic law",
        ),
        (
            "makeup_gain_m3_per_s_per_pa = 1e-8",
            "makeup_gain_m3_per_s_per_pa = 1e-6",
            "machine.links[0].cylinder.hydraulic.makeup_gain_m3_per_s_per_pa",
            "faster than the step",
        ),
        ("cylinder_law = \"hydraulic\"", "cylinder_law = \"exact\"", "machine.links[0].cylinder.hydraulic", "the exact law"),
        ("bore_m = 0.08", "bore_m = 0.08\nrelief_pa = [3.5e7]", "machine.links[0].cylinder.hydraulic.relief_pa", ""),
    ];
    for (from, to, key, message) in cases {
        assert!(base.contains(from), "`{from}`");
        let text = base.replacen(from, to, 1);
        let err = inline(&text).err().unwrap_or_else(|| panic!("`{to}` accepted"));
        let msg = err.to_string();
        let p = &err.problems()[0];
        assert_eq!(p.key, key, "{msg}");
        assert!(msg.contains(message), "`{message}` not in: {msg}");
        assert!(msg.contains("inline-test.toml:") && p.line_col.is_some(), "located: {msg}");
    }
    // The oil column without its table.
    let bare: String = base.split("[machine.links.cylinder.hydraulic]").next().unwrap().to_string() + "[pose]\nq_deg = [0.0]\n";
    let msg = inline(&bare).unwrap_err().to_string();
    assert!(msg.contains("needs the oil column: add [machine.links.cylinder.hydraulic]"), "{msg}");
    // Every key reaches through --set, and is checked there too.
    let path = scenes_dir().join("inline-test.toml");
    let src = koparka_scene::Source::file(&base, &path);
    let m = koparka_scene::from_source(&src, &overrides(&["machine.links[0].cylinder.hydraulic.bore_m=0.09"])).unwrap();
    assert_eq!(m.machine.hydraulic(0).unwrap().bore_m, 0.09);
    let m = koparka_scene::from_source(&src, &overrides(&["machine.links[0].cylinder.hydraulic.relief_pa=[3e7, 2e7]"])).unwrap();
    assert_eq!(m.machine.hydraulic(0).unwrap().relief_pa, Some([3e7, 2e7]));
    let err = koparka_scene::from_source(&src, &overrides(&["machine.links[0].cylinder.hydraulic.rod_m=0.1"])).unwrap_err().to_string();
    assert!(err.contains("from --set machine.links[0].cylinder.hydraulic.rod_m=0.1") && err.contains("narrower"), "{err}");
    let err = koparka_scene::from_source(&src, &overrides(&["machine.links[0].cylinder.law=linearized"])).unwrap_err().to_string();
    assert!(err.contains("Kelvin–Voigt spring and damper: give `stiffness_n_per_m`"), "{err}");
}
