//! Operator parameters: a serde struct per operator, checked field by field so that every
//! problem names its param.

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

/// An operator's params struct. Implementors derive `Serialize`, `Deserialize`, `Default` and
/// [`ParamDocs`](crate::ParamDocs) with `#[serde(default)]`; `Default` holds the paper's values.
/// Unknown names are rejected by [`parse_params`], which compares them with the defaults, so
/// groups shared by several kinds can be `#[serde(flatten)]`ed in (serde's
/// `deny_unknown_fields` does not work with `flatten`).
pub trait Params: Serialize + DeserializeOwned + Default + ParamDocs + 'static {
    /// Value checks that the types alone do not express (ranges, required fields).
    fn check(&self) -> Vec<ParamProblem> {
        Vec::new()
    }
}

/// One problem with a node's params.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamProblem {
    /// The param at fault, when there is one.
    pub param: Option<String>,
    pub message: String,
}

impl ParamProblem {
    pub fn new(param: &str, message: impl Into<String>) -> Self {
        Self {
            param: Some(param.to_string()),
            message: message.into(),
        }
    }
}

/// The documentation of a params struct's fields, one line each: `(name, doc)`, in declaration
/// order. Derived (`#[derive(ParamDocs)]`) from the fields' doc comments; a flattened field
/// contributes its own type's docs. A param without a doc comment does not compile:
///
/// ```compile_fail
/// #[derive(core3d_api::ParamDocs)]
/// struct Undocumented {
///     radius: f32,
/// }
/// ```
///
/// ```
/// #[derive(core3d_api::ParamDocs)]
/// struct Documented {
///     /// neighbourhood radius (m)
///     radius: f32,
/// }
/// ```
pub trait ParamDocs {
    fn param_docs(docs: &mut Vec<(&'static str, &'static str)>);
}

/// Adds a problem unless `value` is a finite number above 0 (NaN fails).
pub fn require_positive(problems: &mut Vec<ParamProblem>, name: &str, value: f64) {
    if !value.is_finite() || value <= 0.0 {
        problems.push(ParamProblem::new(name, format!("{name} must be positive")));
    }
}

/// Adds a problem unless `value` is a finite number at or above 0 (NaN fails).
pub fn require_non_negative(problems: &mut Vec<ParamProblem>, name: &str, value: f64) {
    if !value.is_finite() || value < 0.0 {
        problems.push(ParamProblem::new(name, format!("{name} must be >= 0")));
    }
}

/// Adds a problem when a count (`value`) is 0.
pub fn require_at_least_one(problems: &mut Vec<ParamProblem>, name: &str, value: u64) {
    if value == 0 {
        problems.push(ParamProblem::new(
            name,
            format!("{name} must be at least 1"),
        ));
    }
}

/// Documentation of one param: name, default value and meaning.
#[derive(Clone, Debug)]
pub struct ParamDoc {
    pub name: String,
    pub default: Value,
    pub doc: String,
}

/// The params of `P` with their defaults, in declaration order of `P`'s fields.
pub fn param_docs<P: Params>() -> Vec<ParamDoc> {
    let defaults = default_map::<P>();
    let mut documented = Vec::new();
    P::param_docs(&mut documented);
    let mut docs: Vec<ParamDoc> = documented
        .iter()
        .map(|(name, doc)| ParamDoc {
            name: name.to_string(),
            default: defaults.get(*name).cloned().unwrap_or(Value::Null),
            doc: doc.to_string(),
        })
        .collect();
    for (name, default) in &defaults {
        if !documented.iter().any(|(known, _)| known == name) {
            docs.push(ParamDoc {
                name: name.clone(),
                default: default.clone(),
                doc: String::new(),
            });
        }
    }
    docs
}

fn default_map<P: Params>() -> Map<String, Value> {
    match serde_json::to_value(P::default()) {
        Ok(Value::Object(map)) => map,
        _ => Map::new(),
    }
}

