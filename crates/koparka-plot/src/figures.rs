//! `koparka paper-figures`: the first paper's three cases at k = 0.6, 0.8, 1.0 drawn as its Figures 4–12, the second paper's kick on the stabilizers as its Figures 4–21 (and on tyres, where it tips), and an index that sets docs/model.md §7's, §8's and §10's findings beside what these runs show.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate as plot;
use crate::series::Quantity;
use crate::{Choice, PlotRun};
use koparka_model::units::{fixed, signed};
use koparka_record::{RecordInfo, Recording};
use koparka_scene::{self as scene, Override, Source};
use koparka_sim::NoObserver;
use koparka_sim::{PHASE_POST_IMPACT, PHASE_PRE_IMPACT, StateRecord};

/// The paper's scenes, compiled in so that the command works from any folder.
/// The second paper's experiment on its stabilizers (docs/model.md §8), and the same on tyres.
const KICK: &str = include_str!("../../../scenes/vujic2017_kick.toml");
const TIPPING: &str = include_str!("../../../scenes/wheeled_tipping.toml");
/// Every damper of the kick's machine off: the supports' (either kind) and the three cylinders'.
const UNDAMPED: [&str; 5] = [
    "machine.undercarriage.tyres.damping_n_s_per_m=0",
    "machine.undercarriage.stabilizers.damping_n_s_per_m=0",
    "machine.links.0.cylinder.damping_n_s_per_m=0",
    "machine.links.1.cylinder.damping_n_s_per_m=0",
    "machine.links.2.cylinder.damping_n_s_per_m=0",
];
/// The kick's runs are at most this long (the scenes' own 3 s).
const KICK_MAX_S: f64 = 3.0;
/// The kick recorded every 100 µs: 1000 points over the paper's 0.1 s.
const KICK_INTERVAL: &str = "recording.interval_s=1e-4";

const CASES: [(&str, &str); 3] = [
    ("a", include_str!("../../../scenes/krajewski2012_case_a.toml")),
    ("b", include_str!("../../../scenes/krajewski2012_case_b.toml")),
    ("c", include_str!("../../../scenes/krajewski2012_case_c.toml")),
];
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
    pub recordings: Vec<PathBuf>,
    pub figures: Vec<PathBuf>,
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
    let kick_one = |&kick: &Kick| -> anyhow::Result<KickRun> {
        let (scene, text) = kick.scene();
        let scene_path = PathBuf::from(scene);
        let mut sets = vec![KICK_INTERVAL.to_string()];
        if kick == Kick::Undamped {
            sets.extend(UNDAMPED.iter().map(|s| s.to_string()));
        }
        if let Some(d) = duration_s {
            sets.push(format!("simulation.duration_s={}", d.min(KICK_MAX_S)));
        }
        let parsed: Vec<Override> = sets.iter().map(|s| s.parse::<Override>()).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
        let model = scene::from_source(&Source::file(text, &scene_path), &parsed)?;
        let path = out.join("recordings").join(kick.recording());
        let info = RecordInfo { scene_path, scene_text: text.to_string(), overrides: sets.clone() };
        let output = koparka_record::run_recorded(&model, &info, &path, &mut NoObserver, None)
            .with_context(|| format!("running the kick ({})", kick.recording()))?;
        let rec = Recording::open(&path)?;
        Ok(KickRun { kick, run: PlotRun::from_recording(&rec)?, recording: path, sets, output })
    };
    let (runs, kicks) = rayon::join(
        || jobs.par_iter().map(run_one).collect::<anyhow::Result<Vec<CaseRun>>>(),
        || Kick::ALL.par_iter().map(kick_one).collect::<anyhow::Result<Vec<KickRun>>>(),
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
    for k in &kicks {
        let rel = k.recording.strip_prefix(out).unwrap_or(&k.recording);
        let args: Vec<String> = k.sets.iter().map(|s| format!("--set {s}")).collect();
        let _ = writeln!(index, "- `{}`: `koparka run {} {}`", rel.display(), k.kick.scene().0, args.join(" "));
    }
    let index_path = out.join("index.md");
    koparka_record::output::write_file(&index_path, &[], index.as_bytes())?;
    let mut recordings: Vec<PathBuf> = runs.into_iter().map(|r| r.recording).collect();
    recordings.extend(kicks.into_iter().map(|k| k.recording));
    Ok(Written { recordings, figures, index: index_path })
}

