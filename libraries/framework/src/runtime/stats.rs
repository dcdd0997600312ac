//! Per-node counters and the `--stats` table.

use std::fmt::Write;
use std::time::Duration;

/// What one node did during a run (summed over its replicas).
#[derive(Clone, Debug, Default)]
pub struct NodeStats {
    pub node: String,
    pub kind: String,
    pub replicas: u32,
    /// Messages processed (inputs for operators, `next` calls that produced for sources).
    pub messages: u64,
    /// Time spent inside the operator, excluding time blocked on outputs.
    pub busy: Duration,
    /// Time spent waiting for input.
    pub blocked_on_input: Duration,
    /// Time spent waiting for downstream channels to have room (backpressure).
    pub blocked_on_output: Duration,
    /// Per-message processing latency, for percentiles.
    pub latencies: Vec<Duration>,
    /// Queued inputs dropped unprocessed because the run was interrupted (Ctrl-C).
    pub dropped: u64,
}

impl NodeStats {
    pub fn new(node: &str, kind: &str, replicas: u32) -> Self {
        Self {
            node: node.to_string(),
            kind: kind.to_string(),
            replicas,
            ..Self::default()
        }
    }

    pub(crate) fn record(&mut self, latency: Duration) {
        self.messages += 1;
        self.busy += latency;
        self.latencies.push(latency);
    }

    pub(crate) fn absorb(&mut self, other: NodeStats) {
        self.messages += other.messages;
        self.busy += other.busy;
        self.blocked_on_input += other.blocked_on_input;
        self.blocked_on_output += other.blocked_on_output;
        self.latencies.extend(other.latencies);
        self.dropped += other.dropped;
    }

    /// The `q`-quantile (0..=1) of the latencies, nearest rank.
    pub fn latency_quantile(&self, q: f64) -> Duration {
        quantile(&self.latencies, q)
    }
}

/// Nearest-rank quantile: the smallest value with at least `q` of the values at or below it.
pub fn quantile(values: &[Duration], q: f64) -> Duration {
    if values.is_empty() {
        return Duration::ZERO;
    }
    let mut sorted = values.to_vec();
    sorted.sort_unstable();
    let rank = (q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn ms(duration: Duration) -> String {
    format!("{:.1}", duration.as_secs_f64() * 1e3)
}

/// A text table, one row per node.
pub fn format_table(stats: &[NodeStats], elapsed: Duration) -> String {
    let headers = [
        "node",
        "kind",
        "repl",
        "msgs",
        "busy ms",
        "p50 ms",
        "p95 ms",
        "in-wait ms",
        "out-wait ms",
    ];
    let rows: Vec<[String; 9]> = stats
        .iter()
        .map(|s| {
            [
                s.node.clone(),
                s.kind.clone(),
                s.replicas.to_string(),
                s.messages.to_string(),
                ms(s.busy),
                ms(s.latency_quantile(0.5)),
                ms(s.latency_quantile(0.95)),
                ms(s.blocked_on_input),
                ms(s.blocked_on_output),
            ]
        })
        .collect();
    let mut widths: Vec<usize> = headers.iter().map(|h| h.len()).collect();
    for row in &rows {
        for (width, cell) in widths.iter_mut().zip(row) {
            *width = (*width).max(cell.len());
        }
    }
    let mut table = String::new();
    let line = |table: &mut String, cells: &[&str]| {
        for (i, (cell, width)) in cells.iter().zip(&widths).enumerate() {
            if i < 2 {
                let _ = write!(table, "{cell:<width$}  ");
            } else {
                let _ = write!(table, "{cell:>width$}  ");
            }
        }
        let trimmed = table.trim_end().len();
        table.truncate(trimmed);
        table.push('\n');
    };
    line(&mut table, &headers);
    for row in &rows {
        let cells: Vec<&str> = row.iter().map(String::as_str).collect();
        line(&mut table, &cells);
    }
    let _ = writeln!(
        table,
        "wall time {:.2} s (wait times are summed over replicas)",
        elapsed.as_secs_f64()
    );
    table
}

/// The table's numbers as JSON, for scripts: one object per node plus the wall time.
pub fn to_json(stats: &[NodeStats], elapsed: Duration) -> serde_json::Value {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let nodes: Vec<serde_json::Value> = stats
        .iter()
        .map(|s| {
            serde_json::json!({
                "node": s.node,
                "kind": s.kind,
                "replicas": s.replicas,
                "messages": s.messages,
                "busy_ms": ms(s.busy),
                "p50_ms": ms(s.latency_quantile(0.5)),
                "p95_ms": ms(s.latency_quantile(0.95)),
                "in_wait_ms": ms(s.blocked_on_input),
                "out_wait_ms": ms(s.blocked_on_output),
                "dropped": s.dropped,
            })
        })
        .collect();
    serde_json::json!({ "wall_ms": ms(elapsed), "nodes": nodes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let values: Vec<Duration> = [5, 1, 4, 2, 3]
            .iter()
            .map(|&ms| Duration::from_millis(ms))
            .collect();
        assert_eq!(quantile(&values, 0.5), Duration::from_millis(3));
        assert_eq!(quantile(&values, 0.95), Duration::from_millis(5));
        assert_eq!(quantile(&values, 0.0), Duration::from_millis(1));
        assert_eq!(quantile(&[], 0.5), Duration::ZERO);
    }

    #[test]
    fn table_has_a_row_per_node() {
        let mut stats = NodeStats::new("masks", "mask_generator/geometric", 2);
        stats.record(Duration::from_millis(10));
        let table = format_table(&[stats], Duration::from_secs(1));
        assert!(table.lines().nth(1).unwrap().starts_with("masks"));
        assert!(table.contains("10.0"));
    }

    #[test]
    fn json_holds_the_table_numbers() {
        let mut stats = NodeStats::new("merge", "merger", 2);
        stats.record(Duration::from_millis(4));
        stats.record(Duration::from_millis(2));
        stats.blocked_on_input = Duration::from_millis(7);
        let json = to_json(&[stats], Duration::from_millis(1500));
        assert_eq!(json["wall_ms"], 1500.0);
        let node = &json["nodes"][0];
        assert_eq!(
            (&node["node"], &node["replicas"], &node["messages"]),
            (
                &serde_json::json!("merge"),
                &serde_json::json!(2),
                &serde_json::json!(2)
            )
        );
        assert_eq!(node["busy_ms"], 6.0);
        assert_eq!(node["p50_ms"], 2.0);
        assert_eq!(node["p95_ms"], 4.0);
        assert_eq!(node["in_wait_ms"], 7.0);
        assert_eq!(node["out_wait_ms"], 0.0);
    }
}
