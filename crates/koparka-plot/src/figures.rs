//! `koparka paper-figures`: the first paper's three cases at k = 0.6, 0.8, 1.0 drawn as its Figures 4–12, the second paper's kick as its Figures 4–21, and an index that sets docs/model.md §7's and §8's findings beside what these runs show.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate as plot;
use crate::series::Quantity;
use crate::{Choice, PlotRun};
use koparka_record::{RecordInfo, Recording};
use koparka_scene::{self as scene, Override, Source};
use koparka_sim::NoObserver;
use koparka_sim::{PHASE_POST_IMPACT, PHASE_PRE_IMPACT, StateRecord};

/// The paper's scenes, compiled in so that the command works from any folder.
/// The second paper's experiment (docs/model.md §8).
const KICK: &str = include_str!("../../../scenes/vujic2017_kick.toml");
/// Every damper of the kick's machine off: the tyres' and the three cylinders'.
const UNDAMPED: [&str; 4] = [
    "machine.undercarriage.tyres.damping_n_s_per_m=0",
    "machine.links.0.cylinder.damping_n_s_per_m=0",
    "machine.links.1.cylinder.damping_n_s_per_m=0",
    "machine.links.2.cylinder.damping_n_s_per_m=0",
];
/// The kick recorded every 100 µs: 1000 points over the paper's 0.1 s.
const KICK_INTERVAL: &str = "recording.interval_s=1e-4";

const CASES: [(&str, &str); 3] = [
    ("a", include_str!("../../../scenes/krajewski2012_case_a.toml")),
    ("b", include_str!("../../../scenes/krajewski2012_case_b.toml")),
    ("c", include_str!("../../../scenes/krajewski2012_case_c.toml")),
];
/// The restitutions `k` each case is run at, the paper's three.
pub const RESTITUTIONS: [f64; 3] = [0.6, 0.8, 1.0];
/// The paper's figure order within a case: bucket, arm, boom ("extension arm").
const JOINTS: [&str; 3] = ["bucket", "arm", "boom"];
/// Recorded every 50 µs: 600 points over the paper's 30 ms window; both impact states are always kept.
const INTERVAL: &str = "recording.interval_s=5e-5";

/// One of the nine runs.
struct CaseRun {
    case: &'static str,
    k: f64,
    run: PlotRun,
    recording: PathBuf,
    scene: PathBuf,
    sets: Vec<String>,
}

/// The longest `--duration` taken: 1e9 steps of the cases' 1e-5 s, the most a scene may ask for.
const MAX_DURATION_S: f64 = 1e4;

/// What was written.
pub struct Written {
    /// Every recording made, in `<out>/recordings/`: the nine cases' in order, then the kick's,
    /// damped and undamped.
    pub recordings: Vec<PathBuf>,
    /// Every figure drawn (PNG, in `out`), in the index's order.
    pub figures: Vec<PathBuf>,
    /// `<out>/index.md`: the figures with the findings beside them, and the command that makes
    /// each run again.
    pub index: PathBuf,
}

