//! Sweep files: base scenes, fixed overrides, axes of `--set` values, how they combine, what each run records, and the expectations every run must meet; read, checked and turned into the numbered runs.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use toml::Value;

use koparka_model::input::{self, Limit};
use koparka_scene::summary::expect::Expect;
use koparka_scene::{self as scene, Override, Problem, SceneError};

/// The most a sweep file may hold: settings and value lists, nothing large.
pub const SWEEP_LIMIT: Limit =
    Limit { what: "a sweep file", bytes: 1 << 20, fix: "a sweep names its values; give long ranges as `from`, `to`, `steps`" };

/// The most runs one sweep may have: more would be a mistake in `steps` rather than a plan.
pub const MAX_RUNS: usize = 10_000_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    title: Option<String>,
    scene: Option<String>,
    scenes: Option<Vec<String>>,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    record: Record,
    #[serde(default)]
    combine: Combine,
    #[serde(default)]
    axis: Vec<AxisSection>,
    #[serde(default)]
    expect: Vec<Expect>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisSection {
    key: String,
    values: Option<Vec<Value>>,
    from: Option<f64>,
    to: Option<f64>,
    steps: Option<i64>,
}

/// What each run leaves besides its row.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Record {
    /// Its row only.
    #[default]
    None,
    /// Its summary as JSON in `DIR/runs/`.
    Summary,
    /// Its recording and summary in `DIR/runs/`.
    Full,
}

/// How the axes make the runs.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Combine {
    /// Every combination, the last axis varying fastest.
    #[default]
    Product,
    /// The axes' n-th values together, for every n.
    Zip,
}

/// One base scene: its path as the sweep names it, where it is, its text and its hash.
pub struct SceneEntry {
    /// Its path as the sweep file gives it, from the sweep file's folder.
    pub name: String,
    /// Its title up to the first colon (`Krajewski 2012, case a`), for legends; its name if it has none.
    pub short_title: String,
    /// Where it is: the sweep file's folder joined with `name`, `..` taken out where that names
    /// the same file.
    pub path: PathBuf,
    /// Its text, as read.
    pub text: String,
    /// Its text's SHA-256, in hex.
    pub sha256: String,
}

/// One value of an axis: as the results and `--set` write it, and the override it makes.
#[derive(Clone, Debug)]
pub struct AxisValue {
    /// The value's text: its results cell, and what its `--set` gives after `KEY=`.
    pub text: String,
    /// The number, when it is one (for maps and JSON).
    pub number: Option<f64>,
    /// `None` for the `scene` axis, whose value picks the base scene.
    pub set: Option<Override>,
}

/// One axis of the sweep: a key and the values the runs give it.
#[derive(Clone, Debug)]
pub struct Axis {
    /// The `--set` key, or `scene`.
    pub key: String,
    /// Its values, in order.
    pub values: Vec<AxisValue>,
}

impl Axis {
    /// Whether it is the `scene` axis, whose values pick the base scene rather than set a key.
    pub fn is_scene(&self) -> bool {
        self.values.first().is_some_and(|v| v.set.is_none())
    }

    /// Whether every value is a number (so the axis can be drawn along).
    pub fn numeric(&self) -> bool {
        self.values.iter().all(|v| v.number.is_some())
    }
}

