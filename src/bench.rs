//! Benchmarks (filled in below).
pub fn run_named(_which: &str, _frames: u64) -> anyhow::Result<String> {
    Ok(String::new())
}