/// Runs the nine cases into `<out>/recordings/`, draws the nine figures and the index into `out`.
/// `duration_s` shortens every run (the figures' window shrinks with it).
pub fn make(out: &Path, duration_s: Option<f64>, window_s: f64, size: (u32, u32)) -> anyhow::Result<Written> {
    use anyhow::Context;
    if let Some(d) = duration_s
        && !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S)
    {
        anyhow::bail!(
            "--duration {}: give the runs' length in seconds, more than 0 and at most {MAX_DURATION_S}",
            koparka_model::units::number(d)
        );
    }
    koparka_record::output::out_dir(out)?;
    koparka_record::output::out_dir(&out.join("recordings"))?;
    // The nine runs on every core: each writes its own file, and the results come back in the
    // order of the jobs, so the figures and the index are the same whatever the cores.
    let jobs: Vec<(&'static str, &'static str, f64)> =
        CASES.iter().flat_map(|&(case, text)| RESTITUTIONS.map(|k| (case, text, k))).collect();
    let run_one = |&(case, text, k): &(&'static str, &'static str, f64)| -> anyhow::Result<CaseRun> {
        let scene_path = PathBuf::from(format!("scenes/krajewski2012_case_{case}.toml"));
        let mut sets = vec![format!("contact.restitution={k}"), INTERVAL.to_string()];
        if let Some(d) = duration_s {
            sets.push(format!("simulation.duration_s={d}"));
        }
        let parsed: Vec<Override> = sets.iter().map(|s| s.parse::<Override>()).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
        let model = scene::from_source(&Source::file(text, &scene_path), &parsed)?;
        let path = out.join("recordings").join(format!("case_{case}_k{k}.mcap"));
        let info = RecordInfo { scene_path: scene_path.clone(), scene_text: text.to_string(), overrides: sets.clone() };
        koparka_record::run_recorded(&model, &info, &path, &mut NoObserver, None)
            .with_context(|| format!("running case {case} at k = {k}"))?;
        let rec = Recording::open(&path)?;
        Ok(CaseRun { case, k, run: PlotRun::from_recording(&rec)?, recording: path, scene: scene_path, sets })
    };
    use rayon::prelude::*;
    let kick_one = |undamped: bool| -> anyhow::Result<(PlotRun, PathBuf, Vec<String>, f64)> {
        let scene_path = PathBuf::from("scenes/vujic2017_kick.toml");
        let mut sets = vec![KICK_INTERVAL.to_string()];
        if undamped {
            sets.extend(UNDAMPED.iter().map(|s| s.to_string()));
        }
        if let Some(d) = duration_s {
            sets.push(format!("simulation.duration_s={}", d.min(1.0)));
        }
        let parsed: Vec<Override> = sets.iter().map(|s| s.parse::<Override>()).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
        let model = scene::from_source(&Source::file(KICK, &scene_path), &parsed)?;
        let name = if undamped { "vujic2017_kick_undamped.mcap" } else { "vujic2017_kick.mcap" };
        let path = out.join("recordings").join(name);
        let info = RecordInfo { scene_path, scene_text: KICK.to_string(), overrides: sets.clone() };
        let output = koparka_record::run_recorded(&model, &info, &path, &mut NoObserver, None)
            .with_context(|| format!("running the kick ({name})"))?;
        let rec = Recording::open(&path)?;
        Ok((PlotRun::from_recording(&rec)?, path, sets, output.relative_ledger_error()))
    };
    let (runs, kicks) = rayon::join(
        || jobs.par_iter().map(run_one).collect::<anyhow::Result<Vec<CaseRun>>>(),
        || [false, true].par_iter().map(|&u| kick_one(u)).collect::<anyhow::Result<Vec<_>>>(),
    );
    let (runs, kicks) = (runs?, kicks?);
    let mut figures = Vec::new();
    let mut index = String::new();
    let _ = writeln!(index, "# Krajewski (2012)'s Figures 4–12, remade\n");
    let _ = writeln!(
        index,
        "Deflection rates φ̇ (docs/model.md §2) of the bucket, arm and boom after the impact, for restitution k = 0.6, 0.8 and 1.0, in Krajewski (2012)'s three cases (docs/model.md §7), drawn from the recordings in `recordings/` by `koparka paper-figures`. Time runs from the impact; the dashed line marks it.\n"
    );
    let mut fig = 4;
    for (case, _) in CASES {
        let _ = writeln!(index, "## Case {case}\n");
        for joint in JOINTS {
            let these: Vec<PlotRun> = runs.iter().filter(|r| r.case == case).map(|r| r.run.clone()).collect();
            let end = these.iter().filter_map(|r| Some(r.states.last()?.t_s - r.impacts_s.first()?)).fold(f64::INFINITY, f64::min);
            let choice = Choice {
                quantity: Quantity::PhiDot,
                joint: Some(joint.to_string()),
                from_impact: true,
                window_s: Some(window_s.min(end).max(1e-4)),
                title: Some(format!("Fig. {fig} — case {case}, {joint}")),
            };
            let figure = plot::figure(&these, &choice)?;
            let drawn = plot::draw(&figure, size.0, size.1)?;
            let name = format!("fig{fig:02}_case_{case}_{joint}.png");
            plot::save(&drawn, &out.join(&name), &[])?;
            let _ = writeln!(index, "### Fig. {fig} — case {case}, {joint}\n\n![Fig. {fig}]({name})\n");
            figures.push(out.join(name));
            fig += 1;
        }
        let _ = writeln!(index, "{}", findings_of_case(case, &runs));
    }
    let _ = writeln!(index, "## Against the paper\n\n{}", comparison(&runs));
    let (section, kick_figures) = kick_figures(out, &kicks, size)?;
    figures.extend(kick_figures);
    let _ = writeln!(index, "{section}");
    let _ = writeln!(index, "## How these were made\n");
    for r in &runs {
        let rel = r.recording.strip_prefix(out).unwrap_or(&r.recording);
        let args: Vec<String> = r.sets.iter().map(|s| format!("--set {s}")).collect();
        let _ = writeln!(index, "- `{}`: `koparka run {} {}`", rel.display(), r.scene.display(), args.join(" "));
    }
    for (_, path, sets, _) in &kicks {
        let rel = path.strip_prefix(out).unwrap_or(path);
        let args: Vec<String> = sets.iter().map(|s| format!("--set {s}")).collect();
        let _ = writeln!(index, "- `{}`: `koparka run scenes/vujic2017_kick.toml {}`", rel.display(), args.join(" "));
    }
    let index_path = out.join("index.md");
    koparka_record::output::write_file(&index_path, &[], index.as_bytes())?;
    let mut recordings: Vec<PathBuf> = runs.into_iter().map(|r| r.recording).collect();
    recordings.extend(kicks.into_iter().map(|k| k.1));
    Ok(Written { recordings, figures, index: index_path })
}