/// The second paper's runs: the kick on its stabilizers, damped and undamped, and the same kick on tyres.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kick {
    Damped,
    Undamped,
    Tyres,
}

impl Kick {
    const ALL: [Kick; 3] = [Kick::Damped, Kick::Undamped, Kick::Tyres];

    fn scene(self) -> (&'static str, &'static str) {
        match self {
            Kick::Damped | Kick::Undamped => ("scenes/vujic2017_kick.toml", KICK),
            Kick::Tyres => ("scenes/wheeled_tipping.toml", TIPPING),
        }
    }

    fn recording(self) -> &'static str {
        match self {
            Kick::Damped => "vujic2017_kick.mcap",
            Kick::Undamped => "vujic2017_kick_undamped.mcap",
            Kick::Tyres => "wheeled_tipping.mcap",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Kick::Damped => "on its stabilizers, damped",
            Kick::Undamped => "on its stabilizers, undamped",
            Kick::Tyres => "on tyres, damped",
        }
    }
}

/// One of the second paper's runs, recorded and read back.
struct KickRun {
    kick: Kick,
    run: PlotRun,
    recording: PathBuf,
    sets: Vec<String>,
    output: koparka_sim::RunOutput,
}

/// One recorded state of the kick: `(t, q, q̇, q̈)`, every coordinate.
type Row = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

/// A quantity whose largest deviation from its static value is below this share of the largest
/// of its kind (every coordinate's value, rate or acceleration) does not move: what is left is
/// round-off, which a plot would scale up into smooth curves with every tick "0.0".
const DOES_NOT_MOVE: f64 = 1e-9;

