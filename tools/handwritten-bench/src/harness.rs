//! Same-run timing: the two sides are timed alternately, run by run, so that load from
//! other users of this shared 2-core machine falls on both; the median of each is reported.

use std::time::Instant;

pub struct Pair {
    pub core3d: Vec<f64>,
    pub krate: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Runs `a` (core3d) and `b` (crate) alternately `runs` times after one warm-up each;
/// seconds per run.
pub fn pair<A: FnMut(), B: FnMut()>(runs: usize, mut a: A, mut b: B) -> Pair {
    a();
    b();
    let mut p = Pair { core3d: Vec::new(), krate: Vec::new() };
    for i in 0..runs {
        // Alternate which side goes first.
        let mut ta = 0.0;
        let tb;
        let mut time_a = || {
            let t = Instant::now();
            a();
            ta = t.elapsed().as_secs_f64();
        };
        if i % 2 == 0 {
            time_a();
            let t = Instant::now();
            b();
            tb = t.elapsed().as_secs_f64();
        } else {
            let t = Instant::now();
            b();
            tb = t.elapsed().as_secs_f64();
            time_a();
        }
        p.core3d.push(ta);
        p.krate.push(tb);
    }
    p
}

fn human(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.3} s")
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else {
        format!("{:.2} us", s * 1e6)
    }
}

/// Prints one table row: median of each side, ratio crate/core3d, min..max of each.
pub fn report(label: &str, crate_name: &str, mut p: Pair) {
    let (amin, amax) = (
        p.core3d.iter().cloned().fold(f64::INFINITY, f64::min),
        p.core3d.iter().cloned().fold(0.0, f64::max),
    );
    let (bmin, bmax) = (
        p.krate.iter().cloned().fold(f64::INFINITY, f64::min),
        p.krate.iter().cloned().fold(0.0, f64::max),
    );
    let n = p.core3d.len();
    let ma = median(&mut p.core3d);
    let mb = median(&mut p.krate);
    println!(
        "  {label:<44} core3d {:>11}  {crate_name} {:>11}  crate/core3d {:>5.2}x   (n={n}; core3d {}..{}, crate {}..{})",
        human(ma),
        human(mb),
        mb / ma,
        human(amin),
        human(amax),
        human(bmin),
        human(bmax)
    );
}

/// A small deterministic generator (PCG-style LCG), so every run sees the same data.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 32) as u32
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u32() as u64 * n as u64 >> 32) as usize
    }
}
