//! The paper's reference figures (Table 1: ResNet from scratch, GD, their environments at
//! 224 px), for the tables and the page to show beside our own. A reference, not an identity:
//! the paper's latents are 1 × 384 (global) or 14 × 14 × 8 (spatial), ours far smaller.

use serde::Serialize;

use crate::env::EnvKind;

/// One row of the paper's Table 1: planning success, %.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct PaperRow {
    /// Open-loop success, %.
    pub open_loop: f64,
    /// MPC success, %.
    pub mpc: f64,
}

/// The paper's row for `env`'s straightened (`straightened`) or unstraightened model with
/// global or (`spatial`) spatial latents; `None` for Teleported-PointMaze, which the table
/// does not have.
pub fn table1(env: EnvKind, straightened: bool, spatial: bool) -> Option<PaperRow> {
    let row = |open_loop, mpc| Some(PaperRow { open_loop, mpc });
    match (env, straightened, spatial) {
        (EnvKind::Wall, false, false) => row(58.7, 68.0),
        (EnvKind::Wall, true, false) => row(86.7, 97.3),
        (EnvKind::Umaze, false, false) => row(58.0, 88.7),
        (EnvKind::Umaze, true, false) => row(63.3, 97.3),
        (EnvKind::Medium, false, false) => row(73.3, 89.3),
        (EnvKind::Medium, true, false) => row(79.3, 93.3),
        (EnvKind::Pusht, false, false) => row(40.0, 70.0),
        (EnvKind::Pusht, true, false) => row(58.7, 83.3),
        (EnvKind::Wall, false, true) => row(1.3, 6.7),
        (EnvKind::Wall, true, true) => row(84.7, 100.0),
        (EnvKind::Umaze, false, true) => row(14.7, 66.0),
        (EnvKind::Umaze, true, true) => row(64.7, 98.7),
        (EnvKind::Medium, false, true) => row(18.7, 57.3),
        (EnvKind::Medium, true, true) => row(80.7, 99.3),
        (EnvKind::Pusht, false, true) => row(71.3, 70.7),
        (EnvKind::Pusht, true, true) => row(70.7, 91.3),
        (EnvKind::Teleport, _, _) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_env_but_teleport_has_both_rows_in_both_latents() {
        for env in EnvKind::ALL {
            for straightened in [false, true] {
                for spatial in [false, true] {
                    let row = table1(env, straightened, spatial);
                    assert_eq!(row.is_none(), env == EnvKind::Teleport, "{env:?}");
                    if let Some(r) = row {
                        assert!((0.0..=100.0).contains(&r.open_loop) && (0.0..=100.0).contains(&r.mpc));
                    }
                }
            }
        }
        // The table's headline: straightening ahead of its twin open loop on the mazes.
        let ol = |env, s| table1(env, s, false).unwrap().open_loop;
        assert!(ol(EnvKind::Umaze, true) > ol(EnvKind::Umaze, false));
    }
}
