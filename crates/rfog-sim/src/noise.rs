//! Seeded random sources of the twin: a named generator (xoshiro256++) handing out 16-bit draws,
//! turned into centred uniforms (laser phase-noise increments) and standard normals.
//!
//! Normals come from a fixed table of 65 536 standard-normal values (Box-Muller from a fixed
//! seed, standardized to mean 0 and variance 1) indexed by 16 random bits: a draw is then a
//! shift, a mask and a load, which the per-period noise of the `fast` engine needs. Every noise
//! term of the twin enters the output through sums of many such draws (the loop filter, the
//! output accumulation), where the fixed table is indistinguishable from a gaussian source.
//!
//! A source can be *mirrored* ([`NoiseSource::mirror`]): the same draws, negated. A twin built
//! mirrored (`Gyro::new_mirrored`) is the antithetic partner of the twin with the same seed: the
//! noise's odd-order effects cancel in the mean of the pair, which measures a noisy mean tens
//! of times more precisely for the same simulated time (the engines' agreement tests use it).

use std::sync::OnceLock;

use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const TABLE_BITS: u32 = 16;
const TABLE_LEN: usize = 1 << TABLE_BITS;

/// A seeded source of 16-bit draws.
#[derive(Debug, Clone)]
pub struct NoiseSource {
    rng: Xoshiro256PlusPlus,
    bits: u64,
    left: u32,
    normals: &'static [f64],
    /// +1, or -1 when mirrored (applied to the uniforms; the normals come from a negated table).
    sign: f64,
}

impl NoiseSource {
    /// A source for `seed` and a stream name (each purpose gets its own stream).
    pub fn new(seed: u64, stream: &str) -> Self {
        let mixed = stream.bytes().fold(seed ^ 0x9E37_79B9_7F4A_7C15, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
        });
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(mixed),
            bits: 0,
            left: 0,
            normals: normal_table(false),
            sign: 1.0,
        }
    }

    /// Negates every draw from now on (the antithetic source; see the module notes). The
    /// uniforms are symmetric on their grid, so the mirrored ones have the same distribution.
    pub fn mirror(&mut self) {
        self.sign = -self.sign;
        self.normals = normal_table(self.sign < 0.0);
    }

    #[inline(always)]
    fn next16(&mut self) -> usize {
        if self.left == 0 {
            self.bits = self.rng.next_u64();
            self.left = 4;
        }
        let v = (self.bits & 0xFFFF) as usize;
        self.bits >>= 16;
        self.left -= 1;
        v
    }

    /// Four standard normal draws from one 64-bit draw.
    #[inline(always)]
    pub fn normal4(&mut self) -> [f64; 4] {
        let bits = self.rng.next_u64();
        // Written out: `array::map` is not inlined into the fast engine's loop.
        let at = |i: u32| self.normals[((bits >> (16 * i)) & 0xFFFF) as usize];
        [at(0), at(1), at(2), at(3)]
    }

    /// Uniform on (-1/2, 1/2) in 2¹⁶ steps; variance 1/12.
    #[cfg(test)]
    pub fn centred_uniform(&mut self) -> f64 {
        self.sign * to_centred(self.next16())
    }

    /// Fills `out` with `scale` times centred uniforms, four per 64 random bits.
    pub fn fill_centred_uniform(&mut self, out: &mut [f64], scale: f64) {
        let scale = self.sign * scale;
        let mut chunks = out.chunks_exact_mut(4);
        for chunk in &mut chunks {
            let bits = self.rng.next_u64();
            for (i, v) in chunk.iter_mut().enumerate() {
                *v = scale * to_centred(((bits >> (16 * i)) & 0xFFFF) as usize);
            }
        }
        for v in chunks.into_remainder() {
            *v = scale * to_centred(self.next16());
        }
    }

    /// A standard normal draw (from the fixed table).
    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        self.normals[self.next16()]
    }
}

#[inline(always)]
fn to_centred(bits16: usize) -> f64 {
    (bits16 as f64 + 0.5) * (1.0 / TABLE_LEN as f64) - 0.5
}

/// The table of standard normals, built once per process from a fixed seed, or its negation.
fn normal_table(negated: bool) -> &'static [f64] {
    static TABLE: OnceLock<Box<[f64]>> = OnceLock::new();
    static NEGATED: OnceLock<Box<[f64]>> = OnceLock::new();
    if negated {
        return NEGATED.get_or_init(|| normal_table(false).iter().map(|v| -v).collect());
    }
    TABLE.get_or_init(|| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x005E_ED0F_4F06);
        let mut unit = || ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
        let mut values: Vec<f64> = (0..TABLE_LEN / 2)
            .flat_map(|_| {
                let (u1, u2) = (unit(), unit());
                let r = (-2.0 * u1.ln()).sqrt();
                let a = 2.0 * std::f64::consts::PI * u2;
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        values.iter_mut().for_each(|v| *v = (*v - mean) / sd);
        values.into_boxed_slice()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_determinism() {
        let mut a = NoiseSource::new(7, "x");
        let mut b = NoiseSource::new(7, "x");
        let mut c = NoiseSource::new(7, "y");
        let n = 400_000;
        let (mut s1, mut s2, mut s4, mut u2, mut same) = (0.0, 0.0, 0.0, 0.0, 0);
        for _ in 0..n {
            let x = a.normal();
            assert_eq!(x, b.normal());
            if x == c.normal() {
                same += 1;
            }
            s1 += x;
            s2 += x * x;
            s4 += x.powi(4);
            let u = a.centred_uniform();
            assert_eq!(u, b.centred_uniform());
            u2 += u * u;
        }
        let n = f64::from(n);
        assert!((s1 / n).abs() < 0.01);
        assert!((s2 / n - 1.0).abs() < 0.01);
        assert!((s4 / n - 3.0).abs() < 0.1, "kurtosis {}", s4 / n);
        assert!((u2 / n - 1.0 / 12.0).abs() < 0.001);
        assert!(same < 100, "{same}");
    }

    #[test]
    fn a_mirrored_source_negates_every_draw() {
        let mut a = NoiseSource::new(3, "x");
        let mut b = NoiseSource::new(3, "x");
        b.mirror();
        let (mut ua, mut ub) = ([0.0; 7], [0.0; 7]);
        for _ in 0..1000 {
            assert_eq!(a.normal(), -b.normal());
            assert_eq!(a.centred_uniform(), -b.centred_uniform());
            let (x, y) = (a.normal4(), b.normal4());
            assert_eq!(x.map(|v| -v), y);
            a.fill_centred_uniform(&mut ua, 0.3);
            b.fill_centred_uniform(&mut ub, 0.3);
            assert_eq!(ua.map(|v| -v), ub);
        }
    }
}