/// One recorded state of the kick: `(t, q, q̇, q̈)`, every coordinate.
type Row = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

/// Vujić (2017)'s Figs. 4–21 from the kick, damped and undamped: each coordinate, its rate and
/// its acceleration (from the equations of motion at each recorded state), over the paper's
/// 0.1 s and over the whole run; and what the ledger says of the paper's growing motion.
fn kick_figures(out: &Path, kicks: &[(PlotRun, PathBuf, Vec<String>, f64)], size: (u32, u32)) -> anyhow::Result<(String, Vec<PathBuf>)> {
    let mut s = String::new();
    let mut figures = Vec::new();
    let _ = writeln!(s, "# Vujić et al. (2017)'s Figures 4–21, remade\n");
    let _ = writeln!(
        s,
        "The second paper's experiment (docs/model.md §8, `scenes/vujic2017_kick.toml`): the wheeled machine on tyres at swing 90°, held at case a's impact working angles, kicked at the boom with a deflection rate of 0.5 rad/s after a static start on the tyres. Each figure draws one generalized coordinate — the undercarriage's heave, roll and pitch, then the links' joint angles — its rate, or its acceleration (the equations of motion evaluated at each recorded state), for the machine as it is (damped) and with every damper set to zero (undamped). First over the paper's 0.1 s, then over the whole run.\n"
    );
    let names = kicks.first().map(|k| k.0.model.machine.coordinate_names()).unwrap_or_default();
    let units = |j: usize| if j == 0 { ("mm", 1e3) } else { ("mrad", 1e3) };
    // (t, q, q̇, q̈) per recorded state of each run, every coordinate.
    let mut series: Vec<Vec<Row>> = Vec::new();
    for (run, ..) in kicks {
        let mut rows = Vec::with_capacity(run.states.len());
        for st in run.states.iter().filter(|st| st.phase == koparka_sim::PHASE_STEP) {
            let (q, qd) = (st.coordinates(), st.coordinate_rates());
            let qdd = koparka_sim::accelerations(&run.model, st.t_s, &q, &qd, (&st.cylinder_p_cap_pa, &st.cylinder_p_rod_pa))?;
            rows.push((st.t_s, q, qd, qdd));
        }
        series.push(rows);
    }
    let label = ["damped", "undamped"];
    for (span, window) in [("0.1 s", Some((0.0, 0.1))), ("the whole run", None)] {
        let _ = writeln!(s, "## Over {span}\n");
        let mut fig = 4;
        for (j, name) in names.iter().enumerate() {
            let (unit, scale) = units(j);
            for (what, y_label) in [
                ("value", format!("{name} [{unit}]")),
                ("rate", format!("{name} rate [{unit}/s]")),
                ("acceleration", format!("{name} acceleration [{unit}/s²]")),
            ] {
                let pick = |row: &Row| match what {
                    "value" => row.1[j],
                    "rate" => row.2[j],
                    _ => row.3[j],
                };
                let figure = plot::Figure {
                    title: format!("Vujić 2017, Fig. {fig} — {name}, {what}, over {span}"),
                    x_label: "time after the kick t [s]".into(),
                    y_label,
                    series: series
                        .iter()
                        .zip(label)
                        .map(|(rows, l)| plot::Series {
                            label: l.to_string(),
                            points: rows.iter().filter(|r| window.is_none_or(|(_, b)| r.0 <= b)).map(|r| [r.0, pick(r) * scale]).collect(),
                            impacts_s: Vec::new(),
                        })
                        .collect(),
                    x_range: window,
                };
                let drawn = plot::draw(&figure, size.0, size.1)?;
                let tag = if window.is_some() { "0.1s" } else { "full" };
                let file = format!("vujic_fig{fig:02}_{name}_{what}_{tag}.png");
                plot::save(&drawn, &out.join(&file), &[])?;
                let _ = writeln!(s, "### Fig. {fig} — {name}, {what}\n\n![Fig. {fig}]({file})\n");
                figures.push(out.join(file));
                fig += 1;
            }
        }
    }
    let _ = writeln!(s, "## Does the motion grow?\n");
    let energy = |r: &PlotRun, at: f64| {
        r.states.iter().rfind(|st| st.t_s <= at + 1e-12).map(|st| st.kinetic_j + st.spring_j + st.support_spring_j + st.gravity_j)
    };
    if let [(damped, _, _, e_d), (_, _, _, e_u)] = kicks {
        let end = damped.states.last().map_or(0.0, |st| st.t_s);
        let first = energy(damped, 0.0).unwrap_or(0.0);
        let amplitude = |r: &PlotRun, from: f64, to: f64| {
            r.states.iter().filter(|st| st.t_s >= from && st.t_s <= to).map(|st| st.kinetic_j).fold(0.0, f64::max)
        };
        let _ = writeln!(
            s,
            "The paper reports amplitudes that grow within 0.1 s and calls the system unstable. A passive machine cannot gain energy, and the energy ledger (docs/model.md §5) shows which it is here:\n"
        );
        let _ = writeln!(
            s,
            "- *Damped*: the machine's energy (kinetic + gravity + springs, tyres' included) falls by {:.1} J in the first 0.1 s and by {:.1} J over the {end} s run: the cylinders' dampers take {:.1} J and the tyres {:.1} J. The largest kinetic energy in the first 0.1 s is {:.1} J, in the last tenth of the run {:.1} J. The ledger's total stays within {e_d:.1e} of the energy in play.",
            first - energy(damped, 0.1).unwrap_or(f64::NAN),
            first - energy(damped, end).unwrap_or(f64::NAN),
            damped.states.last().map_or(0.0, |st| st.damper_loss_j),
            damped.states.last().map_or(0.0, |st| st.support_loss_j),
            amplitude(damped, 0.0, 0.1),
            amplitude(damped, 0.9 * end, end)
        );
        let _ = writeln!(
            s,
            "- *Undamped* (every damper set to zero): nothing is lost and nothing can grow; the ledger's total stays constant to {e_u:.1e} relative over the run (the aim: within 1e-8). What looks like growth in a coordinate is energy moving between the undercarriage and the linkage, and the wheels lifting and landing, not energy gained.",
        );
    }
    Ok((s, figures))
}