/// A sweep ready to run.
pub struct Plan {
    /// The sweep file's path, as given.
    pub path: PathBuf,
    /// Its text, as read.
    pub text: String,
    /// Its text's SHA-256, in hex: a journal or a shard of another sweep file is refused by it.
    pub sha256: String,
    /// Its `title`, or the file's stem.
    pub title: String,
    /// The base scenes, in the sweep file's order.
    pub scenes: Vec<SceneEntry>,
    /// The fixed overrides (`set`), which every run takes before its axes'.
    pub sets: Vec<Override>,
    /// What each run leaves besides its row.
    pub record: Record,
    /// How the axes make the runs.
    pub combine: Combine,
    /// The axes: `scene` first where the sweep gives `scenes`, then its `[[axis]]` tables in order.
    pub axes: Vec<Axis>,
    /// The sweep's own expectations (`[[expect]]`), checked on every run beside its scene's.
    pub expect: Vec<Expect>,
    /// How many runs: the product of the axes' lengths, or under `zip` their common length; 1
    /// without axes.
    pub runs: usize,
    /// The links' names of the first scene: the results' per-link columns.
    pub links: Vec<String>,
    /// Whether the first scene's cylinders (with the sweep's `set`) include oil columns
    /// (docs/model.md §9): the results then have their pressure and relief columns too.
    pub hydraulic: bool,
}

/// One run: its number and the index of its value on each axis.
pub struct RunPoint {
    /// The run's number, from 0.
    pub run: usize,
    /// The index of its value on each axis, in [`Plan::axes`] order.
    pub at: Vec<usize>,
}

/// Whether the TOML file at `path` is a sweep (it names base scenes and describes no machine),
/// for `koparka check`, which takes scenes and sweeps alike.
pub fn is_sweep(path: &Path) -> bool {
    let Ok(bytes) = input::read(path, &SWEEP_LIMIT) else { return false };
    let Ok(table) = std::str::from_utf8(&bytes).map(toml::from_str::<toml::Table>) else { return false };
    table.is_ok_and(|t| (t.contains_key("scene") || t.contains_key("scenes")) && !t.contains_key("machine"))
}

/// The SHA-256 of `bytes`, as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

