//! `labels.json`: which class list, templates and text model a map's labels came from, written
//! by the labeler beside the map so that `core3d eval semseg` can say what it scored.

use super::write_atomically;
use core3d_api::OperatorError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const LABELS_JSON: &str = "labels.json";

/// The class prompts a labeler named objects with.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelRecord {
    /// The class list file as the graph gave it; `None`: the shipped ScanNet200 list.
    pub classes_file: Option<String>,
    pub classes: Vec<String>,
    pub templates: Vec<String>,
    /// The text model's manifest name.
    pub model: String,
}

impl LabelRecord {
    /// One line for reports: "98 classes from FILE, template(s) ..., model M".
    pub fn describe(&self) -> String {
        let source = self
            .classes_file
            .as_deref()
            .unwrap_or("the shipped ScanNet200 list");
        let templates = match self.templates.as_slice() {
            [one] => format!("template {one:?}"),
            many => format!("{} templates", many.len()),
        };
        format!(
            "{} classes from {source}, {templates}, text model `{}`",
            self.classes.len(),
            self.model
        )
    }
}

/// Writes `record` as `dir/labels.json`.
pub fn write_label_record(dir: &Path, record: &LabelRecord) -> Result<(), OperatorError> {
    std::fs::create_dir_all(dir).map_err(|e| OperatorError::write(dir, e))?;
    write_atomically(&dir.join(LABELS_JSON), |w| {
        serde_json::to_writer_pretty(&mut *w, record).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Removes `dir/labels.json` if there is one.
pub fn remove_label_record(dir: &Path) -> Result<(), OperatorError> {
    let path = dir.join(LABELS_JSON);
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(OperatorError::write(&path, e)),
        _ => Ok(()),
    }
}

/// The record beside the map in `map_dir` (or in its parent, for a map written to a subdir);
/// `Ok(None)` when there is none (a map labelled by another labeler, or an older run).
pub fn read_label_record(map_dir: &Path) -> Result<Option<(PathBuf, LabelRecord)>, OperatorError> {
    let candidates = [Some(map_dir), map_dir.parent()];
    for dir in candidates.into_iter().flatten() {
        let path = dir.join(LABELS_JSON);
        if !path.is_file() {
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(|e| OperatorError::file(&path, e))?;
        let record = serde_json::from_str(&text)
            .map_err(|e| OperatorError::file(&path, format!("malformed labels.json: {e}")))?;
        return Ok(Some((path, record)));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> LabelRecord {
        LabelRecord {
            classes_file: Some("graphs/classes/replica.txt".into()),
            classes: vec!["chair".into(), "table".into()],
            templates: vec!["a photo of {}.".into()],
            model: "clip-tiny".into(),
        }
    }

    #[test]
    fn a_record_comes_back_from_its_folder_and_from_a_subdir() {
        let dir = tempfile::tempdir().unwrap();
        write_label_record(dir.path(), &record()).unwrap();
        let (path, read) = read_label_record(dir.path()).unwrap().unwrap();
        assert_eq!(read, record());
        assert_eq!(path, dir.path().join(LABELS_JSON));
        let subdir = dir.path().join("map");
        std::fs::create_dir(&subdir).unwrap();
        assert_eq!(read_label_record(&subdir).unwrap().unwrap().1, record());
    }

    #[test]
    fn a_removed_record_is_gone_and_removing_none_is_fine() {
        let dir = tempfile::tempdir().unwrap();
        write_label_record(dir.path(), &record()).unwrap();
        remove_label_record(dir.path()).unwrap();
        assert_eq!(read_label_record(dir.path()).unwrap(), None);
        remove_label_record(dir.path()).unwrap();
    }

    #[test]
    fn no_record_is_none_and_a_malformed_one_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(read_label_record(dir.path()).unwrap(), None);
        std::fs::write(dir.path().join(LABELS_JSON), "{").unwrap();
        let error = read_label_record(dir.path()).unwrap_err().to_string();
        assert!(
            error.contains("labels.json") && error.contains("malformed"),
            "{error}"
        );
    }

    #[test]
    fn the_description_names_the_list_templates_and_model() {
        assert_eq!(
            record().describe(),
            "2 classes from graphs/classes/replica.txt, template \"a photo of {}.\", text model `clip-tiny`"
        );
        let shipped = LabelRecord {
            classes_file: None,
            templates: vec!["a {}".into(), "the {}".into()],
            ..record()
        };
        assert!(shipped
            .describe()
            .contains("the shipped ScanNet200 list, 2 templates"));
    }
}
