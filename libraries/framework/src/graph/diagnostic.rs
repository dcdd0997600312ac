use std::fmt;
use std::path::PathBuf;

/// A problem found while checking a graph: where, the node at fault (if one), the message.
pub(crate) type Problem = (Location, Option<String>, String);

/// A place in a graph file; line and column are 1-based, 0 when unknown.
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Location {
    pub line: u64,
    pub column: u64,
}

impl Location {
    pub fn from_saphyr(location: &serde_saphyr::Location) -> Self {
        Self {
            line: location.line(),
            column: location.column(),
        }
    }
}

/// One problem found in a graph, naming the file, the place and the node.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub file: PathBuf,
    pub location: Location,
    pub node: Option<String>,
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.location.line > 0 {
            write!(f, ":{}:{}", self.location.line, self.location.column)?;
        }
        write!(f, ": ")?;
        if let Some(node) = &self.node {
            write!(f, "node `{node}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

/// A graph that cannot run, with every problem found.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error("cannot read graph file {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}", render(.0))]
    Invalid(Vec<Diagnostic>),
}

fn render(diagnostics: &[Diagnostic]) -> String {
    let mut text = format!(
        "graph has {} problem{}:",
        diagnostics.len(),
        if diagnostics.len() == 1 { "" } else { "s" }
    );
    for diagnostic in diagnostics {
        text.push_str("\n  ");
        text.push_str(&diagnostic.to_string());
    }
    text
}

impl GraphError {
    pub fn diagnostics(&self) -> &[Diagnostic] {
        match self {
            GraphError::Invalid(diagnostics) => diagnostics,
            GraphError::Read { .. } => &[],
        }
    }
}
