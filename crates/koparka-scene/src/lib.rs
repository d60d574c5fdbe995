//! Scene files: TOML read, `_deg` keys converted, `--set` overrides applied, checked and turned into a [`Model`].

mod build;
mod error;
mod file;
mod geometry;
mod keys;
mod mesh;
pub mod summary;

use std::path::{Path, PathBuf};
use std::str::FromStr;

pub use error::{Problem, SceneError};
pub use file::DEFAULT_DT_S;
use keys::KeyPath;
use toml::{Table, Value};

use crate::summary::expect::Expect;
use koparka_model::input::{self, Limit};
use koparka_model::{Model, SceneFileData};

/// A `--set KEY=VALUE` override: VALUE is read as TOML, a bare word as a string.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    pub arg: String,
    key: KeyPath,
    value: Value,
}

impl FromStr for Override {
    type Err = String;
    fn from_str(arg: &str) -> Result<Self, String> {
        let Some((key, value)) = arg.split_once('=') else {
            return Err(format!("`{arg}` is not KEY=VALUE (for example contact.restitution=0.6)"));
        };
        let key = KeyPath::parse(key.trim())?;
        Ok(Self { arg: arg.to_string(), key, value: keys::parse_override_value(value.trim()) })
    }
}

impl Override {
    /// Whether `s` written bare after `KEY=` reads back as the string `s` (not a number, a
    /// boolean or an array).
    pub fn bare_string(s: &str) -> bool {
        s.trim() == s && keys::parse_override_value(s) == Value::String(s.to_string())
    }
}

/// The key of a `KEY=VALUE` override, trimmed.
pub fn override_key(arg: &str) -> &str {
    arg.split_once('=').map_or(arg, |(k, _)| k).trim()
}

/// An override as a label says it: `k = 0.6` for the restitution, otherwise its last key and
/// its value (`dt_s = 5e-6`).
pub fn override_label(arg: &str) -> String {
    let value = arg.split_once('=').map_or("", |(_, v)| v);
    let key = match override_key(arg) {
        "contact.restitution" => "k",
        other => other.rsplit('.').next().unwrap_or(other),
    };
    format!("{key} = {}", value.trim())
}

/// A scene's text and where it came from, for messages and for files it names.
pub struct Source<'a> {
    pub text: &'a str,
    /// The scene's path, named in messages.
    pub path: &'a Path,
    /// Where the files it names (meshes) come from.
    pub files: Files<'a>,
}

impl<'a> Source<'a> {
    /// A scene file on disk: the files it names are next to it.
    pub fn file(text: &'a str, path: &'a Path) -> Self {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
        Self { text, path, files: Files::Dir(dir) }
    }
}

/// Where a scene's files come from.
pub enum Files<'a> {
    /// A folder on disk (the scene's own).
    Dir(PathBuf),
    /// Files carried with it, by name (a recording's attachments).
    Given(&'a [SceneFileData]),
    /// Files read from the folder before, by name, and the folder for any other: a sweep's runs
    /// share their meshes instead of each reading them again.
    Read(PathBuf, &'a [SceneFileData]),
}

impl Files<'_> {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        match self {
            Files::Dir(dir) => read_beside(dir, name),
            Files::Given(files) => files
                .iter()
                .find(|f| f.name == name)
                .map(|f| f.data.clone())
                .ok_or_else(|| format!("the file `{name}` the scene names was not recorded with it")),
            Files::Read(dir, files) => match files.iter().find(|f| f.name == name) {
                Some(f) => Ok(f.data.clone()),
                None => read_beside(dir, name),
            },
        }
    }
}

/// The most a scene file may hold: far more than settings and tens of thousands of drive
/// keyframes take, and little enough to read and check at once.
pub const SCENE_LIMIT: Limit = Limit {
    what: "a scene file",
    bytes: 4 << 20,
    fix: "a scene holds settings and keyframes; put large geometry in an OBJ or STL file it names with `file`",
};