/// φ̇ of link `j` just before and just after the first impact.
fn jump(states: &[StateRecord], j: usize) -> Option<(f64, f64)> {
    let pre = states.iter().find(|s| s.phase == PHASE_PRE_IMPACT)?;
    let post = states.iter().find(|s| s.phase == PHASE_POST_IMPACT && s.t_s == pre.t_s)?;
    Some((*pre.phidot_rad_per_s.get(j)?, *post.phidot_rad_per_s.get(j)?))
}

/// How long after the first impact link `j`'s φ̇ stays above 5 % of its largest magnitude after it.
fn dies_out_s(r: &PlotRun, j: usize) -> Option<f64> {
    let t0 = *r.impacts_s.first()?;
    let after: Vec<(f64, f64)> =
        r.states.iter().filter(|s| s.t_s >= t0).filter_map(|s| Some((s.t_s - t0, *s.phidot_rad_per_s.get(j)?))).collect();
    let peak = after.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
    let last = after.iter().rev().find(|p| p.1.abs() > 0.05 * peak)?;
    // Not died out if it is still above 5 % at the end of the run.
    (last.0 < after.last()?.0).then_some(last.0)
}

fn link(r: &PlotRun, name: &str) -> Option<usize> {
    r.model.machine.links.iter().position(|l| l.name == name)
}

