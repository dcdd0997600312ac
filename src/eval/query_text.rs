//! The human-readable form of a query answer and its trace.

use core3d_query::Answer;
use std::fmt::Write;

fn point(p: [f32; 3]) -> String {
    format!("({:.2}, {:.2}, {:.2})", p[0], p[1], p[2])
}

pub fn format_answer(answer: &Answer) -> String {
    let mut text = String::new();
    match &answer.object {
        Some(object) => {
            let _ = writeln!(
                text,
                "answer: object {} ({}) centroid {} bbox {} .. {}",
                object.id,
                object.label.as_deref().unwrap_or("unlabelled"),
                point(object.centroid),
                point(object.bbox_min),
                point(object.bbox_max)
            );
        }
        None => text.push_str("answer: none\n"),
    }
    let trace = &answer.trace;
    let _ = writeln!(text, "trace for \"{}\":", trace.query);
    match &trace.parse.parsed {
        Some(parsed) => {
            let anchors: Vec<&str> = parsed.anchors.iter().map(|a| a.name.as_str()).collect();
            let _ = writeln!(
                text,
                "  parse ({}): target `{}`{}, relation {}, anchors [{}]{}",
                trace.parse.source,
                parsed.target.name,
                if parsed.target.attributes.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", parsed.target.attributes.join(", "))
                },
                parsed.relation,
                anchors.join(", "),
                parsed
                    .orientation
                    .first()
                    .map(
                        |o| format!(", viewed from the {:?} of {}", o.side, o.object)
                            .to_lowercase()
                    )
                    .unwrap_or_default()
            );
        }
        None => text.push_str("  parse: failed\n"),
    }
    for warning in &trace.parse.warnings {
        let _ = writeln!(text, "    warning: {warning}");
    }
    for group in &trace.candidates {
        const SHOWN: usize = 12;
        let mut listed: Vec<String> = group
            .candidates
            .iter()
            .take(SHOWN)
            .map(|c| match &c.dropped {
                Some(why) => format!("{} (dropped: {why})", c.id),
                None => c.id.to_string(),
            })
            .collect();
        if group.candidates.len() > SHOWN {
            let dropped = group
                .candidates
                .iter()
                .filter(|c| c.dropped.is_some())
                .count();
            listed.push(format!(
                "... {} in all, {dropped} dropped as duplicates or by checks",
                group.candidates.len()
            ));
        }
        let _ = writeln!(
            text,
            "  candidates for `{}` ({:?}): [{}]",
            group.name,
            group.mode,
            listed.join(", ")
        );
    }
    for check in &trace.checks {
        let _ = writeln!(
            text,
            "  check: `{}` object {} in frame {:?}: {:?}, {} ({})",
            check.name,
            check.id,
            check.frame,
            check.verdict,
            check.answer,
            if check.kept { "kept" } else { "dropped" }
        );
    }
    for orientation in &trace.orientations {
        let _ = writeln!(
            text,
            "  front of anchor candidate {}: yaw {:.0} deg ({})",
            orientation.anchor, orientation.yaw_deg, orientation.source
        );
    }
    if let Some(orientation) = &trace.orientation {
        let _ = writeln!(
            text,
            "  orientation: object {} faces yaw {:.0} deg ({})",
            orientation.anchor, orientation.yaw_deg, orientation.source
        );
    }
    if let Some(choice) = &trace.choice {
        let ranking: Vec<String> = choice
            .ranking
            .iter()
            .take(5)
            .map(|s| format!("{} ({:.2})", s.id, s.score))
            .collect();
        let chosen = choice
            .chosen
            .map_or("nothing".to_string(), |id| format!("object {id}"));
        let _ = writeln!(
            text,
            "  choice ({}): {chosen}; ranking (id, score; lower is better) [{}]",
            choice.source,
            ranking.join(", ")
        );
        for warning in &choice.warnings {
            let _ = writeln!(text, "    warning: {warning}");
        }
    }
    text
}