/// The most a mesh file may hold: millions of triangles, and under the limit on one record of
/// a recording, which carries each mesh whole.
pub const MESH_LIMIT: Limit = Limit {
    what: "a mesh file",
    bytes: 128 << 20,
    fix: "simplify the mesh (fewer triangles) or use a binary STL, which is smaller than OBJ",
};

/// A mesh file `name` from the scene's folder `dir`: only beside the scene or below its folder
/// (a relative path that, with every symbolic link followed, stays inside it), so that a scene
/// cannot read any file it likes and a recording carries what the folder holds. Only a regular
/// file is read: a FIFO would wait for ever for a writer when opened, a device would never end,
/// and a mesh is attached to the recording whole, so it must read the same each time.
fn read_beside(dir: &Path, name: &str) -> Result<Vec<u8>, String> {
    let relative = Path::new(name);
    if relative.has_root() || relative.is_absolute() {
        return Err(format!(
            "`{name}` is an absolute path; a mesh file is named relative to the scene, beside it or in a folder below it: \
             copy the file next to the scene and give its name"
        ));
    }
    // A scene named without a folder (`scene.toml`) has the empty path as its folder.
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let path = dir.join(relative);
    let root = dir.canonicalize().map_err(|e| format!("cannot read the scene's folder {}: {e}", dir.display()))?;
    let real = path.canonicalize().map_err(|e| format!("cannot read mesh file {}: {e}", path.display()))?;
    if !real.starts_with(&root) {
        return Err(format!(
            "`{name}` resolves to {}, outside the scene's folder {}: a mesh file must be beside the scene or below its folder \
             (symbolic links are followed); copy it there",
            real.display(),
            root.display()
        ));
    }
    // The resolved path is opened, so that a link changed after the check above cannot lead out.
    let opened = input::open_regular(&real, "a mesh file").map_err(|e| format!("cannot read mesh file {}: {e}", path.display()))?;
    input::read_opened(opened, &MESH_LIMIT).map_err(|e| format!("cannot read mesh file {}: {e}", path.display()))
}

/// Reads, checks and builds the scene at `path`.
pub fn load(path: &Path, overrides: &[Override]) -> Result<Model, SceneError> {
    from_source(&Source::file(&read(path)?, path), overrides)
}

/// A scene file's text, as a recording attaches it: no more than [`SCENE_LIMIT`], checked
/// before it is read (a pipe or a device is read to one byte past it at most).
pub fn read(path: &Path) -> Result<String, SceneError> {
    input::read_text(path, &SCENE_LIMIT).map_err(|source| SceneError::Read { path: path.to_path_buf(), source })
}

/// Checks and builds a scene from its text.
pub fn from_source(src: &Source<'_>, overrides: &[Override]) -> Result<Model, SceneError> {
    Parsed::new(src)?.model(overrides)
}

/// A scene's text read as TOML once, with its degrees converted: the models of many runs that
/// differ only in their overrides (a sweep's) are built from it without reading the text again.
pub struct Parsed<'a> {
    src: &'a Source<'a>,
    table: Table,
}

impl<'a> Parsed<'a> {
    pub fn new(src: &'a Source<'a>) -> Result<Self, SceneError> {
        let mut table: Table = toml::from_str(src.text).map_err(|e| {
            invalid(
                src,
                vec![Problem {
                    line_col: e.span().map(|s| keys::line_col(src.text, s.start)),
                    key: String::new(),
                    message: e.message().trim().to_string(),
                    set_by: None,
                }],
            )
        })?;
        keys::degrees_to_radians(&mut table, &KeyPath::default()).map_err(|(k, m)| invalid(src, vec![locate(src, &[], &k, m)]))?;
        Ok(Self { src, table })
    }

    /// The model with `overrides` applied, checked as a scene file is.
    pub fn model(&self, overrides: &[Override]) -> Result<Model, SceneError> {
        let parsed = self.scene_file(overrides)?;
        let src = self.src;
        let name = src.path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        build::build(parsed, name, &src.files)
            .map_err(|problems| invalid(src, problems.into_iter().map(|(k, m)| locate(src, overrides, &k, m)).collect()))
    }