impl Plan {
    /// Reads and checks the sweep at `path`: every problem at its place in the file, with the fix.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let bytes = input::read(path, &SWEEP_LIMIT).map_err(|source| SceneError::Read { path: path.to_path_buf(), source })?;
        let text = String::from_utf8(bytes).map_err(|_| SceneError::Read {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, "a sweep file must be text (UTF-8)"),
        })?;
        Self::from_text(path, text)
    }

    fn from_text(path: &Path, text: String) -> Result<Self, SceneError> {
        let file_name = path.display().to_string();
        let at =
            |key: &str, message: String| Problem { line_col: scene::key_place(&text, key), key: key.to_string(), message, set_by: None };
        let invalid = |problems: Vec<Problem>| SceneError::Invalid { file: file_name.clone(), problems };
        let table: toml::Table = toml::from_str(&text).map_err(|e| {
            invalid(vec![Problem {
                line_col: e.span().map(|s| scene::offset_place(&text, s.start)),
                key: String::new(),
                message: e.message().trim().to_string(),
                set_by: None,
            }])
        })?;
        let file: SweepFile = serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let key = if key == "." { String::new() } else { key };
            invalid(vec![at(&key, e.inner().message().to_string())])
        })?;
        let mut problems = Vec::new();
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let names: Vec<(String, String)> = match (&file.scene, &file.scenes) {
            (Some(s), None) => vec![("scene".into(), s.clone())],
            (None, Some(list)) if !list.is_empty() => list.iter().enumerate().map(|(i, s)| (format!("scenes[{i}]"), s.clone())).collect(),
            (None, Some(_)) => return Err(invalid(vec![at("scenes", "names no scene: give at least one scene file".into())])),
            (Some(_), Some(_)) => {
                return Err(invalid(vec![at("scenes", "give `scene = \"FILE\"` or `scenes = [\"FILE\", …]`, not both".into())]));
            }
            (None, None) => {
                return Err(invalid(vec![Problem {
                    line_col: None,
                    key: String::new(),
                    message:
                        "names no base scene: give `scene = \"FILE\"` (a path from the sweep file's folder) or `scenes = [\"FILE\", …]`"
                            .into(),
                    set_by: None,
                }]));
            }
        };
        let mut scenes = Vec::new();
        for (key, name) in &names {
            let p = tidy(&dir.join(name));
            match scene::read(&p) {
                Ok(t) => {
                    let title = toml::from_str::<toml::Table>(&t).ok().and_then(|t| t.get("title")?.as_str().map(str::to_string));
                    let short = title.as_deref().and_then(|t| t.split(':').next()).map(str::trim).filter(|t| !t.is_empty());
                    let short_title = short.map_or_else(|| name.clone(), str::to_string);
                    scenes.push(SceneEntry { name: name.clone(), short_title, sha256: sha256_hex(t.as_bytes()), path: p, text: t })
                }
                Err(e) => problems.push(at(key, format!("{e}: give a scene file's path from the sweep file's folder"))),
            }
        }
        let mut sets = Vec::new();
        for (i, s) in file.set.iter().enumerate() {
            match s.parse::<Override>() {
                Ok(o) => sets.push(o),
                Err(e) => problems.push(at(&format!("set[{i}]"), e)),
            }
        }
        let mut axes = Vec::new();
        if scenes.len() > 1 || file.scenes.is_some() {
            let values = scenes.iter().map(|s| AxisValue { text: s.name.clone(), number: None, set: None }).collect();
            axes.push(Axis { key: "scene".into(), values });
        }
        for (i, a) in file.axis.iter().enumerate() {
            if axes.iter().any(|x| x.key == a.key) {
                problems.push(at(&format!("axis[{i}].key"), format!("`{}` is already an axis: give each key one axis", a.key)));
                continue;
            }
            match axis(a) {
                Ok(values) => axes.push(Axis { key: a.key.clone(), values }),
                Err((field, m)) => problems.push(at(&format!("axis[{i}]{field}"), m)),
            }
        }
        if !problems.is_empty() {
            return Err(invalid(problems));
        }
        let lengths: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
        let runs = match file.combine {
            Combine::Product => lengths.iter().try_fold(1usize, |n, &l| n.checked_mul(l).filter(|&n| n <= MAX_RUNS)),
            Combine::Zip => match lengths.first() {
                Some(&n) if lengths.iter().all(|&l| l == n) => Some(n),
                Some(_) => {
                    let said: Vec<String> = axes.iter().map(|a| format!("`{}` {}", a.key, a.values.len())).collect();
                    return Err(invalid(vec![at(
                        "combine",
                        format!("zipped axes must have as many values each; these have {}", said.join(", ")),
                    )]));
                }
                None => Some(1),
            },
        };
        let Some(runs) = runs else {
            return Err(invalid(vec![at("axis", format!("makes more than {MAX_RUNS} runs: fewer values or steps"))]));
        };
        // Each value is tried on each base scene's structure now, so that a key the scene lacks
        // or a value of the wrong type is a problem of the sweep file, not a column of errors.
        let sources: Vec<scene::Source> = scenes.iter().map(|s| scene::Source::file(&s.text, &s.path)).collect();
        let mut links = Vec::new();
        let mut hydraulic = false;
        let mut expect_links: Vec<Vec<String>> = Vec::new();
        for (si, src) in sources.iter().enumerate() {
            let parsed = match scene::Parsed::new(src) {
                Ok(p) => p,
                Err(e) => {
                    problems.push(at(&names[si].0, format!("the scene does not load: {e}")));
                    continue;
                }
            };
            if let Err(e) = parsed.check_keys(&sets) {
                problems.push(at("set", format!("does not fit {}: {e}", scenes[si].name)));
                continue;
            }
            for (ai, a) in file.axis.iter().enumerate() {
                let axis_index = axes.iter().position(|x| x.key == a.key).unwrap_or(0);
                for (vi, v) in axes[axis_index].values.iter().enumerate() {
                    let Some(o) = &v.set else { continue };
                    let with: Vec<Override> = sets.iter().cloned().chain([o.clone()]).collect();
                    if let Err(e) = parsed.check_keys(&with) {
                        let field = if a.values.is_some() { format!("axis[{ai}].values[{vi}]") } else { format!("axis[{ai}].key") };
                        problems.push(at(&field, format!("`{}` does not fit {}: {e}", o.arg, scenes[si].name)));
                        break;
                    }
                }
            }
            let names = parsed.link_names();
            if si == 0 {
                links = names.clone();
                hydraulic = parsed.model(&sets).is_ok_and(|m| m.machine.any_hydraulic());
            } else if names != links {
                problems.push(at(
                    &format!("scenes[{si}]"),
                    format!(
                        "its links ({}) differ from the first scene's ({}): the results have one column per link, so the scenes of a sweep share their links",
                        names.join(", "),
                        links.join(", ")
                    ),
                ));
            }
            expect_links.push(names);
        }
        for (i, x) in file.expect.iter().enumerate() {
            if let Some(Err((field, m))) = expect_links.first().map(|l| x.check(l)) {
                problems.push(at(&format!("expect[{i}].{field}"), m));
            }
        }
        if !problems.is_empty() {
            return Err(invalid(problems));
        }
        let title = file.title.clone().unwrap_or_else(|| path.file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned()));
        Ok(Self {
            path: path.to_path_buf(),
            sha256: sha256_hex(text.as_bytes()),
            text,
            title,
            scenes,
            sets,
            record: file.record,
            combine: file.combine,
            axes,
            expect: file.expect,
            runs,
            links,
            hydraulic,
        })
    }

    /// Run `run`'s value index on each axis.
    pub fn point(&self, run: usize) -> RunPoint {
        let at = match self.combine {
            Combine::Zip => vec![run; self.axes.len()],
            Combine::Product => {
                let mut rest = run;
                let mut at = vec![0; self.axes.len()];
                for (i, a) in self.axes.iter().enumerate().rev() {
                    let n = a.values.len().max(1);
                    at[i] = rest % n;
                    rest /= n;
                }
                at
            }
        };
        RunPoint { run, at }
    }

    /// The base scene of a run.
    pub fn scene_of(&self, p: &RunPoint) -> usize {
        self.axes.iter().zip(&p.at).find(|(a, _)| a.is_scene()).map_or(0, |(_, &i)| i)
    }

    /// Every override of a run: the sweep's `set`, then one per axis.
    pub fn overrides(&self, p: &RunPoint) -> Vec<Override> {
        let axis_sets = self.axes.iter().zip(&p.at).filter_map(|(a, &i)| a.values.get(i).and_then(|v| v.set.clone()));
        self.sets.iter().cloned().chain(axis_sets).collect()
    }
}

