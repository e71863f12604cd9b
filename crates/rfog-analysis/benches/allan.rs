//! `cargo bench -p rfog-analysis --bench allan`: the overlapping Allan deviation of 1e7
//! white-noise samples (offset 1e4·σ) at octave taus; the goal is at most 0.1 s with
//! no more than one extra buffer the size of the input. Prints the best of five runs of each
//! stage; `benches/allantools_oadev.py` times the Python reference on the same task.

use std::hint::black_box;
use std::time::Instant;

use rfog_analysis::allan::Phase;
use rfog_analysis::synthetic::Gaussian;
use rfog_analysis::{allan_phase, AllanOptions, Kind};

/// Best wall time of `runs` calls of `f` on a fresh `setup()` value (setup not timed).
fn best_of<S, T>(runs: usize, mut setup: impl FnMut() -> S, mut f: impl FnMut(S) -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let input = setup();
        let t = Instant::now();
        let v = black_box(f(input));
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best, out.expect("at least one run"))
}

fn main() {
    let n = 10_000_000;
    let fs = 100.0;
    let y = Gaussian::new(1).white(n, 1e4, 1.0);
    let ms: Vec<usize> = std::iter::successors(Some(1usize), |m| Some(m * 2))
        .take_while(|&m| m <= (n - 1) / 2)
        .collect();
    let octave = |p: &Phase| p.deviations(Kind::Adev, &ms).unwrap();
    let (t_vec, _) = best_of(
        5,
        || y.clone(),
        |v| {
            let p = Phase::from_rate_vec(v, fs).unwrap();
            octave(&p)
        },
    );
    let (t_slice, _) = best_of(
        5,
        || (),
        |()| {
            let p = Phase::from_rate(&y, fs).unwrap();
            octave(&p)
        },
    );
    let phase = Phase::from_rate(&y, fs).unwrap();
    let (t_dev, devs) = best_of(5, || (), |()| octave(&phase));
    let (t_full, full) = best_of(
        5,
        || (),
        |()| allan_phase(&phase, &AllanOptions::new(Kind::Adev)).unwrap(),
    );
    println!(
        "overlapping ADEV of {n} samples at {} octave taus (best of 5):",
        ms.len()
    );
    println!("  owned Vec, integrated in place (no extra buffer): {t_vec:.4} s");
    println!("  borrowed slice (one extra buffer, the phase):     {t_slice:.4} s");
    println!("  deviations only, phase given:                     {t_dev:.4} s");
    println!("  deviations + noise id + EDF + CI, phase given:    {t_full:.4} s");
    println!(
        "  σ(τ0) = {:.6} (expect 1), σ(τ_max)·√m = {:.3}",
        devs[0].value,
        full.deviation[full.deviation.len() - 1] * (*ms.last().unwrap() as f64).sqrt()
    );
}