/// Vujić (2017)'s Figs. 4–21 from the kick on the stabilizers, damped and undamped: each
/// coordinate's deviation from the static balance, its rate and its acceleration (from the
/// equations of motion at each recorded state), over the paper's 0.1 s and over the whole run;
/// the smallest stability margin of all three runs; and what the ledger and the margins say of
/// the paper's growing motion.
fn kick_figures(out: &Path, kicks: &[KickRun], size: (u32, u32)) -> anyhow::Result<(String, Vec<PathBuf>)> {
    let mut s = String::new();
    let mut figures = Vec::new();
    let _ = writeln!(s, "# Vujić et al. (2017)'s Figures 4–21, remade\n");
    let _ = writeln!(
        s,
        "The second paper's experiment (docs/model.md §8, `scenes/vujic2017_kick.toml`): the wheeled machine on its stabilizers (3.0 × 3.6 m) at swing 90° about a slew ring 0.35 m ahead of O1, held at case a's impact working angles, kicked at the boom with a deflection rate of 0.5 rad/s after a static start. Each figure draws one generalized coordinate — the undercarriage's heave, roll and pitch, then the links' joint angles — as its deviation from the static balance (the static value in the caption), its rate, or its acceleration (the equations of motion evaluated at each recorded state), for the machine as it is (damped) and with every damper set to zero (undamped). A quantity that does not move is said to be identically 0 rather than plotted. First over the paper's 0.1 s, then over the whole run. `koparka modes scenes/vujic2017_kick.toml` gives the frequencies these curves ring at.\n"
    );
    let figured: Vec<&KickRun> = kicks.iter().filter(|k| k.kick != Kick::Tyres).collect();
    let names = figured.first().map(|k| k.run.model.machine.coordinate_names()).unwrap_or_default();
    let units = |j: usize| if j == 0 { ("mm", 1e3, "m") } else { ("mrad", 1e3, "rad") };
    // (t, q, q̇, q̈) per recorded state of each run, every coordinate.
    let mut series: Vec<Vec<Row>> = Vec::new();
    for k in &figured {
        let mut rows = Vec::with_capacity(k.run.states.len());
        for st in k.run.states.iter().filter(|st| st.phase == koparka_sim::PHASE_STEP) {
            let (q, qd) = (st.coordinates(), st.coordinate_rates());
            let qdd = koparka_sim::accelerations(&k.run.model, st.t_s, &q, &qd)?;
            rows.push((st.t_s, q, qd, qdd));
        }
        series.push(rows);
    }
    // The static balance: every run starts there (the kick sets rates, not positions).
    let statics: Vec<f64> = series.first().and_then(|r| r.first()).map(|r| r.1.clone()).unwrap_or_default();
    let pick = |row: &Row, what: usize, j: usize| match what {
        0 => row.1[j] - statics.get(j).copied().unwrap_or(0.0),
        1 => row.2[j],
        _ => row.3[j],
    };
    let whats = ["value", "rate", "acceleration"];
    for (span, window) in [("0.1 s", Some((0.0, 0.1))), ("the whole run", None)] {
        let _ = writeln!(s, "## Over {span}\n");
        let within = |r: &Row| window.is_none_or(|(_, b): (f64, f64)| r.0 <= b);
        // The largest deviation of each kind, over every coordinate, in SI units.
        let peak =
            |what: usize, j: usize| series.iter().flatten().filter(|r| within(r)).map(|r| pick(r, what, j).abs()).fold(0.0, f64::max);
        let largest: Vec<f64> = (0..3).map(|w| (0..names.len()).map(|j| peak(w, j)).fold(0.0, f64::max)).collect();
        let mut fig = 4;
        for (j, name) in names.iter().enumerate() {
            let (unit, scale, si) = units(j);
            for (w, what) in whats.iter().enumerate() {
                let suffix = ["", "/s", "/s²"][w];
                let tag = if window.is_some() { "0.1s" } else { "full" };
                let title = format!("Vujić 2017, Fig. {fig} — {name}, {what}, over {span}");
                let p = peak(w, j);
                if !(p > DOES_NOT_MOVE * largest[w]) {
                    let _ = writeln!(
                        s,
                        "### Fig. {fig} — {name}, {what}\n\nIdentically 0: it does not move (its largest deviation from the static balance is {p:.1e} {si}{suffix}, round-off, against {:.1e} of the coordinate that moves most).\n",
                        largest[w]
                    );
                    fig += 1;
                    continue;
                }
                let caption = match w {
                    0 => format!("deviation from its static value {} {unit}", signed(statics.get(j).copied().unwrap_or(0.0) * scale, 3)),
                    _ => "0 at the static balance".to_string(),
                };
                let figure = plot::Figure {
                    title: format!("{title} ({caption})"),
                    x_label: "time after the kick t [s]".into(),
                    y_label: format!("{name}{} [{unit}{suffix}]", if w == 0 { " − static" } else { [" ", " rate", " acceleration"][w] }),
                    series: series
                        .iter()
                        .zip(&figured)
                        .map(|(rows, k)| plot::Series {
                            label: k.kick.label().to_string(),
                            points: rows.iter().filter(|r| within(r)).map(|r| [r.0, pick(r, w, j) * scale]).collect(),
                            impacts_s: Vec::new(),
                        })
                        .collect(),
                    x_range: window,
                };
                let drawn = plot::draw(&figure, size.0, size.1)?;
                let file = format!("vujic_fig{fig:02}_{name}_{what}_{tag}.png");
                plot::save(&drawn, &out.join(&file), &[])?;
                let _ = writeln!(s, "### Fig. {fig} — {name}, {what}\n\n{caption}.\n\n![Fig. {fig}]({file})\n");
                figures.push(out.join(file));
                fig += 1;
            }
        }
    }
    // The smallest margin to tipping over time, every run (docs/model.md §10).
    let margin = plot::Figure {
        title: "The mass centre's smallest margin to a tipping line (docs/model.md §10); below 0 it has tipped".into(),
        x_label: "time after the kick t [s]".into(),
        y_label: "smallest stability margin [m]".into(),
        series: kicks
            .iter()
            .map(|k| plot::Series {
                label: k.kick.label().to_string(),
                points: k
                    .run
                    .states
                    .iter()
                    .filter(|st| st.phase == koparka_sim::PHASE_STEP && st.stability_margin_m.len() == 4)
                    .map(|st| [st.t_s, st.stability_margin_m.iter().copied().fold(f64::INFINITY, f64::min)])
                    .collect(),
                impacts_s: Vec::new(),
            })
            .collect(),
        x_range: None,
    };
    let drawn = plot::draw(&margin, size.0, size.1)?;
    let file = "vujic_stability_margin.png";
    plot::save(&drawn, &out.join(file), &[])?;
    figures.push(out.join(file));
    let _ = writeln!(s, "## Does the motion decay, ring or tip?\n");
    let _ = writeln!(
        s,
        "The paper reports amplitudes that grow within 0.1 s and calls the system unstable. A passive machine cannot gain energy: with damping, the energy in the motion about the static balance (kinetic + elastic + gravity, measured from the static balance) can only fall, unless the mass centre moves out over a tipping line and gravity feeds the motion (docs/model.md §8, §10). The energy ledger (§5) and the stability margins (§10) say which it is, for each run:\n"
    );
    for k in kicks {
        let _ = writeln!(s, "{}", verdict(k));
    }
    let _ = writeln!(s, "\n![The smallest stability margin]({file})\n");
    Ok((s, figures))
}

