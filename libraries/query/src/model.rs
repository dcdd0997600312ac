//! What a parsed query holds: the paper's Pi(q) = (target, anchors, relation, orientation).

use serde::{Deserialize, Serialize};
use std::fmt;

/// The spatial relation between the target and its anchors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Relation {
    Closest,
    Farthest,
    Between,
    Above,
    Below,
    SupportedBy,
    Supporting,
    Left,
    Right,
    Front,
    Back,
    /// No relation: the query names only the target.
    None,
}

impl Relation {
    /// The paper's relation keywords (line 3 of the parsing prompt's reply).
    pub const KEYWORDS: [(&'static str, Relation); 11] = [
        ("closest", Relation::Closest),
        ("farthest", Relation::Farthest),
        ("left", Relation::Left),
        ("right", Relation::Right),
        ("front", Relation::Front),
        ("back", Relation::Back),
        ("below", Relation::Below),
        ("supported-by", Relation::SupportedBy),
        ("above", Relation::Above),
        ("supporting", Relation::Supporting),
        ("between", Relation::Between),
    ];

    pub fn from_keyword(word: &str) -> Option<Relation> {
        Self::KEYWORDS
            .iter()
            .find(|(keyword, _)| *keyword == word)
            .map(|(_, relation)| *relation)
    }

    pub fn keyword(&self) -> &'static str {
        Self::KEYWORDS
            .iter()
            .find(|(_, relation)| relation == self)
            .map_or("none", |(keyword, _)| keyword)
    }

    /// Relations that depend on the anchor's facing direction.
    pub fn is_view_dependent(&self) -> bool {
        matches!(
            self,
            Relation::Left | Relation::Right | Relation::Front | Relation::Back
        )
    }
}

impl fmt::Display for Relation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.keyword())
    }
}

/// Which side of an object the query refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Front,
    Back,
    Left,
    Right,
}

impl Side {
    pub fn parse(word: &str) -> Option<Side> {
        match word {
            "front" => Some(Side::Front),
            "back" => Some(Side::Back),
            "left" => Some(Side::Left),
            "right" => Some(Side::Right),
            _ => None,
        }
    }
}

/// An object named in a query, with its visual attributes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Noun {
    pub name: String,
    pub attributes: Vec<String>,
}

impl Noun {
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            attributes: Vec::new(),
        }
    }

    /// The attributes before the name, as a noun phrase ("black office chair"): the paper's
    /// main object `m` is "the name and attributes", and both are what it mines by.
    pub fn description(&self) -> String {
        let mut words: Vec<&str> = self
            .attributes
            .iter()
            .map(|a| a.trim())
            .filter(|a| !a.is_empty())
            .collect();
        words.push(self.name.trim());
        words.join(" ")
    }
}

/// An orientation constraint: view `object` from its `side`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Orientation {
    pub object: String,
    pub side: Side,
}

/// A structured query.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParsedQuery {
    pub target: Noun,
    pub anchors: Vec<Noun>,
    pub relation: Relation,
    pub orientation: Vec<Orientation>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_description_puts_the_attributes_before_the_name() {
        let chair = Noun {
            name: "office chair".into(),
            attributes: vec!["black".into(), " leather ".into(), "".into()],
        };
        assert_eq!(chair.description(), "black leather office chair");
        assert_eq!(Noun::new("table").description(), "table");
    }
}
