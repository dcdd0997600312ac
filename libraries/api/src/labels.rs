//! Class names compared as words: what the query resolver matches and the evaluation scores
//! (`Chairs`, `chair` and ` chair ` are one class).

/// Singular of the last word, for plain English plurals.
pub fn singular(name: &str) -> String {
    let (head, last) = match name.rsplit_once(' ') {
        Some((head, last)) => (format!("{head} "), last),
        None => (String::new(), name),
    };
    let last = if last.ends_with("lves") {
        // shelves, bookshelves, halves: -lf words.
        format!("{}f", &last[..last.len() - 3])
    } else if last == "knives" {
        "knife".to_string()
    } else if last.ends_with("ies") && last.len() > 4 {
        format!("{}y", &last[..last.len() - 3])
    } else if last.ends_with("ches")
        || last.ends_with("shes")
        || last.ends_with("xes")
        || last.ends_with("sses")
    {
        last[..last.len() - 2].to_string()
    } else if last.ends_with('s')
        && !last.ends_with("ss")
        && !last.ends_with("us")
        && last.len() > 3
    {
        last[..last.len() - 1].to_string()
    } else {
        last.to_string()
    };
    format!("{head}{last}")
}

/// Lower-case, single spaces, singular last word.
pub fn normalise_label(label: &str) -> String {
    singular(
        &label
            .to_lowercase()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" "),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_english_plurals_of_the_last_word() {
        assert_eq!(singular("boxes"), "box");
        assert_eq!(singular("glass"), "glass");
        assert_eq!(singular("bookshelves"), "bookshelf");
        assert_eq!(singular("trash cans"), "trash can");
    }

    #[test]
    fn labels_are_lower_case_single_spaced_and_singular() {
        assert_eq!(normalise_label("  Office   Chairs "), "office chair");
    }
}