/// What a kick does, in numbers: whether it decays, rings or tips.
fn verdict(k: &KickRun) -> String {
    let states: Vec<&StateRecord> = k.run.states.iter().filter(|st| st.phase == koparka_sim::PHASE_STEP).collect();
    let (Some(first), Some(last)) = (states.first(), states.last()) else {
        return format!("- *{}*: no state recorded.", k.kick.label());
    };
    let potential = |st: &StateRecord| st.gravity_j + st.spring_j + st.support_spring_j;
    // The energy in the motion about the static balance: the run starts there, at rest but for the kick.
    let about = |st: &StateRecord| st.kinetic_j + potential(st) - potential(first);
    let kick = first.kinetic_j.max(f64::MIN_POSITIVE);
    let at = |t: f64| states.iter().rfind(|st| st.t_s <= t + 1e-12).map_or(f64::NAN, |st| about(st) / kick);
    let end = last.t_s;
    // A share to three figures, however small: "0.00 %" would hide what is left.
    let percent = |x: f64| if x.abs() >= 1e-3 || x == 0.0 { format!("{:.1} %", 100.0 * x) } else { format!("{:.2e} %", 100.0 * x) };
    let out = &k.output;
    let st = out.stability.as_ref();
    let margins = st.map_or(String::new(), |st| {
        format!(
            "the mass centre's smallest margin to a tipping line is {} m ({}) at t = {:.3} s, against {} m at rest",
            signed(st.min_margin_m, 3),
            st.min_line,
            st.min_at_s,
            signed(st.start_margins_m.iter().copied().fold(f64::INFINITY, f64::min), 3)
        )
    });
    let (word, how) = match st.and_then(|st| st.tipped) {
        Some((t, line)) => {
            let tipping = states.iter().rfind(|st| st.t_s <= t + 1e-12).map_or(f64::NAN, |st| st.kinetic_j);
            let grows = if last.kinetic_j > tipping { ", gravity feeding it as the machine falls over that line" } else { "" };
            (
                "tips",
                format!(
                    "the mass centre leaves the support polygon over its {line} line at t = {t:.3} s, its kinetic energy {:.2} kJ there and {:.2} kJ at t = {end} s{grows}",
                    tipping / 1e3,
                    last.kinetic_j / 1e3
                ),
            )
        }
        None if at(end) < 0.05 => (
            "decays",
            format!(
                "{} of the kick's energy is still in the motion at t = 0.1 s and {} at t = {end} s: the cylinders' dampers took {:.1} kJ and the supports {:.1} kJ",
                percent(at(0.1)),
                percent(at(end)),
                last.damper_loss_j / 1e3,
                last.support_loss_j / 1e3
            ),
        ),
        None => (
            "rings",
            format!(
                "{:.4} % of the kick's energy is still in the motion at t = {end} s (lost: {} J in the dampers, {} J in the supports)",
                100.0 * at(end),
                fixed(last.damper_loss_j, 1),
                fixed(last.support_loss_j, 1)
            ),
        ),
    };
    format!(
        "- *{}*: **{word}**. The kick puts {:.2} kJ into the machine; {how}; {margins}. The ledger's total stays within {:.1e} of the energy in play.",
        k.kick.label(),
        kick / 1e3,
        out.relative_ledger_error()
    )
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
