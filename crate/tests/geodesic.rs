//! Ground-truth geodesic distances: zero at the goal, null in walls, symmetric on the
//! 4-neighbour grid, equal to hand-computed values on UMaze, and aware of the one-way teleport.

use straightedge::env::geodesic::{distance_map, distance_map_on, Neighbors};
use straightedge::env::{make, EnvKind, Grid};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

/// UMaze at one grid cell per maze cell: cell centres are the integer maze coordinates.
fn coarse_umaze() -> Grid {
    Grid { x0: -0.5, y0: -0.5, cell: 1.0, width: 5, height: 5 }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn umaze_distances_equal_hand_computed_values() {
    let env = make(EnvKind::Umaze);
    let ctx = env.state();
    let map = distance_map_on(env.as_ref(), &ctx, coarse_umaze(), [1.0, 1.0], Neighbors::Four).unwrap();
    // Along the U from (1,1): (1,2) 1, (1,3) 2, (2,3) 3, (3,3) 4, (3,2) 5, (3,1) 6.
    for ((x, y), d) in
        [((1, 1), 0.0), ((1, 2), 1.0), ((1, 3), 2.0), ((2, 3), 3.0), ((3, 3), 4.0), ((3, 2), 5.0), ((3, 1), 6.0)]
    {
        assert_eq!(map.at(x, y), Some(d), "cell ({x}, {y})");
    }
    for (x, y) in [(0, 0), (2, 1), (2, 2), (4, 4)] {
        assert_eq!(map.at(x, y), None, "wall cell ({x}, {y}) has a distance");
    }
    // On the fine default grid, the far arm end is about 6 units away (less by cutting corners).
    let fine = distance_map(env.as_ref(), &ctx, [1.0625, 1.0625], Neighbors::Eight).unwrap();
    let (i, j) = fine.grid.cell_of(3.0625, 1.0625).unwrap();
    let d = fine.at(i, j).unwrap();
    assert!((4.2..6.0).contains(&d), "fine-grid distance {d}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn distances_are_zero_at_the_goal_and_null_in_walls() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        let ctx = env.reset(2);
        let grid = env.grid();
        let goal = [ctx[0], ctx[1]];
        let (gi, gj) = grid.cell_of(goal[0], goal[1]).unwrap();
        let c = grid.center(gi, gj);
        let map = distance_map(env.as_ref(), &ctx, c, Neighbors::Eight).unwrap();
        assert_eq!(map.at(gi, gj), Some(0.0), "{kind}");
        let mut walls = 0;
        for j in 0..grid.height {
            for i in 0..grid.width {
                let [x, y] = grid.center(i, j);
                if !env.is_free(&ctx, x, y) {
                    walls += 1;
                    assert_eq!(map.at(i, j), None, "{kind}: blocked cell ({i}, {j}) has a distance");
                } else if let Some(d) = map.at(i, j) {
                    assert!(d > 0.0 || (i, j) == (gi, gj), "{kind}");
                }
            }
        }
        assert!(walls > 0, "{kind}: no blocked cells on the grid");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn four_neighbour_distances_are_symmetric() {
    for kind in [EnvKind::Wall, EnvKind::Umaze, EnvKind::Medium] {
        let mut env = make(kind);
        let ctx = env.reset(1);
        let grid = env.grid();
        let mut free = Vec::new();
        for j in (0..grid.height).step_by(5) {
            for i in (0..grid.width).step_by(5) {
                let c = grid.center(i, j);
                if env.is_free(&ctx, c[0], c[1]) {
                    free.push((i, j, c));
                }
            }
        }
        for &(ai, aj, a) in free.iter().step_by(7).take(6) {
            let from_a = distance_map(env.as_ref(), &ctx, a, Neighbors::Four).unwrap();
            for &(bi, bj, b) in free.iter().step_by(11).take(6) {
                let from_b = distance_map(env.as_ref(), &ctx, b, Neighbors::Four).unwrap();
                assert_eq!(from_a.at(bi, bj), from_b.at(ai, aj), "{kind}: d({a:?}, {b:?}) is not symmetric");
            }
        }
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn teleport_makes_the_right_arm_close_to_the_left_but_not_back() {
    let tele = make(EnvKind::Teleport);
    let plain = make(EnvKind::Umaze);
    let goal = [1.0625, 1.0625]; // top of the left arm
    let t = distance_map(tele.as_ref(), &tele.state(), goal, Neighbors::Eight).unwrap();
    let p = distance_map(plain.as_ref(), &plain.state(), goal, Neighbors::Eight).unwrap();
    let (i, j) = t.grid.cell_of(3.3, 1.0625).unwrap(); // top of the right arm, by the right wall
    let (dt, dp) = (t.at(i, j).unwrap(), p.at(i, j).unwrap());
    assert!(dt < 1.0 && dp > 4.0, "teleport {dt} vs plain {dp}");
    // One way only: from the left arm to a goal on the right arm, teleporting does not help.
    let back = distance_map(tele.as_ref(), &tele.state(), [3.0625, 1.0625], Neighbors::Eight).unwrap();
    let (li, lj) = back.grid.cell_of(1.0625, 1.0625).unwrap();
    assert!(back.at(li, lj).unwrap() > 4.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_goal_inside_a_wall_is_refused() {
    let env = make(EnvKind::Umaze);
    let e = distance_map(env.as_ref(), &env.state(), [2.0, 1.0], Neighbors::Eight).unwrap_err();
    assert!(e.to_string().contains("inside a wall"), "{e}");
    assert!(distance_map(env.as_ref(), &env.state(), [f32::NAN, 1.0], Neighbors::Eight).is_err());
    assert!(Neighbors::from_count(6).is_err());
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_free_goal_whose_cell_centre_is_blocked_targets_the_nearest_free_cell() {
    let env = make(EnvKind::Umaze);
    let ctx = env.state();
    // x = 0.61 is free for the ball (radius 0.1, wall face at 0.5) but its 1/8-unit cell's
    // centre, 0.5625, is not.
    assert!(env.is_free(&ctx, 0.61, 1.0));
    let map = distance_map(env.as_ref(), &ctx, [0.61, 1.0], Neighbors::Eight).unwrap();
    let (i, j) = map.grid.cell_of(0.61, 1.0).unwrap();
    assert_eq!(map.at(i, j), None);
    // The target (distance 0) is a free cell next to the goal's.
    let zero = map.distances.iter().position(|d| *d == Some(0.0)).unwrap();
    let (zi, zj) = (zero % map.grid.width, zero / map.grid.width);
    assert!(zi.abs_diff(i) <= 1 && zj.abs_diff(j) <= 1, "target ({zi}, {zj}) for goal cell ({i}, {j})");
    assert!(distance_map(env.as_ref(), &ctx, [2.0, 1.0], Neighbors::Eight).is_err());
}
