//! Scene files: TOML read, `_deg` keys converted, `--set` overrides applied, checked and turned into a [`Model`].

mod build;
mod error;
mod file;
mod geometry;
mod keys;
mod mesh;

use std::path::{Path, PathBuf};
use std::str::FromStr;

pub use error::{Problem, SceneError};
pub use file::DEFAULT_DT_S;
use keys::KeyPath;
use toml::{Table, Value};

use crate::model::input::{self, Limit};
use crate::model::{Model, SceneFileData};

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
    let file_name = src.path.display().to_string();
    let invalid = |problems: Vec<Problem>| SceneError::Invalid { file: file_name.clone(), problems };
    let mut table: Table = toml::from_str(src.text).map_err(|e| {
        invalid(vec![Problem {
            line_col: e.span().map(|s| keys::line_col(src.text, s.start)),
            key: String::new(),
            message: e.message().trim().to_string(),
            set_by: None,
        }])
    })?;
    let locate = |key: &KeyPath, message: String| -> Problem {
        let set_by = overrides.iter().rev().find(|o| o.key.covers(key)).map(|o| o.arg.clone());
        let line_col = match set_by {
            Some(_) => None,
            None => keys::locate(src.text, key).map(|s| keys::line_col(src.text, s.start)),
        };
        Problem { line_col, key: key.to_string(), message, set_by }
    };
    keys::degrees_to_radians(&mut table, &KeyPath::default()).map_err(|(k, m)| invalid(vec![locate(&k, m)]))?;
    for o in overrides {
        apply_override(&mut table, o)?;
    }
    let parsed: file::SceneFile = serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
        let key = serde_path(e.path());
        invalid(vec![locate(&key, serde_message(e.inner().message()))])
    })?;
    let name = src.path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
    build::build(parsed, name, &src.files).map_err(|problems| invalid(problems.into_iter().map(|(k, m)| locate(&k, m)).collect()))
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
