//! `koparka paper-figures`: the paper's three cases at k = 0.6, 0.8, 1.0, recorded, drawn as its Figures 4–12, and an index that sets MODEL.md §7's findings beside what these runs show.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::plot::{self, Choice, PlotRun};
use crate::record::{RecordInfo, Recording};
use crate::scene::{self, Override, Source};
use crate::series::Quantity;
use crate::sim::NoObserver;
use crate::sim::{PHASE_POST_IMPACT, PHASE_PRE_IMPACT, StateRecord};

/// The paper's scenes, compiled in so that the command works from any folder.
const CASES: [(&str, &str); 3] = [
    ("a", include_str!("../scenes/krajewski2012_case_a.toml")),
    ("b", include_str!("../scenes/krajewski2012_case_b.toml")),
    ("c", include_str!("../scenes/krajewski2012_case_c.toml")),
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
            crate::model::units::number(d)
        );
    }
    crate::record::output::out_dir(out)?;
    crate::record::output::out_dir(&out.join("recordings"))?;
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
        crate::record::run_recorded(&model, &info, &path, &mut NoObserver, None)
            .with_context(|| format!("running case {case} at k = {k}"))?;
        let rec = Recording::open(&path)?;
        Ok(CaseRun { case, k, run: PlotRun::from_recording(&rec)?, recording: path, scene: scene_path, sets })
    };
    use rayon::prelude::*;
    let runs: Vec<CaseRun> = jobs.par_iter().map(run_one).collect::<anyhow::Result<_>>()?;
    let mut figures = Vec::new();
    let mut index = String::new();
    let _ = writeln!(index, "# The paper's Figures 4–12, remade\n");
    let _ = writeln!(
        index,
        "Deflection rates φ̇ (MODEL.md §2) of the bucket, arm and boom after the impact, for restitution k = 0.6, 0.8 and 1.0, in Krajewski (2012)'s three cases (MODEL.md §7), drawn from the recordings in `recordings/` by `koparka paper-figures`. Time runs from the impact; the dashed line marks it.\n"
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
    let _ = writeln!(index, "## How these were made\n");
    for r in &runs {
        let rel = r.recording.strip_prefix(out).unwrap_or(&r.recording);
        let args: Vec<String> = r.sets.iter().map(|s| format!("--set {s}")).collect();
        let _ = writeln!(index, "- `{}`: `koparka run {} {}`", rel.display(), r.scene.display(), args.join(" "));
    }
    let index_path = out.join("index.md");
    crate::record::output::write_file(&index_path, &[], index.as_bytes())?;
    Ok(Written { recordings: runs.into_iter().map(|r| r.recording).collect(), figures, index: index_path })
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

/// MODEL.md §7's findings, each with what these runs show.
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
