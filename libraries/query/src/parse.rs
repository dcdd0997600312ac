//! The deterministic query parser: the Sr3D / Sr3D+ language (closest, farthest, between,
//! above, below, supported-by, supporting, left, right, front, back, "facing the front of X",
//! plural anchors, synonyms such as near / next to / beside) without any model.

use super::model::{Noun, Orientation, ParsedQuery, Relation, Side};

/// Relation phrases, longest first so that "closest to" wins over "close".
const RELATION_PHRASES: &[(&str, Relation)] = &[
    ("in the middle of", Relation::Between),
    ("in the center of", Relation::Between),
    ("in the centre of", Relation::Between),
    ("in between", Relation::Between),
    ("between", Relation::Between),
    ("on the left side of", Relation::Left),
    ("on the right side of", Relation::Right),
    ("on the left of", Relation::Left),
    ("on the right of", Relation::Right),
    ("to the left of", Relation::Left),
    ("to the right of", Relation::Right),
    ("left of", Relation::Left),
    ("right of", Relation::Right),
    ("on your left", Relation::Left),
    ("to your left", Relation::Left),
    ("on your right", Relation::Right),
    ("to your right", Relation::Right),
    ("in front of", Relation::Front),
    ("at the front of", Relation::Front),
    ("on the back of", Relation::Back),
    ("at the back of", Relation::Back),
    ("behind", Relation::Back),
    ("on top of", Relation::SupportedBy),
    ("sitting on", Relation::SupportedBy),
    ("lying on", Relation::SupportedBy),
    ("placed on", Relation::SupportedBy),
    ("resting on", Relation::SupportedBy),
    ("standing on", Relation::SupportedBy),
    ("supported by", Relation::SupportedBy),
    ("supporting", Relation::Supporting),
    ("holding", Relation::Supporting),
    ("underneath", Relation::Below),
    ("beneath", Relation::Below),
    ("below", Relation::Below),
    ("under", Relation::Below),
    ("above", Relation::Above),
    ("over", Relation::Above),
    ("far away from", Relation::Farthest),
    ("farthest from", Relation::Farthest),
    ("furthest from", Relation::Farthest),
    ("farther from", Relation::Farthest),
    ("further from", Relation::Farthest),
    ("far from", Relation::Farthest),
    ("most distant from", Relation::Farthest),
    ("closest to", Relation::Closest),
    ("closer to", Relation::Closest),
    ("close to", Relation::Closest),
    ("nearest to", Relation::Closest),
    ("nearer to", Relation::Closest),
    ("nearest", Relation::Closest),
    ("near to", Relation::Closest),
    ("near", Relation::Closest),
    ("next to", Relation::Closest),
    ("beside", Relation::Closest),
    ("by", Relation::Closest),
    ("on", Relation::SupportedBy),
];

/// Words that start a query and carry no meaning.
const LEADING_VERBS: &[&str] = &[
    "find", "select", "choose", "pick", "locate", "show", "get", "grab", "identify", "point to",
    "where is", "give me", "show me", "look for",
];

/// Words that introduce the relation clause after the target.
const CLAUSE_MARKERS: &[&str] = &[
    " that is ",
    " that's ",
    " which is ",
    " who is ",
    " that are ",
    " which are ",
    " that ",
    " which ",
    " located ",
    " placed ",
    " sitting ",
    " standing ",
    " positioned ",
];

/// Visual attributes recognised in front of a noun.
const ATTRIBUTES: &[&str] = &[
    "red",
    "green",
    "blue",
    "white",
    "black",
    "brown",
    "gray",
    "grey",
    "yellow",
    "orange",
    "pink",
    "purple",
    "beige",
    "silver",
    "golden",
    "wooden",
    "metal",
    "metallic",
    "plastic",
    "glass",
    "leather",
    "fabric",
    "small",
    "large",
    "big",
    "tall",
    "short",
    "long",
    "round",
    "square",
    "rectangular",
    "dark",
    "light-colored",
    "striped",
];

/// Why a query could not be parsed.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("cannot parse query `{query}`: {reason}")]
pub struct ParseError {
    pub query: String,
    pub reason: String,
}

fn normalise(text: &str) -> String {
    let cleaned: String = text
        .to_lowercase()
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == ',' || c == '-' || c == '\'' {
                c
            } else {
                ' '
            }
        })
        .collect();
    cleaned
        .replace(',', " , ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

fn strip_words<'a>(text: &'a str, words: &[&str]) -> &'a str {
    let mut text = text.trim();
    loop {
        let before = text;
        for word in words {
            if let Some(rest) = text.strip_prefix(word) {
                if rest.is_empty() || rest.starts_with(' ') {
                    text = rest.trim_start();
                }
            }
        }
        if text == before {
            return text;
        }
    }
}

