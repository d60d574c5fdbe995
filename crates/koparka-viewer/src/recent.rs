//! Recently opened files, newest first, kept in `$XDG_CONFIG_HOME/koparka/recent` (or `~/.config/koparka/recent`).

use std::path::{Path, PathBuf};

const KEEP: usize = 12;

/// Where the list is kept for this user.
pub fn default_file() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("koparka").join("recent"))
}

/// The list, without files that are gone; empty when there is none or it cannot be read.
pub fn load(file: Option<&Path>) -> Vec<PathBuf> {
    let Some(text) = file.and_then(|f| std::fs::read_to_string(f).ok()) else {
        return Vec::new();
    };
    text.lines().filter(|l| !l.is_empty()).map(PathBuf::from).filter(|p| p.exists()).take(KEEP).collect()
}

/// Puts `path` first and saves the list; a list that cannot be saved is only not remembered.
pub fn add(file: Option<&Path>, path: &Path) -> Vec<PathBuf> {
    let path = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let mut list = load(file);
    list.retain(|p| p != &path);
    list.insert(0, path);
    list.truncate(KEEP);
    if let Some(f) = file {
        let text: String = list.iter().map(|p| format!("{}\n", p.display())).collect();
        let _ = f.parent().map(std::fs::create_dir_all);
        let _ = std::fs::write(f, text);
    }
    list
}
