//! Class lists for zero-shot labels and the semantic weight w_s.

use crate::error::ModelError;
use core3d_api::{ParamDocs, ParamProblem};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The prompt template of the class texts unless a node sets its own.
pub const DEFAULT_TEMPLATE: &str = "a photo of a {}";

/// The class list and its prompt template, flattened into the params of every kind that embeds
/// class texts (the crop embedders' w_s, the labeler's labels).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct ClassPrompts {
    /// class list file, one name per line (empty: the shipped ScanNet200 list); a per-scene
    /// list goes here
    pub classes: String,
    /// prompt template for each class, `{}` standing for the class name
    pub template: String,
    /// a prompt ensemble instead of `template` (e.g. OvSeg's 14 ViLD templates): each class's
    /// text embedding is the L2-normalised mean of its unit embeddings under every template;
    /// empty: `template` alone
    pub templates: Vec<String>,
}

impl Default for ClassPrompts {
    fn default() -> Self {
        Self {
            classes: String::new(),
            template: DEFAULT_TEMPLATE.to_string(),
            templates: Vec::new(),
        }
    }
}

impl ClassPrompts {
    pub fn check(&self, problems: &mut Vec<ParamProblem>) {
        if !self.template.contains("{}") {
            problems.push(ParamProblem::new(
                "template",
                "the template needs a {} for the class name",
            ));
        }
        if let Some(bad) = self.templates.iter().find(|t| !t.contains("{}")) {
            problems.push(ParamProblem::new(
                "templates",
                format!("template `{bad}` needs a {{}} for the class name"),
            ));
        }
    }

    /// The templates in use: `templates`, else `template` alone.
    pub fn in_use(&self) -> Vec<&str> {
        if self.templates.is_empty() {
            vec![self.template.as_str()]
        } else {
            self.templates.iter().map(String::as_str).collect()
        }
    }
}

/// The ScanNet200 class names, the default indoor list (the paper's appendix uses a list of
/// about 200 indoor classes for w_s).
pub const SCANNET200: &str = include_str!("../classes/scannet200.txt");

/// Class names from a file's text: one per line, `#` comments and blank lines skipped.
pub fn parse_classes(text: &str) -> Vec<String> {
    text.lines()
        .map(str::trim)
        .filter(|line| !line.is_empty() && !line.starts_with('#'))
        .map(str::to_string)
        .collect()
}

/// The list in `file`, or the shipped ScanNet200 list when `file` is empty.
pub fn load_classes(file: &str) -> Result<Vec<String>, ModelError> {
    let classes = if file.is_empty() {
        parse_classes(SCANNET200)
    } else {
        let text = std::fs::read_to_string(Path::new(file))
            .map_err(|e| ModelError::io(file, format!("cannot read the class list (`classes`; a crop embedder's follows the labeler's): {e}")))?;
        parse_classes(&text)
    };
    if classes.is_empty() {
        return Err(ModelError::io(
            file,
            "the class list holds no class name (one per line)",
        ));
    }
    Ok(classes)
}

/// `template` with `{}` replaced by `class`.
pub fn prompt(template: &str, class: &str) -> String {
    template.replacen("{}", class, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_template_without_a_place_for_the_class_is_a_problem_naming_it() {
        let mut problems = Vec::new();
        ClassPrompts::default().check(&mut problems);
        assert!(problems.is_empty());
        let no_slot = ClassPrompts {
            template: "a photo".into(),
            ..ClassPrompts::default()
        };
        no_slot.check(&mut problems);
        assert_eq!(problems.len(), 1);
        assert_eq!(problems[0].param.as_deref(), Some("template"));
        assert_eq!(prompt("a photo of a {}.", "chair"), "a photo of a chair.");
        let ensemble = ClassPrompts {
            templates: vec!["a {} here".into(), "no slot".into()],
            ..ClassPrompts::default()
        };
        let mut problems = Vec::new();
        ensemble.check(&mut problems);
        assert_eq!(problems[0].param.as_deref(), Some("templates"));
        assert_eq!(ensemble.in_use(), vec!["a {} here", "no slot"]);
        assert_eq!(ClassPrompts::default().in_use(), vec![DEFAULT_TEMPLATE]);
    }

    #[test]
    fn shipped_list_has_the_200_scannet_classes() {
        let classes = load_classes("").unwrap();
        assert_eq!(classes.len(), 200);
        assert_eq!(classes[0], "wall");
        assert!(classes.contains(&"trash can".to_string()));
    }

    #[test]
    fn file_list_skips_comments_and_blanks() {
        assert_eq!(
            parse_classes("# x\nchair\n\n  table \n"),
            vec!["chair", "table"]
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.txt");
        std::fs::write(&path, "# nothing\n").unwrap();
        let error = load_classes(path.to_str().unwrap()).unwrap_err();
        assert!(
            error.to_string().contains("empty.txt") && error.to_string().contains("no class"),
            "{error}"
        );
        assert!(load_classes("/no/such/classes.txt")
            .unwrap_err()
            .to_string()
            .contains("/no/such/classes.txt"));
    }

    #[test]
    fn prompt_fills_the_template() {
        assert_eq!(prompt("a photo of a {}", "chair"), "a photo of a chair");
        assert_eq!(prompt("{}", "x"), "x");
    }
}