/// "the red chairs" -> Noun { name: "chair", attributes: ["red"] }.
pub fn parse_noun(phrase: &str) -> Noun {
    let phrase = strip_words(phrase, &["the", "a", "an", "one", "some", "two", "both"]);
    let mut words: Vec<&str> = phrase.split_whitespace().collect();
    while words
        .last()
        .is_some_and(|w| matches!(*w, "one" | "ones" | "object" | "side"))
        && words.len() > 1
    {
        words.pop();
    }
    let mut attributes = Vec::new();
    while words.len() > 1 && ATTRIBUTES.contains(&words[0]) {
        attributes.push(words.remove(0).to_string());
    }
    let name = singular(&words.join(" "));
    Noun { name, attributes }
}

pub use core3d_api::labels::singular;

/// Finds the first relation phrase in `clause` (as whole words); returns it and the text after.
fn find_relation(clause: &str) -> Option<(Relation, String, String)> {
    let padded = format!(" {clause} ");
    let mut best: Option<(usize, usize, Relation)> = None;
    for (phrase, relation) in RELATION_PHRASES {
        let needle = format!(" {phrase} ");
        if let Some(at) = padded.find(&needle) {
            let better = match best {
                None => true,
                Some((best_at, best_len, _)) => {
                    at < best_at || (at == best_at && needle.len() > best_len)
                }
            };
            if better {
                best = Some((at, needle.len(), *relation));
            }
        }
    }
    let (at, length, relation) = best?;
    let before = padded[..at].trim().to_string();
    let after = padded[at + length..].trim().to_string();
    Some((relation, before, after))
}

fn split_anchors(text: &str) -> Vec<String> {
    text.split(" and ")
        .flat_map(|part| part.split(" , "))
        .map(|part| part.trim().trim_matches(',').trim().to_string())
        .filter(|part| !part.is_empty())
        .collect()
}

