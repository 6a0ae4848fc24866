//! Seeded sampling that gives the same numbers natively and in wasm: ChaCha8 for bits and `libm`
//! for every transcendental function (the platform `sin`/`exp` may differ in the last ulp).

use rand::{Rng as _, SeedableRng};

/// The generator every environment uses; portable and reproducible across targets.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator from a seed.
pub fn rng(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// Mixes a base seed and an index into an independent seed (SplitMix64 finaliser), so episode
/// `i` of a dataset does not depend on how many numbers episode `i - 1` drew.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in `[lo, hi)`.
pub fn uniform(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.random::<f32>()
}

/// Uniform index in `0..n` (n > 0).
pub fn index(rng: &mut Rng, n: usize) -> usize {
    rng.random_range(0..n)
}

/// Standard normal by Box–Muller.
pub fn normal(rng: &mut Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1], so ln is finite
    let u2 = rng.random::<f64>();
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
}

/// Normal(mean, std) truncated to `[lo, hi]` by rejection.
pub fn truncated_normal(rng: &mut Rng, mean: f64, std: f64, lo: f64, hi: f64) -> f64 {
    loop {
        let x = mean + std * normal(rng);
        if (lo..=hi).contains(&x) {
            return x;
        }
    }
}

/// Von Mises(mu, kappa) on the circle, by Best & Fisher's (1979) rejection sampler.
pub fn von_mises(rng: &mut Rng, mu: f64, kappa: f64) -> f64 {
    use std::f64::consts::PI;
    let a = 1.0 + libm::sqrt(1.0 + 4.0 * kappa * kappa);
    let b = (a - libm::sqrt(2.0 * a)) / (2.0 * kappa);
    let r = (1.0 + b * b) / (2.0 * b);
    loop {
        let u1 = rng.random::<f64>();
        let u2 = 1.0 - rng.random::<f64>();
        let u3 = rng.random::<f64>();
        let z = libm::cos(PI * u1);
        let f = (1.0 + r * z) / (r + z);
        let c = kappa * (r - f);
        if c * (2.0 - c) - u2 > 0.0 || libm::log(c / u2) + 1.0 - c >= 0.0 {
            let theta = libm::acos(f.clamp(-1.0, 1.0));
            let theta = if u3 < 0.5 { -theta } else { theta };
            return wrap_angle(mu + theta);
        }
    }
}

/// Wraps an angle into `(-π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test;

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn von_mises_concentrates_around_its_mean() {
        let mut r = rng(7);
        let n = 20_000;
        let (mut s, mut c) = (0.0, 0.0);
        for _ in 0..n {
            let t = von_mises(&mut r, 0.5, 5.0);
            s += libm::sin(t);
            c += libm::cos(t);
        }
        let mean = libm::atan2(s, c);
        // E[cos(θ − μ)] = I1(κ)/I0(κ) ≈ 0.8934 for κ = 5.
        let resultant = libm::sqrt(s * s + c * c) / n as f64;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
        assert!((resultant - 0.8934).abs() < 0.01, "resultant {resultant}");
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn truncated_normal_stays_in_range() {
        let mut r = rng(3);
        for _ in 0..10_000 {
            let x = truncated_normal(&mut r, 1.0, 0.4, 0.2, 1.8);
            assert!((0.2..=1.8).contains(&x));
        }
    }
}
