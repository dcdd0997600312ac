//! Command-line changes to a graph before validation: `--set node.param=value` and
//! `--input PATH`.

use super::diagnostic::{Diagnostic, Location};
use super::spec::{GraphSpec, ParamValue};
use crate::registry::Registry;
use serde_json::Value;

/// One `--set` override.
#[derive(Clone, Debug, PartialEq)]
pub struct SetOverride {
    pub node: String,
    pub param: String,
    pub value: Value,
}

/// Parses `node.param=value`; the value is read as a YAML scalar or flow collection
/// (`0.5`, `true`, `[1, 2]`, `text`).
pub fn parse_set(text: &str) -> Result<SetOverride, String> {
    let (key, raw_value) = text
        .split_once('=')
        .ok_or_else(|| format!("--set `{text}`: expected node.param=value"))?;
    let (node, param) = key
        .split_once('.')
        .ok_or_else(|| format!("--set `{text}`: expected node.param=value"))?;
    if node.is_empty() || param.is_empty() {
        return Err(format!("--set `{text}`: expected node.param=value"));
    }
    let value = if raw_value.trim().is_empty() {
        Value::String(String::new())
    } else {
        serde_saphyr::from_str::<Value>(raw_value)
            .unwrap_or_else(|_| Value::String(raw_value.to_string()))
    };
    Ok(SetOverride {
        node: node.to_string(),
        param: param.to_string(),
        value,
    })
}

fn command_line_diagnostic(spec: &GraphSpec, node: Option<&str>, message: String) -> Diagnostic {
    Diagnostic {
        file: spec.file.clone(),
        location: Location::default(),
        node: node.map(str::to_string),
        message,
    }
}

/// Applies `--set` overrides; each names an existing node (the param itself is checked by
/// validation, like one written in the file).
pub fn apply_set(spec: &mut GraphSpec, overrides: &[SetOverride]) -> Result<(), Vec<Diagnostic>> {
    let mut problems = Vec::new();
    for o in overrides {
        match spec.nodes.iter_mut().find(|n| n.id == o.node) {
            // `replicas` is the node's own setting, not an operator param.
            Some(node) if o.param == "replicas" => match o.value.as_u64() {
                Some(n) if (1..=u32::MAX as u64).contains(&n) => node.replicas = n as u32,
                _ => {
                    let message = format!(
                        "--set {}.replicas: expected a whole number of at least 1, got {}",
                        o.node, o.value
                    );
                    let node_id = o.node.clone();
                    problems.push(command_line_diagnostic(spec, Some(&node_id), message));
                }
            },
            Some(node) => {
                node.params.insert(
                    o.param.clone(),
                    ParamValue {
                        value: o.value.clone(),
                        location: Location::default(),
                    },
                );
            }
            None => {
                let ids: Vec<String> = spec.nodes.iter().map(|n| n.id.clone()).collect();
                let message = format!(
                    "--set {}.{}: there is no node `{}`; nodes: {}",
                    o.node,
                    o.param,
                    o.node,
                    ids.join(", ")
                );
                problems.push(command_line_diagnostic(spec, None, message));
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}

/// Points the graph's one frame source at `path`.
pub fn apply_input_path(
    spec: &mut GraphSpec,
    registry: &Registry,
    path: &str,
) -> Result<(), Diagnostic> {
    let sources: Vec<(usize, &'static str)> = spec
        .nodes
        .iter()
        .enumerate()
        .filter_map(|(index, node)| {
            registry
                .get(&node.operator)
                .and_then(|d| d.input_path_param)
                .map(|param| (index, param))
        })
        .collect();
    match sources.as_slice() {
        [(index, param)] => {
            spec.nodes[*index].params.insert(
                param.to_string(),
                ParamValue {
                    value: Value::String(path.to_string()),
                    location: Location::default(),
                },
            );
            Ok(())
        }
        [] => Err(command_line_diagnostic(
            spec,
            None,
            "--input: the graph has no frame source to point at the path".into(),
        )),
        several => {
            let ids: Vec<String> = several
                .iter()
                .map(|(i, _)| format!("`{}`", spec.nodes[*i].id))
                .collect();
            Err(command_line_diagnostic(
                spec,
                None,
                format!(
                    "--input: the graph has {} frame sources ({}); set each one's path with --set NODE.path=...",
                    several.len(),
                    ids.join(", ")
                ),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_values_are_typed_like_yaml() {
        assert_eq!(
            parse_set("m.eps=0.5").unwrap().value,
            serde_json::json!(0.5)
        );
        assert_eq!(
            parse_set("m.on=true").unwrap().value,
            serde_json::json!(true)
        );
        assert_eq!(
            parse_set("m.list=[1, 2]").unwrap().value,
            serde_json::json!([1, 2])
        );
        let text = parse_set("src.path=data/a b").unwrap();
        assert_eq!(text.node, "src");
        assert_eq!(text.param, "path");
        assert_eq!(text.value, serde_json::json!("data/a b"));
        assert!(parse_set("noequals").is_err());
        assert!(parse_set("nodot=3").is_err());
    }
}