/// Parses a query of the Sr3D language.
pub fn parse(query: &str) -> Result<ParsedQuery, ParseError> {
    let fail = |reason: &str| ParseError {
        query: query.to_string(),
        reason: reason.to_string(),
    };
    let mut text = normalise(query);
    let mut orientation = Vec::new();

    // "facing the front of the bed, ..." / "looking at the front of the bed, ..."
    for lead in [
        "facing",
        "looking at",
        "when facing",
        "while facing",
        "if you face",
        "standing in front of",
    ] {
        let prefix = format!("{lead} the ");
        if let Some(rest) = text.strip_prefix(&prefix) {
            if let Some((head, tail)) = rest.split_once(" , ") {
                let words: Vec<&str> = head.split_whitespace().collect();
                if let Some(side) = words.first().and_then(|w| Side::parse(w)) {
                    let of = head.find(" of ").map(|i| &head[i + 4..]).unwrap_or("");
                    let object = parse_noun(of).name;
                    if !object.is_empty() {
                        orientation.push(Orientation { object, side });
                        text = tail.to_string();
                    }
                } else if lead == "standing in front of" || lead.ends_with("facing") {
                    let object = parse_noun(head).name;
                    orientation.push(Orientation {
                        object,
                        side: Side::Front,
                    });
                    text = tail.to_string();
                }
            }
            break;
        }
    }

    let body = strip_words(&text, LEADING_VERBS);
    let body = strip_words(body, &["me", "for"]);

    // "the bed with a tv on top" -> the bed supports the tv.
    if let Some((target, rest)) = body.split_once(" with ") {
        let rest = rest.trim();
        for ending in [" on top of it", " on top", " on it"] {
            if let Some(anchor) = rest.strip_suffix(ending) {
                return Ok(ParsedQuery {
                    target: parse_noun(target),
                    anchors: vec![parse_noun(anchor)],
                    relation: Relation::Supporting,
                    orientation,
                });
            }
        }
    }

    let (target_phrase, clause) = CLAUSE_MARKERS
        .iter()
        .filter_map(|marker| body.find(marker).map(|at| (at, marker.len())))
        .min()
        .map(|(at, length)| (body[..at].to_string(), body[at + length..].to_string()))
        .unwrap_or_else(|| (body.to_string(), String::new()));

    let (relation, target_phrase, anchor_text) = if clause.is_empty() {
        match find_relation(&target_phrase) {
            Some((relation, before, after)) if !before.is_empty() => (relation, before, after),
            _ => (Relation::None, target_phrase, String::new()),
        }
    } else {
        match find_relation(&clause) {
            Some((relation, _, after)) => (relation, target_phrase, after),
            None => return Err(fail("no spatial relation found")),
        }
    };

    let target = parse_noun(&target_phrase);
    if target.name.is_empty() {
        return Err(fail("no target object found"));
    }
    let mut anchors: Vec<Noun> = split_anchors(&anchor_text)
        .iter()
        .map(|phrase| {
            let phrase = phrase.strip_suffix(" side").unwrap_or(phrase);
            if matches!(phrase.trim(), "it" | "that" | "them") {
                orientation
                    .first()
                    .map(|o: &Orientation| Noun::new(&o.object))
                    .unwrap_or_else(|| Noun::new("it"))
            } else {
                parse_noun(phrase)
            }
        })
        .filter(|noun| !noun.name.is_empty())
        .collect();
    if anchors.is_empty() && relation != Relation::None {
        if let Some(oriented) = orientation.first() {
            anchors.push(Noun::new(&oriented.object));
        } else {
            return Err(fail("the relation has no anchor object"));
        }
    }
    if relation == Relation::Between && anchors.len() < 2 {
        return Err(fail("`between` needs two anchor objects"));
    }
    if anchors.iter().any(|a| a.name == "it") {
        return Err(fail("`it` refers to no object"));
    }
    Ok(ParsedQuery {
        target,
        anchors,
        relation,
        orientation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(query: &str, target: &str, relation: Relation, anchors: &[&str]) -> ParsedQuery {
        let parsed = parse(query).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(parsed.target.name, target, "{query}");
        assert_eq!(parsed.relation, relation, "{query}");
        let names: Vec<&str> = parsed.anchors.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, anchors, "{query}");
        parsed
    }

    #[test]
    fn distance_relations_and_synonyms() {
        check(
            "find the trash can that is close to the doors",
            "trash can",
            Relation::Closest,
            &["door"],
        );
        check(
            "select the trash can that is far away from the doors",
            "trash can",
            Relation::Farthest,
            &["door"],
        );
        check(
            "the door that is next to the toilet paper",
            "door",
            Relation::Closest,
            &["toilet paper"],
        );
        check(
            "find the backpack that is beside the laptop",
            "backpack",
            Relation::Closest,
            &["laptop"],
        );
        check(
            "choose the door that is farthest from the chair",
            "door",
            Relation::Farthest,
            &["chair"],
        );
        check(
            "the chair closest to the table",
            "chair",
            Relation::Closest,
            &["table"],
        );
        check(
            "select the bathroom stall door that is near the plant",
            "bathroom stall door",
            Relation::Closest,
            &["plant"],
        );
    }

    #[test]
    fn vertical_and_support_relations() {
        check(
            "find the picture that is above the bed",
            "picture",
            Relation::Above,
            &["bed"],
        );
        check(
            "find the light that is over the towel",
            "light",
            Relation::Above,
            &["towel"],
        );
        check(
            "the sink that is beneath the mirror",
            "sink",
            Relation::Below,
            &["mirror"],
        );
        check(
            "select the nightstand that is underneath the tv",
            "nightstand",
            Relation::Below,
            &["tv"],
        );
        check(
            "select the bed with a tv on top",
            "bed",
            Relation::Supporting,
            &["tv"],
        );
        check(
            "the lamp that is on top of the desk",
            "lamp",
            Relation::SupportedBy,
            &["desk"],
        );
        check(
            "the pillow on the bed",
            "pillow",
            Relation::SupportedBy,
            &["bed"],
        );
    }

    #[test]
    fn between_takes_two_anchors() {
        check(
            "choose the desk that is between the chair and the table",
            "desk",
            Relation::Between,
            &["chair", "table"],
        );
        check(
            "the door that is in the center of the chair and the bathtub",
            "door",
            Relation::Between,
            &["chair", "bathtub"],
        );
        assert!(parse("the desk between the chair").is_err());
    }

    #[test]
    fn orientation_prefixes_and_it() {
        let parsed = check(
            "facing the front of the bed, choose the backpack that is on the right of it",
            "backpack",
            Relation::Right,
            &["bed"],
        );
        assert_eq!(
            parsed.orientation,
            vec![Orientation {
                object: "bed".into(),
                side: Side::Front
            }]
        );
        check("looking at the front of the toilet, pick the towel that is on the right side of the toilet", "towel", Relation::Right, &["toilet"]);
        check(
            "looking at the front of the bed, select the toilet paper that is behind it",
            "toilet paper",
            Relation::Back,
            &["bed"],
        );
        check(
            "select the backpack that is in front of the bed",
            "backpack",
            Relation::Front,
            &["bed"],
        );
        check(
            "facing the cabinet, the trash can on your left",
            "trash can",
            Relation::Left,
            &["cabinet"],
        );
    }

    #[test]
    fn attributes_and_plurals() {
        let parsed = check(
            "the red chair near the wooden tables",
            "chair",
            Relation::Closest,
            &["table"],
        );
        assert_eq!(parsed.target.attributes, vec!["red"]);
        assert_eq!(parsed.anchors[0].attributes, vec!["wooden"]);
        assert_eq!(singular("boxes"), "box");
        assert_eq!(singular("glass"), "glass");
        assert_eq!(singular("shelves"), "shelf");
        assert_eq!(singular("bookshelves"), "bookshelf");
        assert_eq!(singular("shelf"), "shelf");
        assert_eq!(singular("knives"), "knife");
        assert_eq!(singular("stoves"), "stove");
        assert_eq!(singular("trash cans"), "trash can");
    }

    #[test]
    fn a_bare_object_is_a_query_without_relation() {
        check("the refrigerator", "refrigerator", Relation::None, &[]);
        assert!(parse("").is_err());
    }
}
