//! A progress line on stderr while a run reads frames.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Counts frames read by the sources and shows them on stderr (a redrawn line on a terminal,
/// a log line every few seconds otherwise).
pub(crate) struct Progress {
    pub(crate) frames: Arc<AtomicU64>,
    done: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Progress {
    pub(crate) fn start(enabled: bool, expected: Option<u64>) -> Self {
        let frames = Arc::new(AtomicU64::new(0));
        let done = Arc::new(AtomicBool::new(false));
        let thread = enabled.then(|| {
            let frames = frames.clone();
            let done = done.clone();
            std::thread::spawn(move || show(&frames, &done, expected))
        });
        Self {
            frames,
            done,
            thread,
        }
    }

    pub(crate) fn finish(mut self) {
        self.done.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn line(frames: u64, expected: Option<u64>, started: Instant) -> String {
    let rate = frames as f64 / started.elapsed().as_secs_f64().max(1e-9);
    match expected {
        Some(total) if total > 0 => {
            let width = 30;
            let filled = ((frames.min(total) * width) / total) as usize;
            format!(
                "frames [{}{}] {frames}/{total} {rate:.1}/s",
                "#".repeat(filled),
                "-".repeat(width as usize - filled)
            )
        }
        _ => format!("frames {frames} {rate:.1}/s"),
    }
}

fn show(frames: &AtomicU64, done: &AtomicBool, expected: Option<u64>) {
    let started = Instant::now();
    // One updating line on a terminal; nothing when stderr is piped (the run's summary line
    // says how many frames went through).
    if !std::io::stderr().is_terminal() {
        return;
    }
    while !done.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(100));
        let count = frames.load(Ordering::SeqCst);
        eprint!("\r{}", line(count, expected, started));
        let _ = std::io::stderr().flush();
    }
    let count = frames.load(Ordering::SeqCst);
    eprintln!("\r{}", line(count, expected, started));
}