/// An axis's values, or the field that is wrong (`.values`, `.steps`, …) and why.
fn axis(a: &AxisSection) -> Result<Vec<AxisValue>, (String, String)> {
    if a.key == "scene" {
        return Err((".key".into(), "`scene` is the axis `scenes = [...]` makes: give the base scenes there".into()));
    }
    format!("{}=0", a.key).parse::<Override>().map_err(|e| (".key".to_string(), format!("{e}: give a `--set` key")))?;
    let values: Vec<Value> = match (&a.values, a.from, a.to, a.steps) {
        (Some(v), None, None, None) if v.is_empty() => return Err((".values".into(), "is empty: give at least one value".into())),
        (Some(v), None, None, None) => v.clone(),
        (None, Some(from), Some(to), Some(steps)) => {
            if !(from.is_finite() && to.is_finite()) {
                return Err((".from".into(), "`from` and `to` must be finite numbers".into()));
            }
            if !(1..=MAX_RUNS as i64).contains(&steps) || (steps == 1 && from != to) {
                return Err((
                    ".steps".into(),
                    format!("is {steps}: give the number of values from `from` to `to`, both included (2 or more)"),
                ));
            }
            let n = steps as usize;
            (0..n).map(|i| Value::Float(if i + 1 == n { to } else { from + (to - from) * i as f64 / (n - 1).max(1) as f64 })).collect()
        }
        _ => {
            return Err((
                String::new(),
                "give `values = [...]`, or all of `from`, `to` and `steps` (steps values, both ends included), and not both".into(),
            ));
        }
    };
    values
        .into_iter()
        .enumerate()
        .map(|(i, v)| {
            let text = value_text(&v);
            let set = format!("{}={text}", a.key).parse::<Override>().map_err(|e| (format!(".values[{i}]"), e))?;
            let number = match v {
                Value::Float(x) => Some(x),
                Value::Integer(n) => Some(n as f64),
                _ => None,
            };
            Ok(AxisValue { text, number, set: Some(set) })
        })
        .collect()
}

