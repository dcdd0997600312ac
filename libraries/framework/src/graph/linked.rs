//! Params that one node must share with another node of the same graph. The follower takes
//! the leader's value when it does not set one, and a follower that sets a different value
//! is rejected with a message naming both nodes, so the two cannot drift apart.

use super::diagnostic::Problem;
use super::spec::GraphSpec;
use core3d_api::{OperatorDescriptor, ParamLink};
use serde_json::Value;

/// A param value the follower at `node` (an index into the spec's nodes) takes from its leader.
pub(super) struct Fill {
    pub node: usize,
    pub param: &'static str,
    pub value: Value,
}

/// Numbers compare at the precision the operators read them (f32); other values as written.
fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x as f32 == y as f32,
        _ => a == b,
    }
}

/// Whether two kinds declare the same link (their `why` may be worded differently).
fn same_link(a: &ParamLink, b: &ParamLink) -> bool {
    (a.param, a.leader_kind, a.leader_param) == (b.param, b.leader_kind, b.leader_param)
}

fn shown(value: &Value) -> String {
    match value.as_f64() {
        Some(number) => format!("{}", number as f32),
        None => value.to_string(),
    }
}

/// The fills and the mismatches of every link in `spec` (`descriptors` as validated, by node):
/// each follower kind declares its links ([`OperatorDescriptor::follows`]).
pub(super) fn resolve(
    spec: &GraphSpec,
    descriptors: &[Option<&OperatorDescriptor>],
) -> (Vec<Fill>, Vec<Problem>) {
    let mut fills = Vec::new();
    let mut problems = Vec::new();
    let mut links: Vec<&ParamLink> = Vec::new();
    for descriptor in descriptors.iter().flatten() {
        for link in &descriptor.links {
            if !links.iter().any(|known| same_link(known, link)) {
                links.push(link);
            }
        }
    }
    for link in links {
        let mut leaders: Vec<(&str, Value)> = Vec::new();
        for (node, descriptor) in spec.nodes.iter().zip(descriptors) {
            let Some(descriptor) = descriptor.filter(|d| d.kind == link.leader_kind) else {
                continue;
            };
            let value = match node.params.get(link.leader_param) {
                Some(set) => set.value.clone(),
                None => match descriptor
                    .params
                    .iter()
                    .find(|p| p.name == link.leader_param)
                {
                    Some(doc) => doc.default.clone(),
                    None => continue,
                },
            };
            leaders.push((&node.id, value));
        }
        let Some((first_id, first_value)) = leaders.first() else {
            continue;
        };
        let disagreeing = leaders.iter().find(|(_, value)| !same(value, first_value));
        // "<leader kind> `<id>` has <leader param> <value>", as each message says it.
        let has = |id: &str, value: &Value| {
            format!(
                "{} `{id}` has {} {}",
                link.leader_kind,
                link.leader_param,
                shown(value)
            )
        };
        for (index, (node, descriptor)) in spec.nodes.iter().zip(descriptors).enumerate() {
            if !descriptor.is_some_and(|d| d.links.iter().any(|l| same_link(l, link))) {
                continue;
            }
            if let Some((other_id, other_value)) = disagreeing {
                problems.push((
                    node.location.clone(),
                    Some(node.id.clone()),
                    format!(
                        "`{}` must follow the {} `{}`, but {} and {}; {}",
                        link.param,
                        link.leader_kind,
                        link.leader_param,
                        has(first_id, first_value),
                        has(other_id, other_value),
                        link.why
                    ),
                ));
                continue;
            }
            match node.params.get(link.param) {
                None => fills.push(Fill {
                    node: index,
                    param: link.param,
                    value: first_value.clone(),
                }),
                Some(set) if !same(&set.value, first_value) => problems.push((
                    set.location.clone(),
                    Some(node.id.clone()),
                    format!(
                        "{} `{}` is {}, but {}; {}: leave `{}` out (it follows `{first_id}`) or set the same value",
                        link.param,
                        node.id,
                        shown(&set.value),
                        has(first_id, first_value),
                        link.why,
                        link.param,
                    ),
                )),
                Some(_) => {}
            }
        }
    }
    (fills, problems)
}
