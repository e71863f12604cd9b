//! Equivalent degrees of freedom: Greenhall and Riley's algorithm ("Uncertainty of stability
//! variances based on finite differences", 2004) for the Allan, modified Allan, time and
//! Hadamard deviations, and NIST SP 1065 Table 7 for the total deviation.

use super::kernels::Kind;

/// The generalized autocovariance sw(t) of Greenhall's eq. (7) for noise exponent α.
fn sw(t: f64, alpha: i32) -> f64 {
    let a = t.abs();
    let log = |p: i32| if t == 0.0 { 0.0 } else { t.powi(p) * a.ln() };
    match alpha {
        2 => -a,
        1 => log(2),
        0 => a.powi(3),
        -1 => log(4),
        -2 => a.powi(5),
        -3 => log(6),
        _ => a.powi(7),
    }
}

/// eq. (8): F = ∞ is the limit of an unmodified variance at large m.
fn sx(t: f64, f: Option<f64>, alpha: i32) -> f64 {
    match f {
        None => sw(t, alpha + 2),
        Some(f) => f * f * (2.0 * sw(t, alpha) - sw(t - 1.0 / f, alpha) - sw(t + 1.0 / f, alpha)),
    }
}

/// eq. (9): the d-th difference of sx, weights (-1)^k C(2d, d+k).
fn sz(t: f64, f: Option<f64>, alpha: i32, d: u32) -> f64 {
    let weights: &[f64] = match d {
        1 => &[2.0, -1.0],
        2 => &[6.0, -4.0, 1.0],
        _ => &[20.0, -15.0, 6.0, -1.0],
    };
    weights
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let k = k as f64;
            if k == 0.0 {
                w * sx(t, f, alpha)
            } else {
                w * (sx(t - k, f, alpha) + sx(t + k, f, alpha))
            }
        })
        .sum()
}

/// eq. (10).
fn basic_sum(j: f64, mm: f64, s: f64, f: Option<f64>, alpha: i32, d: u32) -> f64 {
    let first = sz(0.0, f, alpha, d).powi(2);
    let second = (1.0 - j / mm) * sz(j / s, f, alpha, d).powi(2);
    let third: f64 = (1..j as usize)
        .map(|i| {
            let i = i as f64;
            2.0 * (1.0 - i / mm) * sz(i / s, f, alpha, d).powi(2)
        })
        .sum();
    first + second + third
}

/// Table 1 (modified variances), (a0, a1) by α (2 ... -4) and d (1 ... 3).
fn table1(alpha: i32, d: u32) -> (f64, f64) {
    const T: [[(f64, f64); 3]; 7] = [
        [
            (2.0 / 3.0, 1.0 / 3.0),
            (7.0 / 9.0, 1.0 / 2.0),
            (22.0 / 25.0, 2.0 / 3.0),
        ],
        [(0.840, 0.345), (0.997, 0.616), (1.141, 0.843)],
        [(1.079, 0.368), (1.033, 0.607), (1.184, 0.848)],
        [(f64::NAN, f64::NAN), (1.048, 0.534), (1.180, 0.816)],
        [(f64::NAN, f64::NAN), (1.302, 0.535), (1.175, 0.777)],
        [(f64::NAN, f64::NAN), (f64::NAN, f64::NAN), (1.194, 0.703)],
        [(f64::NAN, f64::NAN), (f64::NAN, f64::NAN), (1.489, 0.702)],
    ];
    T[(2 - alpha) as usize][d as usize - 1]
}

/// Table 2 (unmodified variances).
fn table2(alpha: i32, d: u32) -> (f64, f64) {
    const T: [[(f64, f64); 3]; 7] = [
        [
            (3.0 / 2.0, 1.0 / 2.0),
            (35.0 / 18.0, 1.0),
            (231.0 / 100.0, 3.0 / 2.0),
        ],
        [(78.6, 25.2), (790.0, 410.0), (9950.0, 6520.0)],
        [
            (2.0 / 3.0, 1.0 / 6.0),
            (2.0 / 3.0, 1.0 / 3.0),
            (7.0 / 9.0, 1.0 / 2.0),
        ],
        [(f64::NAN, f64::NAN), (0.852, 0.375), (0.997, 0.617)],
        [(f64::NAN, f64::NAN), (1.079, 0.368), (1.033, 0.607)],
        [(f64::NAN, f64::NAN), (f64::NAN, f64::NAN), (1.053, 0.553)],
        [(f64::NAN, f64::NAN), (f64::NAN, f64::NAN), (1.302, 0.535)],
    ];
    T[(2 - alpha) as usize][d as usize - 1]
}