/// A value as a `--set` takes it and a results cell shows it: numbers so that they read back to
/// the same double, a string bare when `--set` reads it back as that string.
pub fn value_text(v: &Value) -> String {
    match v {
        Value::Float(x) => format!("{x:?}"),
        Value::String(s) if scene::Override::bare_string(s) => s.clone(),
        other => other.to_string(),
    }
}

/// `sweeps/../scenes/a.toml` as `scenes/a.toml`, for messages and the remake command, when the
/// two name the same file (a folder that is a link would make them differ; then it is kept).
fn tidy(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    if koparka_record::output::same_file(&out, path) { out } else { path.to_path_buf() }
}

/// Runs `0..runs` that shard `index` of `count` does: every `count`-th from `index`.
pub fn shard_runs(runs: usize, index: usize, count: usize) -> impl Iterator<Item = usize> {
    (index..runs).step_by(count.max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan, SceneError> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps");
        Plan::from_text(&dir.join("test.toml"), text.to_string())
    }

    #[test]
    fn the_last_axis_varies_fastest_and_ranges_include_both_ends() {
        let p = plan(
            "scene = \"../scenes/krajewski2012_case_a.toml\"\n[[axis]]\nkey = \"contact.restitution\"\nfrom = 0\nto = 1\nsteps = 3\n[[axis]]\nkey = \"contact.strikes\"\nvalues = [\"first\", \"all\"]\n",
        )
        .unwrap();
        assert_eq!(p.runs, 6);
        let texts: Vec<&str> = p.axes[0].values.iter().map(|v| v.text.as_str()).collect();
        assert_eq!(texts, ["0.0", "0.5", "1.0"]);
        assert_eq!(p.point(1).at, [0, 1]);
        assert_eq!(p.point(2).at, [1, 0]);
        let sets: Vec<String> = p.overrides(&p.point(5)).iter().map(|o| o.arg.clone()).collect();
        assert_eq!(sets, ["contact.restitution=1.0", "contact.strikes=all"]);
        assert_eq!(shard_runs(10, 1, 4).collect::<Vec<_>>(), [1, 5, 9]);
    }

    #[test]
    fn problems_name_their_place_and_the_fix() {
        let e =
            plan("scene = \"../scenes/krajewski2012_case_a.toml\"\n[[axis]]\nkey = \"contact.restitution\"\nfrom = 0\nto = 1\nsteps = 0\n")
                .err()
                .unwrap()
                .to_string();
        assert!(e.contains("test.toml:6:9: `axis[0].steps`: is 0"), "{e}");
        let e = plan("scene = \"../scenes/krajewski2012_case_a.toml\"\n[[axis]]\nkey = \"contact.restitutio\"\nvalues = [0.5]\n")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("`axis[0].values[0]`") && e.contains("unknown field `restitutio`"), "{e}");
        let e = plan("scene = \"nowhere.toml\"\n").err().unwrap().to_string();
        assert!(e.contains("test.toml:1:9: `scene`") && e.contains("nowhere.toml"), "{e}");
        let e = plan("scene = \"../scenes/krajewski2012_case_a.toml\"\nrecord = \"some\"\n").err().unwrap().to_string();
        assert!(e.contains("`record`") && e.contains("none"), "{e}");
    }
}
