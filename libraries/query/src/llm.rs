//! The paper's LLM prompts (appendix "LLM Prompts for Object Retrieval") and strict readers
//! of their replies.

use super::chat::{ChatClient, ReplyKind};
use super::map_view::SceneObject;
use super::model::{Noun, Orientation, ParsedQuery, Relation, Side};
use super::parse::parse_noun;
use super::relations::Anchors;
use super::resolver::OrientationTrace;
use std::fmt::Write;

/// The query-parsing prompt.
pub fn parse_prompt(query: &str) -> String {
    format!(
        "Your task is to strictly extract structured information from the given text.\n\n\
Format rules (follow exactly):\n\
1) Line 1 — MAIN OBJECT: write only one object (the target), optionally followed by comma-separated visual attributes (color, shape, size, texture, material). No non-visual or spatial attributes.\n\n\
2) Line 2 — RELATED OBJECTS: list all related objects with their visual attributes using:\n   object_name[, attr1, attr2...]; object_name2[, attr1...]\n   Do not repeat the main object. No spatial attributes. Leave blank if none.\n\n\
3) Line 3 — RELATION KEYWORD: write exactly one of:\n   closest, farthest, left, right, front, back, below, supported-by, above, supporting, between\n\n\
4) Line 4 — ORIENTATION IMPORTANCE: list objects with required orientation in the form:\n   object_name: orientation\n   Allowed: front, back, left, right. Leave blank if none.\n\n\
Do not add placeholders, extra text, labels, punctuation, or formatting.\n\n\
Text: {query}\n\n\
Return exactly four lines."
    )
}

fn noun_with_attributes(text: &str) -> Option<Noun> {
    // A labelled line ("MAIN OBJECT: chair") is the model echoing the prompt's field names.
    if text.contains(':') {
        return None;
    }
    let mut parts = text.split(',').map(str::trim).filter(|p| !p.is_empty());
    let name = parse_noun(parts.next()?).name;
    if name.is_empty() {
        return None;
    }
    Some(Noun {
        name,
        attributes: parts.map(str::to_string).collect(),
    })
}

/// Reads the four-line reply strictly; any deviation is an error. A blank line 2 (no related
/// object) reads as a query naming only its target ([`Relation::None`]).
pub fn read_parse_reply(reply: &str) -> Result<ParsedQuery, String> {
    // Blank lines 2 to 4 are allowed: blank lines past the fourth are dropped, and a server
    // that strips a reply's end leaves three lines for a blank line 4. One or two lines are not
    // the format (a sentence of prose must not become a target name).
    let mut lines: Vec<&str> = reply.lines().map(str::trim).collect();
    while lines.len() > 4 && lines.last().is_some_and(|line| line.is_empty()) {
        lines.pop();
    }
    if lines.len() == 3 {
        lines.push("");
    }
    if lines.len() != 4 {
        return Err(format!("expected 4 lines, got {}", lines.len()));
    }
    let target = noun_with_attributes(lines[0]).ok_or("line 1 names no object")?;
    let anchors: Vec<Noun> = if lines[1].is_empty() {
        Vec::new()
    } else {
        lines[1]
            .split(';')
            .map(|part| noun_with_attributes(part).ok_or(format!("line 2: bad object `{part}`")))
            .collect::<Result<_, _>>()?
    };
    // The prompt allows a blank line 2 ("Leave blank if none") but always asks for a keyword
    // on line 3, which the paper's pipeline does not use: with nothing to relate to, the query
    // names only its target, whatever line 3 says.
    let relation = if anchors.is_empty() {
        Relation::None
    } else {
        Relation::from_keyword(&lines[2].to_lowercase())
            .ok_or(format!("line 3: `{}` is not a relation keyword", lines[2]))?
    };
    let orientation: Vec<Orientation> = if lines[3].is_empty() {
        Vec::new()
    } else {
        lines[3]
            .split(';')
            .map(|entry| {
                let (object, side) = entry
                    .split_once(':')
                    .ok_or(format!("line 4: `{entry}` is not `object: orientation`"))?;
                let side = Side::parse(side.trim().to_lowercase().as_str()).ok_or(format!(
                    "line 4: `{}` is not front, back, left or right",
                    side.trim()
                ))?;
                Ok(Orientation {
                    object: parse_noun(object).name,
                    side,
                })
            })
            .collect::<Result<_, String>>()?
    };
    if relation == Relation::Between && anchors.len() < 2 {
        return Err("`between` needs two related objects".into());
    }
    Ok(ParsedQuery {
        target,
        anchors,
        relation,
        orientation,
    })
}