    /// Whether `overrides` name keys the scene has, with values of the right types: the file's
    /// structure checked without building the machine (no inverse kinematics, no balance).
    pub fn check_keys(&self, overrides: &[Override]) -> Result<(), SceneError> {
        self.scene_file(overrides).map(drop)
    }

    fn scene_file(&self, overrides: &[Override]) -> Result<file::SceneFile, SceneError> {
        let src = self.src;
        let mut table = self.table.clone();
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        // Expectations are about a run's summary, not the machine: checked here, kept out of the model.
        let links = link_names(&table);
        expectations_in(src, &mut table, overrides, &links)?;
        // serde stops at the first bad value. Each one found is taken out and the rest read again,
        // so that `check` names every problem in the file at once rather than one per try; a
        // problem that taking a value out caused (the key now missing) is not the file's, and
        // ends the search, as does a problem that cannot be taken out.
        let mut problems: Vec<Problem> = Vec::new();
        while problems.len() < MAX_PROBLEMS {
            match serde_path_to_error::deserialize::<_, file::SceneFile>(Value::Table(table.clone())) {
                Ok(parsed) if problems.is_empty() => return Ok(parsed),
                Ok(_) => break,
                Err(e) => {
                    let key = serde_path(e.path());
                    let message = serde_message(e.inner().message());
                    if !problems.is_empty() && message.starts_with("missing field") {
                        break;
                    }
                    problems.push(locate(src, overrides, &key, message));
                    if key.0.is_empty() || !keys::remove(&mut table, &key) {
                        break;
                    }
                }
            }
        }
        // Said in the file's order, as an editor would walk them.
        problems.sort_by_key(|p| p.line_col.unwrap_or((usize::MAX, 0)));
        Err(invalid(src, problems))
    }

    /// The scene's `[[expect]]` entries, with `overrides` applied, each quantity checked against
    /// what a summary of this machine holds.
    pub fn expectations(&self, overrides: &[Override]) -> Result<Vec<Expect>, SceneError> {
        // Most scenes have none: then a run's setup does not copy the scene again to find out.
        if !self.table.contains_key("expect") && !overrides.iter().any(|o| o.key.0.first() == Some(&keys::Seg::Key("expect".into()))) {
            return Ok(Vec::new());
        }
        let mut table = self.table.clone();
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let links = link_names(&table);
        expectations_in(self.src, &mut table, overrides, &links)
    }

    /// Every value the scene file sets, with `overrides` applied, by its dotted key
    /// (`contact.restitution`, `machine.links[2].mass_kg`), in key order: a table's keys are
    /// opened, an array of tables by its index, any other array is one value. Keys in degrees
    /// are given as the radians they became (`pose.q_deg` as `pose.q_rad`).
    pub fn resolved(&self, overrides: &[Override]) -> Result<Vec<(String, Value)>, SceneError> {
        fn walk(prefix: &str, value: &Value, out: &mut Vec<(String, Value)>) {
            match value {
                Value::Table(t) => {
                    for (k, v) in t {
                        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                        walk(&key, v, out);
                    }
                }
                Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_table) => {
                    for (i, v) in a.iter().enumerate() {
                        walk(&format!("{prefix}[{i}]"), v, out);
                    }
                }
                other => out.push((prefix.to_string(), other.clone())),
            }
        }
        let mut table = self.table.clone();
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let mut out = Vec::new();
        walk("", &Value::Table(table), &mut out);
        Ok(out)
    }

    /// The links' names as the file gives them (`machine.links[*].name`), without building the machine.
    pub fn link_names(&self) -> Vec<String> {
        link_names(&self.table)
    }
}

/// Where the value at a dotted `key` (`axis[1].steps`) lies in a TOML `text`, as one-based line
/// and column, for messages about TOML files other than scenes (sweeps).
pub fn key_place(text: &str, key: &str) -> Option<(usize, usize)> {
    let path = KeyPath::parse(key).ok()?;
    keys::locate(text, &path).map(|s| keys::line_col(text, s.start))
}

