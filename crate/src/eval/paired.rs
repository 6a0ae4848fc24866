//! Two models on the same pairs: each one's success with its 95 % interval, and the paired
//! (exact) McNemar test of one against the other, which counts only the pairs where they differ.

use serde::Serialize;

use crate::{Error, Result};

/// z of a two-sided 95 % normal interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Wilson's 95 % score interval of a success rate of `k` in `n` (in [0, 1]; `(0, 1)` for n = 0).
/// Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 % or 100 %.
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// One-sided exact McNemar p that the first model is the better: P(X ≥ `only_first`) for X ~
/// Binomial(`only_first` + `only_second`, ½), the discordant pairs' split were both models equal
/// (1 when no pair is discordant).
pub fn mcnemar_one_sided(only_first: usize, only_second: usize) -> f64 {
    let n = only_first + only_second;
    // Σ_{i ≥ k} C(n, i) / 2ⁿ in logs, so n in the thousands neither overflows nor underflows early.
    let ln_choose = |i: usize| ln_factorial(n) - ln_factorial(i) - ln_factorial(n - i);
    let ln_half_n = n as f64 * std::f64::consts::LN_2;
    let p: f64 = (only_first..=n).map(|i| (ln_choose(i) - ln_half_n).exp()).sum();
    p.min(1.0)
}

fn ln_factorial(n: usize) -> f64 {
    (2..=n).map(|i| (i as f64).ln()).sum()
}

/// One model's success on the pairs: count, rate and its 95 % interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rate {
    /// Episodes that succeeded.
    pub successes: usize,
    /// Episodes.
    pub episodes: usize,
    /// successes / episodes.
    pub rate: f64,
    /// Wilson's 95 % interval of the rate.
    pub ci95: (f64, f64),
}

impl Rate {
    /// The rate of `success` (one flag per episode).
    pub fn of(success: &[bool]) -> Rate {
        let k = success.iter().filter(|&&s| s).count();
        let n = success.len();
        Rate { successes: k, episodes: n, rate: k as f64 / n.max(1) as f64, ci95: wilson_interval(k, n) }
    }
}

/// The first model against the second on the same episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Paired {
    /// The first model's success.
    pub first: Rate,
    /// The second model's.
    pub second: Rate,
    /// Episodes only the first solved.
    pub only_first: usize,
    /// Episodes only the second solved.
    pub only_second: usize,
    /// One-sided exact McNemar p that the first is the better.
    pub p_first_better: f64,
    /// One-sided exact McNemar p that the second is the better.
    pub p_second_better: f64,
}

impl Paired {
    /// Compares per-episode successes of two models on the same episodes, in the same order.
    pub fn of(first: &[bool], second: &[bool]) -> Result<Paired> {
        if first.len() != second.len() {
            return Err(Error::InvalidArgument(format!(
                "paired comparison needs the same episodes: {} against {}",
                first.len(),
                second.len()
            )));
        }
        let only_first = first.iter().zip(second).filter(|&(&a, &b)| a && !b).count();
        let only_second = first.iter().zip(second).filter(|&(&a, &b)| !a && b).count();
        Ok(Paired {
            first: Rate::of(first),
            second: Rate::of(second),
            only_first,
            only_second,
            p_first_better: mcnemar_one_sided(only_first, only_second),
            p_second_better: mcnemar_one_sided(only_second, only_first),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_its_closed_form_at_known_points() {
        // 50 of 100: 0.5 ± 1.96·√(0.25/100 + 1.96²/40000) / (1 + 1.96²/100).
        let (lo, hi) = wilson_interval(50, 100);
        assert!((lo - 0.403_831).abs() < 1e-5 && (hi - 0.596_169).abs() < 1e-5, "{lo} {hi}");
        let (lo, hi) = wilson_interval(0, 20);
        assert!(lo == 0.0 && (hi - 0.161_125).abs() < 1e-5, "{hi}");
        let (lo, hi) = wilson_interval(20, 20);
        assert!((lo - 0.838_875).abs() < 1e-5 && hi == 1.0, "{lo}");
    }

    #[test]
    fn mcnemar_is_the_binomial_tail_of_the_discordant_pairs() {
        // 8 against 2 discordant: P(X ≥ 8 | 10, ½) = (45 + 10 + 1) / 1024.
        assert!((mcnemar_one_sided(8, 2) - 56.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar_one_sided(2, 8) - 1013.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_one_sided(0, 0), 1.0);
        // Large counts stay finite and tiny.
        let p = mcnemar_one_sided(600, 400);
        assert!(p > 0.0 && p < 1e-9, "{p}");
    }

    #[test]
    fn paired_counts_discordant_episodes_and_refuses_different_lengths() {
        let a = [true, true, false, true, false];
        let b = [true, false, false, false, true];
        let p = Paired::of(&a, &b).unwrap();
        assert_eq!((p.only_first, p.only_second, p.first.successes, p.second.successes), (2, 1, 3, 2));
        assert!((p.p_first_better - 0.5).abs() < 1e-12 && (p.p_second_better - 0.875).abs() < 1e-12);
        let err = Paired::of(&a, &b[..4]).unwrap_err().to_string();
        assert!(err.contains("same episodes"), "{err}");
    }
}