fn findings_of_case(case: &str, runs: &[CaseRun]) -> String {
    let mut s = String::from(
        "| k | joint | φ̇ before [rad/s] | φ̇ after [rad/s] | jump [rad/s] | jump / (1 + k) | within 5 % of its peak after |\n|---|---|---|---|---|---|---|\n",
    );
    for CaseRun { k, run: r, .. } in runs.iter().filter(|r| r.case == case) {
        for joint in JOINTS {
            let Some(j) = link(r, joint) else { continue };
            let Some((a, b)) = jump(&r.states, j) else {
                continue;
            };
            let settle = dies_out_s(r, j).map_or("not within the run".to_string(), |t| format!("{:.1} ms", t * 1e3));
            let _ = writeln!(s, "| {k} | {joint} | {a:+.4} | {b:+.4} | {:+.4} | {:+.4} | {settle} |", b - a, (b - a) / (1.0 + k));
        }
    }
    s
}

/// docs/model.md §7's findings, each with what these runs show.
fn comparison(runs: &[CaseRun]) -> String {
    let get = |case: &str, k: f64| runs.iter().find(|r| r.case == case && r.k == k).map(|r| &r.run);
    let jump_of = |case: &str, k: f64, joint: &str| -> Option<f64> {
        let r = get(case, k)?;
        let (a, b) = jump(&r.states, link(r, joint)?)?;
        Some(b - a)
    };
    let mut s = String::new();
    let fmt = |v: Option<f64>| v.map_or("(no value)".to_string(), |v| format!("{v:+.4} rad/s"));
    // 1. The bucket's response dies out within about 0.03 s in cases a and b.
    let settle = |case: &str| get(case, 0.8).and_then(|r| dies_out_s(r, link(r, "bucket")?));
    let ms = |v: Option<f64>| v.map_or("not within the run".to_string(), |t| format!("{:.1} ms", t * 1e3));
    let _ = writeln!(
        s,
        "- *The bucket's deflection rate jumps and dies out within about 0.03 s in cases a and b.* Here, at k = 0.8, the bucket's φ̇ is within 5 % of its peak after {} (case a) and {} (case b).",
        ms(settle("a")),
        ms(settle("b"))
    );
    // 2. Cases a and b give the same bucket response.
    let (ja, jb) = (jump_of("a", 0.8, "bucket"), jump_of("b", 0.8, "bucket"));
    let _ = writeln!(
        s,
        "- *Cases a and b give the same bucket response.* The bucket's jump at k = 0.8: {} in case a, {} in case b.",
        fmt(ja),
        fmt(jb)
    );
    // 3. Case c: smaller bucket, larger arm velocities.
    let _ = writeln!(
        s,
        "- *Case c gives smaller bucket and larger arm velocities.* Jumps at k = 0.8 — bucket: {} (c) against {} (a); arm: {} (c) against {} (a).",
        fmt(jump_of("c", 0.8, "bucket")),
        fmt(ja),
        fmt(jump_of("c", 0.8, "arm")),
        fmt(jump_of("a", 0.8, "arm"))
    );
    // 4. Every jump grows with k as 1 + k.
    let mut spread = 0.0f64;
    for (case, _) in CASES {
        for joint in JOINTS {
            let per: Vec<f64> = RESTITUTIONS.iter().filter_map(|&k| Some(jump_of(case, k, joint)? / (1.0 + k))).collect();
            if let (Some(lo), Some(hi)) = (per.iter().copied().reduce(f64::min), per.iter().copied().reduce(f64::max))
                && hi.abs() > 1e-9
            {
                spread = spread.max((hi - lo).abs() / hi.abs());
            }
        }
    }
    let _ = writeln!(
        s,
        "- *Every jump grows with k, as 1 + k.* Across all cases and joints, jump / (1 + k) varies by at most {:.2e} of itself between k = 0.6, 0.8 and 1.0.",
        spread
    );
    s
}
