//! A trajectory's latents as the page draws them: projected on their two principal components,
//! with how much of the variance those hold and how straight the path is (the mean cosine of
//! successive latent velocities, L_curv's statistic).

use serde::Serialize;

use crate::{Error, Result};

/// Power-iteration steps per component (at most; it stops once the vector settles).
const POWER_STEPS: usize = 200;

/// A latent path, projected.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct LatentPath {
    /// The path on its first two principal components (`n × 2`, flat).
    pub points: Vec<f32>,
    /// The fraction of the path's variance each of the two components holds.
    pub explained: [f64; 2],
    /// Mean cosine between successive velocities ([`sequence_cosines`](super::curvature::sequence_cosines):
    /// pairs whose velocities are both non-zero); `None` when there is no such pair.
    pub mean_cosine: Option<f64>,
}

/// The principal-component projection and straightness of `n` latents of size `d` (`z`, flat).
pub fn latent_path(z: &[f32], n: usize, d: usize) -> Result<LatentPath> {
    if n == 0 || d == 0 || z.len() != n * d {
        return Err(Error::InvalidArgument(format!("{} latent values are not {n} latents of {d}", z.len())));
    }
    if z.iter().any(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument("a latent has a NaN or infinite value".into()));
    }
    let at = |t: usize, k: usize| f64::from(z[t * d + k]);
    let mean: Vec<f64> = (0..d).map(|k| (0..n).map(|t| at(t, k)).sum::<f64>() / n as f64).collect();
    let x: Vec<f64> = (0..n * d).map(|i| at(i / d, i % d) - mean[i % d]).collect();
    let mut cov = vec![0f64; d * d];
    for row in x.chunks_exact(d) {
        for a in 0..d {
            for b in 0..d {
                cov[a * d + b] += row[a] * row[b];
            }
        }
    }
    let total: f64 = (0..d).map(|a| cov[a * d + a]).sum();
    let mut comps: Vec<Vec<f64>> = Vec::with_capacity(2);
    let mut variances = [0f64; 2];
    for (c, variance) in variances.iter_mut().enumerate() {
        // A fixed, dense start, so that the projection is reproducible.
        let mut v: Vec<f64> = (0..d).map(|k| ((k + 1 + c) as f64).sin()).collect();
        let mut lambda = 0.0;
        for _ in 0..POWER_STEPS {
            let w: Vec<f64> = (0..d).map(|a| (0..d).map(|b| cov[a * d + b] * v[b]).sum()).collect();
            lambda = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            if lambda < 1e-12 {
                break;
            }
            let moved: f64 = w.iter().zip(&v).map(|(q, p)| (q / lambda - p).powi(2)).sum();
            v = w.iter().map(|q| q / lambda).collect();
            if moved < 1e-24 {
                break; // settled to rounding
            }
        }
        for a in 0..d {
            for b in 0..d {
                cov[a * d + b] -= lambda * v[a] * v[b];
            }
        }
        *variance = lambda;
        comps.push(v);
    }
    let points = x
        .chunks_exact(d)
        .flat_map(|row| comps.iter().map(move |c| row.iter().zip(c).map(|(a, b)| a * b).sum::<f64>() as f32))
        .collect();
    // L_curv's statistic, as `curvature` and training take it (its masking of resting pairs too).
    let rows: Vec<Vec<f32>> = z.chunks_exact(d).map(<[f32]>::to_vec).collect();
    let cosines = super::curvature::sequence_cosines(&rows)?;
    Ok(LatentPath {
        points,
        explained: if total > 0.0 { [variances[0] / total, variances[1] / total] } else { [0.0, 0.0] },
        mean_cosine: (!cosines.is_empty())
            .then(|| cosines.iter().map(|&c| f64::from(c)).sum::<f64>() / cosines.len() as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_straight_path_in_a_plane_is_found_on_its_first_component() {
        // Points along (1, 2, 0, 0) with a small wobble along (0, 0, 1, 0): PC1 holds nearly all.
        let n = 9;
        let z: Vec<f32> = (0..n)
            .flat_map(|t| {
                let s = t as f32;
                [s, 2.0 * s, if t % 2 == 0 { 0.05 } else { -0.05 }, 0.0]
            })
            .collect();
        let p = latent_path(&z, n, 4).unwrap();
        assert!(p.explained[0] > 0.99 && p.explained[0] + p.explained[1] <= 1.0 + 1e-9, "{:?}", p.explained);
        // Projected on PC1, the points are evenly spaced along a line through the mean.
        let first: Vec<f32> = p.points.chunks(2).map(|q| q[0].abs()).collect();
        assert!((first[0] - first[n - 1]).abs() < 1e-3 && first[n / 2] < 1e-2, "{first:?}");
        assert!(p.mean_cosine.unwrap() > 0.99, "{:?}", p.mean_cosine);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn a_path_that_turns_back_has_a_negative_mean_cosine_and_bad_input_is_refused() {
        let z = [0f32, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let p = latent_path(&z, 4, 2).unwrap();
        assert!((p.mean_cosine.unwrap() + 1.0).abs() < 1e-9, "{:?}", p.mean_cosine);
        assert!(latent_path(&z, 3, 2).is_err());
        assert!(latent_path(&[f32::NAN, 0.0], 1, 2).is_err());
        assert_eq!(latent_path(&[1.0, 2.0], 1, 2).unwrap().mean_cosine, None);
    }
}