pub fn parse_with_llm(client: &ChatClient, query: &str) -> Result<ParsedQuery, String> {
    let reply = client
        .ask(&parse_prompt(query), &[], ReplyKind::Parse)
        .map_err(|e| e.to_string())?;
    read_parse_reply(&reply)
}

fn position(p: [f32; 3]) -> String {
    format!("(x={:.2}, y={:.2}, z={:.2})", p[0], p[1], p[2])
}

fn compass(yaw: f32) -> &'static str {
    let yaw = yaw.rem_euclid(360.0);
    match ((yaw + 45.0) / 90.0) as u32 % 4 {
        0 => "+x",
        1 => "+y",
        2 => "-x",
        _ => "-y",
    }
}

/// The candidate-selection prompt, with orientation information when there is any.
pub fn selection_prompt(
    query: &str,
    parsed: &ParsedQuery,
    targets: &[&SceneObject],
    anchors: &Anchors,
    orientation: Option<&OrientationTrace>,
) -> String {
    let orientations = orientation.map(std::slice::from_ref).unwrap_or_default();
    selection_prompt_facing(query, parsed, targets, anchors, orientations)
}

/// The side the query asks of `anchor_name` ("facing the back of the bed"), else its first.
fn side_label(parsed: &ParsedQuery, anchor_name: &str) -> &'static str {
    let side = parsed
        .orientation
        .iter()
        .find(|o| o.object == anchor_name)
        .or(parsed.orientation.first())
        .map_or(Side::Front, |o| o.side);
    match side {
        Side::Front => "front",
        Side::Back => "back",
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// The name the prompt lists `anchor` under (`bed[1]`), by its place in the first group.
fn anchor_key(parsed: &ParsedQuery, anchors: &Anchors, anchor: u32) -> (String, String) {
    let name = parsed.anchors.first().map_or("anchor", |a| a.name.as_str());
    let index = anchors
        .groups
        .first()
        .and_then(|group| group.iter().position(|o| o.id == anchor));
    let key = index.map_or(name.to_string(), |k| format!("{name}[{k}]"));
    (key, name.to_string())
}

/// The selection prompt with one orientation block per grounded anchor candidate (the paper's
/// "<obj> (<lab>): [<ang>]" with its derived axes), each named as in the object list.
pub fn selection_prompt_facing(
    query: &str,
    parsed: &ParsedQuery,
    targets: &[&SceneObject],
    anchors: &Anchors,
    orientations: &[OrientationTrace],
) -> String {
    let orientation = orientations.first();
    let mut prompt = format!(
        "Text: {query}\n\nThe main object is {}.\n",
        parsed.target.name
    );
    let axes = if orientation.is_some() {
        " (x, y, z where z is height)"
    } else {
        " (x, y, z)"
    };
    let _ = writeln!(
        prompt,
        "It has the following candidate positions with indices{axes}:\n"
    );
    for (index, target) in targets.iter().enumerate() {
        let _ = writeln!(prompt, "Index {index}: {}\n", position(target.centroid));
    }
    let _ = writeln!(prompt, "Other objects and their positions are:\n");
    for (noun, group) in parsed.anchors.iter().zip(&anchors.groups) {
        for (k, anchor) in group.iter().enumerate() {
            let _ = writeln!(
                prompt,
                "{}[{k}]: {}\n",
                noun.name,
                position(anchor.centroid)
            );
        }
    }
    if orientation.is_some() {
        let _ = writeln!(
            prompt,
            "Orientation information (object, label) and angles in degrees:\n"
        );
    }
    for orientation in orientations {
        let (key, name) = anchor_key(parsed, anchors, orientation.anchor);
        let label = side_label(parsed, &name);
        let forward = orientation.yaw_deg;
        let (left, right) = super::orientation::observer_side_yaws(forward);
        let back = forward + 180.0;
        let _ = writeln!(
            prompt,
            "{key} ({label}): [{forward:.0}]\nWhen facing {label} ({forward:.0}°):\nForward = {forward:.0}° ({}),\nLeft = {left:.0}° ({}),\nRight = {right:.0}° ({}),\nBack = {back:.0}° ({}).\n",
            compass(forward),
            compass(left),
            compass(right),
            compass(back)
        );
    }
    let _ = write!(
        prompt,
        "Instruction:\nBased on the text above, decide which candidate index of {} is the correct target.\nReturn only the numeric index (0, 1, 2, ...). Do not return anything else.",
        parsed.target.name
    );
    prompt
}

/// Reads a reply that must be exactly one index below `count`.
pub fn read_index_reply(reply: &str, count: usize) -> Result<usize, String> {
    let trimmed = reply.trim().trim_end_matches('.');
    let index: usize = trimmed
        .parse()
        .map_err(|_| format!("`{}` is not a single index", reply.trim()))?;
    if index >= count {
        return Err(format!("index {index} is out of range (0..{count})"));
    }
    Ok(index)
}

pub fn select_with_llm(
    client: &ChatClient,
    query: &str,
    parsed: &ParsedQuery,
    targets: &[&SceneObject],
    anchors: &Anchors,
    orientations: &[OrientationTrace],
) -> Result<u32, String> {
    let prompt = selection_prompt_facing(query, parsed, targets, anchors, orientations);
    let reply = client
        .ask(&prompt, &[], ReplyKind::Index)
        .map_err(|e| e.to_string())?;
    let index = read_index_reply(&reply, targets.len())?;
    Ok(targets[index].id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_well_formed_reply_is_read() {
        assert!(read_parse_reply("chair\nclosest")
            .unwrap_err()
            .contains("expected 4 lines"));
        let parsed = read_parse_reply("chair, red\ntable; lamp, tall\nclosest\n").unwrap();
        assert_eq!(
            parsed.target,
            Noun {
                name: "chair".into(),
                attributes: vec!["red".into()]
            }
        );
        assert_eq!(parsed.anchors.len(), 2);
        assert_eq!(parsed.anchors[1].attributes, vec!["tall"]);
        assert_eq!(parsed.relation, Relation::Closest);
        let oriented = read_parse_reply("backpack\nbed\nright\nbed: front").unwrap();
        assert_eq!(
            oriented.orientation,
            vec![Orientation {
                object: "bed".into(),
                side: Side::Front
            }]
        );
    }

    #[test]
    fn a_blank_line_2_names_only_the_target() {
        // "the black office chair": no related object, a keyword anyway, no orientation.
        let parsed = read_parse_reply("office chair, black\n\nclosest\n").unwrap();
        assert_eq!(
            parsed,
            ParsedQuery {
                target: Noun {
                    name: "office chair".into(),
                    attributes: vec!["black".into()]
                },
                anchors: Vec::new(),
                relation: Relation::None,
                orientation: Vec::new(),
            }
        );
        // Without related objects `between` has nothing to stand between, and reads the same.
        let between = read_parse_reply("lamp\n\nbetween\n").unwrap();
        assert_eq!(between.relation, Relation::None);
        // Line 3 is not used without related objects (the paper's pipeline never reads it),
        // and blank last lines are blank lines, however many a server keeps.
        assert_eq!(
            read_parse_reply("lamp\n\nnearby\n").unwrap().relation,
            Relation::None
        );
        let stripped = read_parse_reply("lamp\n\n\n").unwrap();
        assert_eq!(
            (stripped.target.name.as_str(), stripped.relation),
            ("lamp", Relation::None)
        );
        assert_eq!(read_parse_reply("lamp\n\n\n\n\n").unwrap(), stripped);
        assert!(read_parse_reply("lamp")
            .unwrap_err()
            .contains("expected 4 lines"));
        // With related objects it is still checked.
        assert!(read_parse_reply("lamp\ntable\nnearby\n")
            .unwrap_err()
            .contains("not a relation keyword"));
        assert!(read_parse_reply("")
            .unwrap_err()
            .contains("expected 4 lines"));
    }

    #[test]
    fn malformed_replies_are_rejected() {
        assert!(read_parse_reply("chair\ntable\nnearby\n")
            .unwrap_err()
            .contains("not a relation keyword"));
        assert!(read_parse_reply("chair\ntable\nright\nbed: upside")
            .unwrap_err()
            .contains("not front"));
        assert!(read_parse_reply("desk\nchair\nbetween\n")
            .unwrap_err()
            .contains("two related"));
        // Four lines, so only the label on line 1 can reject it.
        assert_eq!(
            read_parse_reply("MAIN OBJECT: chair\ntable\nclosest\n").unwrap_err(),
            "line 1 names no object"
        );
        assert!(read_parse_reply("chair\nANCHOR: table\nclosest\n")
            .unwrap_err()
            .contains("line 2: bad object"));
        assert!(read_parse_reply("chair\ntable\nclosest\n\nextra")
            .unwrap_err()
            .contains("expected 4 lines"));
    }

    #[test]
    fn index_replies_are_strict() {
        assert_eq!(read_index_reply(" 2\n", 3), Ok(2));
        assert!(read_index_reply("3", 3).is_err());
        assert!(read_index_reply("Index 1", 3).is_err());
        assert!(read_index_reply("-1", 3).is_err());
    }

    #[test]
    fn compass_names() {
        assert_eq!(compass(0.0), "+x");
        assert_eq!(compass(90.0), "+y");
        assert_eq!(compass(-90.0), "-y");
        assert_eq!(compass(180.0), "-x");
    }

    #[test]
    fn every_grounded_front_gets_its_block() {
        let beds = [
            crate::map_view::box_object(0, "bed", [0.0, 0.0, 0.3], [2.0, 1.5, 0.6]),
            crate::map_view::box_object(4, "bed", [5.0, 0.0, 0.3], [2.0, 1.5, 0.6]),
        ];
        let chair = crate::map_view::box_object(1, "chair", [0.0, 2.0, 0.5], [0.5, 0.5, 1.0]);
        let query = "facing the back of the bed, choose the chair that is on the left of it";
        let parsed = crate::parse::parse(query).unwrap();
        let anchors = Anchors {
            groups: vec![beds.iter().collect()],
            front: None,
        };
        let facing = |anchor, yaw_deg| OrientationTrace {
            anchor,
            yaw_deg,
            source: "test".into(),
        };
        let prompt = selection_prompt_facing(
            query,
            &parsed,
            &[&chair],
            &anchors,
            &[facing(0, 0.0), facing(4, 90.0)],
        );
        // Named as in the object list, with the side the query asks for.
        assert!(
            prompt.contains("bed[0]: (x=0.00, y=0.00, z=0.30)"),
            "{prompt}"
        );
        assert!(prompt.contains("bed[0] (back): [0]\n"), "{prompt}");
        assert!(prompt.contains("bed[1] (back): [90]\n"), "{prompt}");
        assert!(prompt.contains("Forward = 90° (+y)"), "{prompt}");
        assert_eq!(prompt.matches("Orientation information").count(), 1);
        let none = selection_prompt_facing(query, &parsed, &[&chair], &anchors, &[]);
        assert!(!none.contains("Orientation information"), "{none}");
    }

    #[test]
    fn the_prompt_names_the_sides_of_the_resolver() {
        // A bed whose front faces +x (yaw 0): the observer facing it has +y on the right.
        let bed = crate::map_view::box_object(0, "bed", [0.0, 0.0, 0.3], [2.0, 1.5, 0.6]);
        let chair = crate::map_view::box_object(1, "chair", [0.0, 2.0, 0.5], [0.5, 0.5, 1.0]);
        let query = "facing the front of the bed, the chair on the right";
        let parsed = crate::parse::parse(query).unwrap();
        let anchors = Anchors {
            groups: vec![vec![&bed]],
            front: Some([1.0, 0.0]),
        };
        let orientation = OrientationTrace {
            anchor: 0,
            yaw_deg: 0.0,
            source: "test".into(),
        };
        let prompt = selection_prompt(query, &parsed, &[&chair], &anchors, Some(&orientation));
        assert!(prompt.contains("Left = -90° (-y)"), "{prompt}");
        assert!(prompt.contains("Right = 90° (+y)"), "{prompt}");
        assert!(prompt.contains("Back = 180° (-x)"), "{prompt}");
    }
}
