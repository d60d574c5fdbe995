//! Scene errors: each problem names the file, line and column, the key, and what would be valid.

use std::fmt;
use std::path::PathBuf;

/// One thing wrong with a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// One-based line and column in the file, when the key is in it.
    pub line_col: Option<(usize, usize)>,
    /// The dotted key, empty for the file as a whole.
    pub key: String,
    pub message: String,
    /// The `--set KEY=VALUE` argument the key came from, if any.
    pub set_by: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}", Report { file, problems })]
    Invalid { file: String, problems: Vec<Problem> },
    #[error("--set {arg}: {message}")]
    Override { arg: String, message: String },
}

impl SceneError {
    /// The problems found, for tests and tools that want them one by one.
    pub fn problems(&self) -> &[Problem] {
        match self {
            SceneError::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }
}

struct Report<'a> {
    file: &'a str,
    problems: &'a [Problem],
}

impl fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.problems.len();
        if n > 1 {
            writeln!(f, "{}: {n} problems", self.file)?;
        }
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}", self.file)?;
            if let Some((line, col)) = p.line_col {
                write!(f, ":{line}:{col}")?;
            }
            if !p.key.is_empty() {
                write!(f, ": `{}`", p.key)?;
            }
            if let Some(arg) = &p.set_by {
                write!(f, " (from --set {arg})")?;
            }
            write!(f, ": {}", p.message)?;
        }
        Ok(())
    }
}