/// The one-based line and column of a byte offset in `text`.
pub fn offset_place(text: &str, offset: usize) -> (usize, usize) {
    keys::line_col(text, offset)
}

/// The most problems one file is reported with: past that, the rest are likely one mistake's echoes.
const MAX_PROBLEMS: usize = 32;

fn invalid(src: &Source<'_>, problems: Vec<Problem>) -> SceneError {
    SceneError::Invalid { file: src.path.display().to_string(), problems }
}

fn locate(src: &Source<'_>, overrides: &[Override], key: &KeyPath, message: String) -> Problem {
    let set_by = overrides.iter().rev().find(|o| o.key.covers(key)).map(|o| o.arg.clone());
    let line_col = match set_by {
        Some(_) => None,
        None => keys::locate(src.text, key).map(|s| keys::line_col(src.text, s.start)),
    };
    Problem { line_col, key: key.to_string(), message, set_by }
}

fn link_names(table: &Table) -> Vec<String> {
    let links = table.get("machine").and_then(|m| m.get("links")).and_then(Value::as_array);
    links.map_or_else(Vec::new, |l| l.iter().map(|l| l.get("name").and_then(Value::as_str).unwrap_or("").to_string()).collect())
}

/// Takes `expect` out of `table` and reads it, each problem at its place in the file.
fn expectations_in(src: &Source<'_>, table: &mut Table, overrides: &[Override], links: &[String]) -> Result<Vec<Expect>, SceneError> {
    let Some(value) = table.remove("expect") else {
        return Ok(Vec::new());
    };
    let at = KeyPath::default().key("expect");
    let list: Vec<Expect> = serde_path_to_error::deserialize(value).map_err(|e| {
        let key = KeyPath(at.0.iter().cloned().chain(serde_path(e.path()).0).collect());
        invalid(src, vec![locate(src, overrides, &key, serde_message(e.inner().message()))])
    })?;
    let problems: Vec<Problem> = list
        .iter()
        .enumerate()
        .filter_map(|(i, x)| x.check(links).err().map(|(field, m)| locate(src, overrides, &at.index(i).key(field), m)))
        .collect();
    if problems.is_empty() { Ok(list) } else { Err(invalid(src, problems)) }
}

fn apply_override(table: &mut Table, o: &Override) -> Result<(), SceneError> {
    let mut key = o.key.clone();
    let mut value = o.value.clone();
    // `--set pose.q_deg=[...]` lands on the radians key the file's degrees became.
    if let Some(keys::Seg::Key(last)) = key.0.last_mut()
        && let Some(rad) = keys::radians_name(last)
    {
        keys::to_radians(&mut value).map_err(|()| SceneError::Override {
            arg: o.arg.clone(),
            message: format!("`{last}` is in degrees: give a number or an array of numbers"),
        })?;
        *last = rad;
    }
    keys::set(table, &key, value).map_err(|message| SceneError::Override { arg: o.arg.clone(), message })
}

fn serde_path(path: &serde_path_to_error::Path) -> KeyPath {
    use serde_path_to_error::Segment;
    KeyPath(
        path.iter()
            .filter_map(|s| match s {
                Segment::Seq { index } => Some(keys::Seg::Index(*index)),
                Segment::Map { key } => Some(keys::Seg::Key(key.clone())),
                Segment::Enum { variant } => Some(keys::Seg::Key(variant.clone())),
                Segment::Unknown => None,
            })
            .collect(),
    )
}

/// serde names fields as they are after `_deg` became `_rad`: where the unknown key was one of
/// those, say how the file spelled it.
fn serde_message(msg: &str) -> String {
    let unknown = msg.strip_prefix("unknown field `").and_then(|rest| rest.split('`').next());
    match unknown {
        Some(key) if key.contains("_rad") => format!("{msg} (the file's `{}` is read as `{key}`)", key.replacen("_rad", "_deg", 1)),
        _ => msg.to_string(),
    }
}
