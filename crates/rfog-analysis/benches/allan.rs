//! `cargo bench -p rfog-analysis`: the overlapping Allan deviation of 1e7 white-noise samples at
//! octave taus (the goal: at most 0.1 s), without and with confidence intervals.
//! Prints the best of a few runs of each stage.

use std::hint::black_box;
use std::time::Instant;

use rfog_analysis::allan::Phase;
use rfog_analysis::synthetic::Gaussian;
use rfog_analysis::{allan_phase, AllanOptions, Kind};

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let v = black_box(f());
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best, out.expect("at least one run"))
}

fn main() {
    let n = 10_000_000;
    let y = Gaussian::new(1).white(n, 1e4, 1.0);
    let fs = 100.0;
    let (t_phase, phase) = best_of(3, || Phase::from_rate(&y, fs).unwrap());
    let max_m = n / 2;
    let ms: Vec<usize> = std::iter::successors(Some(1usize), |m| Some(m * 2))
        .take_while(|&m| m < max_m)
        .collect();
    let (t_dev, devs) = best_of(3, || {
        ms.iter()
            .map(|&m| phase.deviation(Kind::Adev, m).unwrap().value)
            .collect::<Vec<f64>>()
    });
    for &m in &[1usize, 2, 64, 4096, 1 << 20] {
        let (t, _) = best_of(3, || phase.deviation(Kind::Adev, m).unwrap().value);
        println!("  m = {m:8}: {t:.4} s");
    }
    let (t_full, full) = best_of(3, || {
        allan_phase(&phase, &AllanOptions::new(Kind::Adev)).unwrap()
    });
    println!("overlapping ADEV, {n} samples, {} octave taus", ms.len());
    println!("  phase (mean + integration): {:8.4} s", t_phase);
    println!("  deviations:                 {:8.4} s", t_dev);
    println!("  phase + deviations:         {:8.4} s", t_phase + t_dev);
    println!("  deviations + EDF + CI:      {:8.4} s", t_full);
    println!(
        "  σ(τ0) = {:.6}, σ(τ_max) = {:.3e}",
        devs[0],
        full.deviation[full.deviation.len() - 1]
    );
}
