//! Same-run measurements of the code core3d writes by hand, against the maintained crate for
//! each. Usage: handwritten-bench [cdr|ply|tokenizer|all] [runs]. (The k-d tree was measured
//! here too and moved to `kiddo`: results/kdtree.txt is that run.)

mod cdrb;
mod harness;
mod plyb;
mod tok;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("all");
    let runs: usize = args.get(2).and_then(|r| r.parse().ok()).unwrap_or(11);
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("out");
    std::fs::create_dir_all(&dir).unwrap();
    println!("runs per measurement: {runs} (medians; the two sides alternate run by run)");
    if matches!(which, "cdr" | "all") {
        cdrb::run(runs);
    }
    if matches!(which, "ply" | "all") {
        plyb::run(runs, &dir);
    }
    if matches!(which, "tokenizer" | "all") {
        tok::run(runs, &dir);
    }
}