/// Table 3 (α = 1, unmodified), (b0, b1) by d.
fn table3(d: u32) -> (f64, f64) {
    [(6.0, 4.0), (15.23, 12.0), (47.8, 40.0)][d as usize - 1]
}

/// Greenhall's EDF of an overlapping (stride 1) variance of difference order `d`, averaging
/// factor `m`, `n` phase points, noise α (must satisfy α + 2d > 1), modified or not.
pub fn greenhall(alpha: i32, d: u32, m: usize, n: usize, modified: bool) -> f64 {
    const J_MAX: f64 = 100.0;
    let mf = m as f64;
    let f = if modified { 1.0 } else { mf };
    let s = mf;
    let l = mf / f + mf * d as f64;
    let mm = 1.0 + (s * (n as f64 - l) / mf).floor();
    let j = mm.min((d as f64 + 1.0) * s);
    let r = mm / s;
    // eq. (13), exact: F is the filter factor of both the normalization and the sum.
    let exact = |f: Option<f64>| {
        1.0 / (basic_sum(j, mm, s, f, alpha, d) / (sz(0.0, f, alpha, d).powi(2) * mm))
    };
    // Few terms compared with J_max: the sum at J_max with a rescaled stride.
    let small_r = |f: Option<f64>, scale: f64| {
        1.0 / (basic_sum(J_MAX, J_MAX, J_MAX / r, f, alpha, d) / (scale * J_MAX))
    };
    let table = |(a0, a1): (f64, f64), scale: f64| 1.0 / ((a0 - a1 / r) / (scale * r));
    let dd = d as f64;
    if modified {
        if j <= J_MAX {
            exact(Some(1.0))
        } else if r > dd + 1.0 {
            table(table1(alpha, d), 1.0)
        } else {
            small_r(Some(1.0), sz(0.0, Some(1.0), alpha, d).powi(2))
        }
    } else if alpha <= 0 {
        if j <= J_MAX {
            exact((mf * (dd + 1.0) <= J_MAX).then_some(mf))
        } else if r > dd + 1.0 {
            table(table2(alpha, d), 1.0)
        } else {
            small_r(None, sz(0.0, None, alpha, d).powi(2))
        }
    } else if alpha == 1 {
        let (b0, b1) = table3(d);
        let scale = (b0 + b1 * mf.ln()).powi(2);
        if j <= J_MAX {
            exact(Some(mf))
        } else if r > dd + 1.0 {
            table(table2(alpha, d), scale)
        } else {
            small_r(Some(J_MAX / r), scale)
        }
    } else if r.ceil() <= dd {
        // α = 2 with very few terms: Greenhall's exact sum, eq. (13).
        exact(Some(mf))
    } else {
        let a0 = binomial(4 * d, 2 * d) / binomial(2 * d, d).powi(2);
        1.0 / ((a0 - dd / 2.0 / r) / mm)
    }
}

fn binomial(n: u32, k: u32) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// EDF of the total deviation, NIST SP 1065 Table 7: b·(N/m) - c for α = 0, -1, -2; other α
/// fall back to the Table 5 approximation of the overlapping Allan deviation.
pub fn total(alpha: i32, m: usize, n: usize) -> f64 {
    let (nf, mf) = (n as f64, m as f64);
    match alpha {
        0 => 1.50 * nf / mf,
        -1 => 1.17 * nf / mf - 0.22,
        -2 => 0.93 * nf / mf - 0.36,
        _ => simple(alpha, m, n),
    }
}

/// NIST SP 1065 Table 5: approximate EDF of the overlapping Allan variance.
fn simple(alpha: i32, m: usize, n: usize) -> f64 {
    let (n, m) = (n as f64, m as f64);
    match alpha {
        2 => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
        1 => {
            let a = (n - 1.0) / (2.0 * m);
            let b = (2.0 * m + 1.0) * (n - 1.0) / 4.0;
            (a.ln() * b.ln()).sqrt().exp()
        }
        _ => n - 1.0,
    }
}

/// Valid noise exponents for a kind: α + 2d > 1 and α ≤ 2.
pub fn alpha_range(kind: Kind) -> (i32, i32) {
    (2 - 2 * kind.difference_order() as i32, 2)
}

/// EDF of `kind` at averaging factor `m` for `n` phase points and noise α (already inside
/// [`alpha_range`]).
pub fn edf(kind: Kind, alpha: i32, m: usize, n: usize) -> f64 {
    let d = kind.difference_order();
    match kind {
        Kind::Adev | Kind::Hdev => greenhall(alpha, d, m, n, false),
        Kind::Mdev | Kind::Tdev => greenhall(alpha, d, m, n, true),
        Kind::Totdev => total(alpha, m, n),
    }
}