/// Parses `given` into `P`, reporting every unknown param, every ill-typed value and every
/// failed check at once.
pub fn parse_params<P: Params>(given: &Map<String, Value>) -> Result<P, Vec<ParamProblem>> {
    let defaults = default_map::<P>();
    let mut problems = Vec::new();
    for (name, value) in given {
        if !defaults.contains_key(name) {
            let mut valid: Vec<&str> = defaults.keys().map(String::as_str).collect();
            valid.sort_unstable();
            let listing = if valid.is_empty() {
                "this operator takes no params".to_string()
            } else {
                format!("valid params: {}", valid.join(", "))
            };
            problems.push(ParamProblem::new(
                name,
                format!("unknown param `{name}`; {listing}"),
            ));
            continue;
        }
        let mut single = defaults.clone();
        single.insert(name.clone(), value.clone());
        if let Err(error) = serde_json::from_value::<P>(Value::Object(single)) {
            problems.push(ParamProblem::new(
                name,
                format!("bad value for `{name}`: {error}"),
            ));
        }
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let mut merged = defaults;
    for (name, value) in given {
        merged.insert(name.clone(), value.clone());
    }
    let params: P = serde_json::from_value(Value::Object(merged)).map_err(|error| {
        vec![ParamProblem {
            param: None,
            message: error.to_string(),
        }]
    })?;
    let problems = params.check();
    if problems.is_empty() {
        Ok(params)
    } else {
        Err(problems)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ParamDocs;
    use serde::Deserialize;

    #[test]
    fn a_count_of_zero_is_a_problem_naming_the_param() {
        let mut problems = Vec::new();
        require_at_least_one(&mut problems, "stride", 1);
        assert!(problems.is_empty());
        require_at_least_one(&mut problems, "stride", 0);
        assert_eq!(problems.len(), 1);
        assert_eq!(problems[0].param.as_deref(), Some("stride"));
        assert_eq!(problems[0].message, "stride must be at least 1");
    }

    #[derive(Debug, Serialize, Deserialize, ParamDocs)]
    #[serde(default)]
    struct Demo {
        /// radius
        eps: f32,
        /// label,
        /// on two lines
        name: String,
        #[serde(flatten)]
        shared: Shared,
    }

    /// A group of params shared by several kinds, flattened into each.
    #[derive(Debug, Serialize, Deserialize, ParamDocs)]
    #[serde(default)]
    struct Shared {
        /// worker threads
        threads: usize,
    }

    impl Default for Shared {
        fn default() -> Self {
            Self { threads: 2 }
        }
    }

    impl Default for Demo {
        fn default() -> Self {
            Self {
                eps: 0.5,
                name: "x".into(),
                shared: Shared::default(),
            }
        }
    }

    impl Params for Demo {
        fn check(&self) -> Vec<ParamProblem> {
            if self.eps <= 0.0 {
                vec![ParamProblem::new("eps", "eps must be positive")]
            } else {
                Vec::new()
            }
        }
    }

    fn map(json: Value) -> Map<String, Value> {
        json.as_object().unwrap().clone()
    }

    #[test]
    fn defaults_fill_missing_params() {
        let demo: Demo = parse_params(&map(serde_json::json!({"name": "y"}))).unwrap();
        assert_eq!(demo.eps, 0.5);
        assert_eq!(demo.name, "y");
    }

    #[test]
    fn every_problem_is_reported_with_its_param() {
        let problems =
            parse_params::<Demo>(&map(serde_json::json!({"epz": 1, "name": 3}))).unwrap_err();
        assert_eq!(problems.len(), 2);
        let unknown = problems
            .iter()
            .find(|p| p.param.as_deref() == Some("epz"))
            .unwrap();
        assert!(
            unknown.message.contains("valid params: eps, name, threads"),
            "{}",
            unknown.message
        );
        let bad = problems
            .iter()
            .find(|p| p.param.as_deref() == Some("name"))
            .unwrap();
        assert!(
            bad.message.contains("bad value for `name`"),
            "{}",
            bad.message
        );
    }

    #[test]
    fn checks_run_after_parsing() {
        let problems = parse_params::<Demo>(&map(serde_json::json!({"eps": -1.0}))).unwrap_err();
        assert_eq!(problems[0].message, "eps must be positive");
    }

    #[test]
    fn docs_list_defaults() {
        let docs = param_docs::<Demo>();
        assert_eq!(docs[0].name, "eps");
        assert_eq!(docs[0].default, serde_json::json!(0.5));
        assert_eq!(docs[1].doc, "label, on two lines");
    }

    #[test]
    fn a_flattened_group_is_documented_by_its_own_doc_comments() {
        let docs = param_docs::<Demo>();
        let names: Vec<&str> = docs.iter().map(|doc| doc.name.as_str()).collect();
        assert_eq!(names, ["eps", "name", "threads"]);
        assert_eq!(docs[2].doc, "worker threads");
        assert_eq!(docs[2].default, serde_json::json!(2));
    }

    #[test]
    fn a_flattened_param_is_set_and_checked_like_any_other() {
        let demo: Demo = parse_params(&map(serde_json::json!({"threads": 5}))).unwrap();
        assert_eq!(demo.shared.threads, 5);
        assert_eq!(demo.eps, 0.5);
        let problems =
            parse_params::<Demo>(&map(serde_json::json!({"threads": "many"}))).unwrap_err();
        assert_eq!(problems[0].param.as_deref(), Some("threads"));
        assert!(problems[0].message.contains("bad value for `threads`"));
    }
}
