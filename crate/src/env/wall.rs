//! Wall: two rooms joined by a door (after the PLDM / DINO-WM "wall" dataset).
//!
//! Units are pixels of the 65 × 65 arena, pixel `i` covering `[i, i + 1]`: DINO-WM's coordinates
//! (`env/wall/envs/wall.py`, which puts pixel `i`'s centre at `i`) + 0.5. Drawn: a black border
//! outside `[4, 61]²`, and a vertical wall covering `x ∈ [29, 36]` (DINO-WM's pixel columns
//! 29..=35) except for a door 9 px high centred at `door_y`, which varies per trajectory.
//!
//! | action | meaning | range |
//! |---|---|---|
//! | `[dx, dy]` | displacement / 2 (position += 2·action) | `[-2, 2]²` |
//!
//! | state | meaning | range |
//! |---|---|---|
//! | `x`, `y` | agent position (px) | inside the border's lines (4.5, 60.5), never between the faces outside the door |
//! | `door_y` | door centre (px) | `[16.5, 48.5]`; every reset puts it at [`DOOR_Y`] = 30.5 |
//!
//! Success: ‖Δxy‖ < 4.5 px. The agent is a point drawn as a red Gaussian dot (σ = 1.7 px).
//!
//! A step is DINO-WM's (`DotWall._calculate_next_position` in `env/wall/envs/wall.py`,
//! `check_wall_intersect` in `env/wall/envs/utils.py`): the dot moves straight to p + 2·action
//! unless the move meets one of the lines below, in which case it lands at the crossing plus a
//! fixed offset of [`PUSH`] = 0.5 px per axis (the reference's `noise`, `torch.ones(2) * 0.5`):
//!
//! 1. Leaving the door's passage through its top line `door_y + 4` (moving +y) or its bottom
//!    line `door_y − 4` (moving −y) with the crossing between the faces: back into the door by
//!    0.5 and 0.5 in +x. Checked first; nothing else is then applied.
//! 2. A vertical line of the start's side of the wall's centre 32.5 (the border 4.5 and the left
//!    face 29.5, or the right face 35.5 and the border 60.5), on it or across it, outside the
//!    door for a face: 0.5 off the line back towards the start, and 0.5 in +y.
//! 3. The border's top or bottom line (4.5, 60.5): 0.5 off it back towards the start, 0.5 in +x.
//!
//! If both a vertical and a horizontal line are met, the nearer crossing wins (a tie: the
//! horizontal one); the landing point of cases 2 and 3 is clamped to the start side's lines and,
//! on or beyond one, put 0.3 px inside it. So a dot pushed into a face slides 0.5 px in +y per
//! step whichever way it heads, and one pushed into the top or bottom border 0.5 px in +x.
//!
//! Two exact-equality cases differ from the reference, so that every state a step reaches is one
//! [`set_state`](Environment::set_state) accepts: a move that starts on a door line between the
//! faces counts as leaving the door through it (the reference's `pos1[1] < door_top` is strict,
//! and the dot walks into the wall), and an exactly vertical move (`dx = 0`) meets a horizontal
//! line straight above or below its start (the reference's slope is infinite: its crossing is
//! NaN, so the dot walks into the wall through a door line, or takes x = NaN at the border).

use super::render::Canvas;
use super::rng::{self, Rng};
use super::{check_state_shape, ActionSpace, EnvKind, Environment, Grid, StartGoal, Step, Trajectory, PAIR_STEPS};
use crate::{Error, Result};

/// Side of the square arena (px).
pub const ARENA: f32 = 65.0;
/// Inner edge of the drawn border on the low side. (DINO-WM draws a one-pixel line, its pixel 4
/// (ours `[4, 5]`), and leaves the outside white.)
pub const LO: f32 = 4.0;
/// Inner edge of the drawn border on the high side (DINO-WM: its pixel 60, ours `[60, 61]`).
pub const HI: f32 = 61.0;
/// The border's low line, which the agent's centre stays strictly beyond (in x and y):
/// DINO-WM's `border_wall_loc − 1` = 4, + 0.5.
pub const BORDER_LO: f32 = 4.5;
/// The border's high line: DINO-WM's `img_size − border_wall_loc` = 60, + 0.5.
pub const BORDER_HI: f32 = 60.5;
/// The wall's drawn left edge.
pub const WALL_X0: f32 = 29.0;
/// The wall's drawn right edge.
pub const WALL_X1: f32 = 36.0;
/// The wall's centre line: DINO-WM's `wall_x` (`fix_wall_location: 32`) + 0.5. A move is checked
/// against the faces of the side its start lies on (the reference's `wall_x > pos1[0]`).
pub const WALL_CENTRE: f32 = 32.5;
/// The wall's left face for the agent's centre (the centre of its first pixel column):
/// DINO-WM's `wall_x − wall_width // 2` = 29 (`wall_width: 6`), + 0.5.
pub const FACE_X0: f32 = 29.5;
/// The wall's right face for the agent's centre: DINO-WM's `wall_x + wall_width // 2` = 35, + 0.5.
pub const FACE_X1: f32 = 35.5;
/// Half the door's drawn height (DINO-WM's pixel rows `door ± 4`, 9 px).
pub const DOOR_HALF: f32 = 4.5;
/// How far from the door's centre the agent's centre may pass between the faces (both ends
/// included): DINO-WM's `door_space: 4`.
pub const DOOR_PASSAGE: f32 = 4.0;
/// Range of the door centre (a state may put it anywhere in it).
pub const DOOR_RANGE: (f32, f32) = (16.5, 48.5);
/// Where every reset puts the door: the paper's Wall has one layout (its code's `wall_single`
/// data: `fix_door_location: 30`, whose door is its pixel rows 26..=34, ours `[26, 35]`), so data
/// episodes and evaluation pairs share it.
pub const DOOR_Y: f32 = 30.5;
/// Where a blocked move lands: this far off the line it met, and as far in +x (+y) along a
/// horizontal (vertical) line. DINO-WM's `noise`, fixed at `torch.ones(2) * 0.5` (its
/// `torch.randn(2) * 0.5` is commented out).
pub const PUSH: f32 = 0.5;
/// How far inside its side's lines a blocked move's landing point is kept (DINO-WM: 0.3).
const INSET: f32 = 0.3;
/// How far a random start keeps from the drawn border and wall.
pub const MARGIN: f32 = 1.0;
/// Success threshold on ‖Δxy‖.
pub const SUCCESS_RADIUS: f32 = 4.5;
const SIGMA: f32 = 1.7;
/// Concentration of the random walk's heading.
const KAPPA: f64 = 5.0;
/// Walks an evaluation pair may draw before giving up.
const MAX_PAIR_WALKS: u64 = 100_000;
/// A crossing trajectory heads for its next waypoint until it is this close (px).
const WAYPOINT_RADIUS: f32 = 2.5;

// ── The reference's collision rule (DINO-WM's `env/wall/envs/utils.py`) ──

/// Whether `y` lies in the door's passage (both ends included: the reference blocks only `y <
/// hole_y − door_space or y > hole_y + door_space`).
fn in_door(door_y: f32, y: f32) -> bool {
    (door_y - DOOR_PASSAGE..=door_y + DOOR_PASSAGE).contains(&y)
}

/// `torch.sign`: 0 at 0 (`f32::signum` gives ±1 there).
fn sign(v: f32) -> f32 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Whether a move whose ends lie `a` and `b` from a line reaches or crosses it: the reference's
/// `sign(a) * sign(b) <= 0.1`.
fn meets(a: f32, b: f32) -> bool {
    !((a > 0.0 && b > 0.0) || (a < 0.0 && b < 0.0))
}

/// Where the move `p → q` meets the vertical line `x = line`, unless it passes the door there
/// (`door`: its centre, for a face): `check_vertical_wall_intersect`. A move along the line
/// (`dx = 0`) meets it only from a start on it, which a free state is only in the door (the
/// reference's y is then NaN, which it counts as in the door).
fn meet_vertical(p: [f32; 2], q: [f32; 2], line: f32, door: Option<f32>) -> Option<[f32; 2]> {
    let dx = q[0] - p[0];
    if !meets(p[0] - line, q[0] - line) || dx == 0.0 {
        return None;
    }
    let y = p[1] + (q[1] - p[1]) * ((line - p[0]) / dx);
    match door {
        Some(d) if in_door(d, y) => None,
        _ => Some([line, y]),
    }
}

/// Where the move `p → q` meets the horizontal line `y = line` (`check_horizontal_wall_intersect`
/// without a hole, as every call of it has). A move along the line (`dy = 0`) meets it only from
/// a start on it, which no free state is; an exactly vertical one meets it at `x = p.x` (the
/// reference's NaN).
fn meet_horizontal(p: [f32; 2], q: [f32; 2], line: f32) -> Option<[f32; 2]> {
    let dy = q[1] - p[1];
    if !meets(p[1] - line, q[1] - line) || dy == 0.0 {
        return None;
    }
    Some([p[0] + (q[0] - p[0]) * ((line - p[1]) / dy), line])
}

/// Where the dot moving from `p` towards `q` ends: `check_wall_intersect`'s `intersect_w_noise`,
/// or `q` (see the module docs).
fn next_position(door_y: f32, p: [f32; 2], q: [f32; 2]) -> [f32; 2] {
    let (door_lo, door_hi) = (door_y - DOOR_PASSAGE, door_y + DOOR_PASSAGE);
    let between_faces = |c: &[f32; 2]| (FACE_X0..=FACE_X1).contains(&c[0]);
    // Out of the door through its top or bottom line. `<=` / `>=` on the start where the
    // reference has `<` / `>`: see the module docs.
    if q[1] > p[1] && q[1] > door_hi && p[1] <= door_hi {
        if let Some(c) = meet_horizontal(p, q, door_hi).filter(between_faces) {
            return [c[0] + PUSH, c[1] - PUSH];
        }
    }
    if q[1] < p[1] && q[1] < door_lo && p[1] >= door_lo {
        if let Some(c) = meet_horizontal(p, q, door_lo).filter(between_faces) {
            return [c[0] + PUSH, c[1] + PUSH];
        }
    }
    // The vertical lines of the start's side, the door open in its face.
    let ((left, left_door), (right, right_door)) = if WALL_CENTRE > p[0] {
        ((BORDER_LO, None), (FACE_X0, Some(door_y)))
    } else {
        ((FACE_X1, Some(door_y)), (BORDER_HI, None))
    };
    let vertical = meet_vertical(p, q, left, left_door)
        .or_else(|| meet_vertical(p, q, right, right_door))
        .map(|c| (c, [sign(p[0] - c[0]) * PUSH, PUSH]));
    let horizontal = meet_horizontal(p, q, BORDER_LO)
        .or_else(|| meet_horizontal(p, q, BORDER_HI))
        .map(|c| (c, [PUSH, sign(p[1] - c[1]) * PUSH]));
    // Squared distances (the reference compares norms): `hypot` is not the same function
    // natively and in wasm.
    let distance2 = |c: [f32; 2]| (p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]);
    let (c, push) = match (vertical, horizontal) {
        (Some(v), Some(h)) => {
            if distance2(v.0) < distance2(h.0) {
                v
            } else {
                h
            }
        }
        (Some(v), None) => v,
        (None, Some(h)) => h,
        (None, None) => return q,
    };
    let inset = |v: f32, lo: f32, hi: f32| {
        let v = v.clamp(lo, hi);
        if v <= lo {
            lo + INSET
        } else if v >= hi {
            hi - INSET
        } else {
            v
        }
    };
    [inset(c[0] + push[0], left, right), inset(c[1] + push[1], BORDER_LO, BORDER_HI)]
}

/// The Wall environment.
#[derive(Clone, Debug)]
pub struct WallEnv {
    x: f32,
    y: f32,
    door_y: f32,
}

impl Default for WallEnv {
    fn default() -> Self {
        Self::new()
    }
}

impl WallEnv {
    /// An environment with the agent in the left room and the door in the middle.
    pub fn new() -> Self {
        WallEnv { x: 16.0, y: 32.5, door_y: 32.5 }
    }

    /// Whether the agent's centre may be at (x, y): every position a step reaches is.
    fn free(door_y: f32, x: f32, y: f32) -> bool {
        let inside = |v: f32| BORDER_LO < v && v < BORDER_HI;
        inside(x) && inside(y) && (in_door(door_y, y) || !(FACE_X0..=FACE_X1).contains(&x))
    }

    /// The room `x` lies in (`true`: right), `None` between the faces (the door's passage).
    fn room(x: f32) -> Option<bool> {
        if x < FACE_X0 {
            Some(false)
        } else if x > FACE_X1 {
            Some(true)
        } else {
            None
        }
    }

    fn random_free(rng: &mut Rng, door_y: f32, room: Option<bool>) -> [f32; 2] {
        loop {
            let (xl, xh) = match room {
                Some(false) => (LO + MARGIN, WALL_X0 - MARGIN),
                Some(true) => (WALL_X1 + MARGIN, HI - MARGIN),
                None => (LO + MARGIN, HI - MARGIN),
            };
            let x = rng::uniform(rng, xl, xh);
            let y = rng::uniform(rng, LO + MARGIN, HI - MARGIN);
            if Self::free(door_y, x, y) {
                return [x, y];
            }
        }
    }
}

impl WallEnv {
    /// `steps` of the data's random walk from the current state: each heading is drawn (von
    /// Mises, κ = 5) around `mean(self, previous heading)`, each step length from N(1, 0.4)
    /// truncated to [0.2, 1.8].
    fn walk(
        &mut self,
        r: &mut Rng,
        steps: usize,
        mut heading: f64,
        mut mean: impl FnMut(&Self, f64) -> f64,
    ) -> Result<Trajectory> {
        let mut states = vec![self.state()];
        let mut actions = Vec::with_capacity(steps);
        for _ in 0..steps {
            heading = rng::von_mises(r, mean(self, heading), KAPPA);
            let len = rng::truncated_normal(r, 1.0, 0.4, 0.2, 1.8);
            let a = [(len * libm::cos(heading)) as f32, (len * libm::sin(heading)) as f32];
            let a = self.action_space().check_and_clip(a)?;
            states.push(self.step(a)?.state);
            actions.push(a);
        }
        Ok(Trajectory { states, actions })
    }
}

impl Environment for WallEnv {
    fn kind(&self) -> EnvKind {
        EnvKind::Wall
    }

    fn state_names(&self) -> &'static [&'static str] {
        &["x", "y", "door_y"]
    }

    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let mut r = rng::rng(seed);
        self.door_y = DOOR_Y;
        [self.x, self.y] = Self::random_free(&mut r, self.door_y, None);
        self.state()
    }

    fn step(&mut self, action: [f32; 2]) -> Result<Step> {
        let a = self.action_space().check_and_clip(action)?;
        let p = [self.x, self.y];
        [self.x, self.y] = next_position(self.door_y, p, [p[0] + 2.0 * a[0], p[1] + 2.0 * a[1]]);
        Ok(Step { state: self.state(), terminated: false, truncated: false, teleported: false })
    }

    fn state(&self) -> Vec<f32> {
        vec![self.x, self.y, self.door_y]
    }

    fn set_state(&mut self, state: &[f32]) -> Result<()> {
        check_state_shape(self.state_names(), state)?;
        let door_y = state[2];
        if !(DOOR_RANGE.0..=DOOR_RANGE.1).contains(&door_y) {
            return Err(Error::InvalidState(format!(
                "door_y {door_y} is outside [{}, {}]",
                DOOR_RANGE.0, DOOR_RANGE.1
            )));
        }
        if !Self::free(door_y, state[0], state[1]) {
            return Err(Error::Blocked(format!(
                "position ({}, {}) is inside a wall or outside the arena",
                state[0], state[1]
            )));
        }
        (self.x, self.y, self.door_y) = (state[0], state[1], door_y);
        Ok(())
    }

    fn render_state(&self, s: &[f32], size: usize) -> Vec<u8> {
        let (x, y, door_y) = (s[0], s[1], s[2]);
        const BLACK: [u8; 3] = [0, 0, 0];
        let mut c = Canvas::new(size, 0.0, 0.0, ARENA, [255, 255, 255]);
        c.disjoint_rects(
            &[
                [0.0, 0.0, ARENA, LO],
                [0.0, HI, ARENA, ARENA],
                [0.0, LO, LO, HI],
                [HI, LO, ARENA, HI],
                [WALL_X0, LO, WALL_X1, door_y - DOOR_HALF],
                [WALL_X0, door_y + DOOR_HALF, WALL_X1, HI],
            ],
            BLACK,
        );
        c.gaussian(x, y, SIGMA, [255, 0, 0]);
        c.into_rgba()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace { low: [-2.0, -2.0], high: [2.0, 2.0] }
    }

    fn is_success(&self, state: &[f32], goal: &[f32]) -> bool {
        let (dx, dy) = (state[0] - goal[0], state[1] - goal[1]);
        (dx * dx + dy * dy).sqrt() < SUCCESS_RADIUS
    }

    /// Start and goal in different rooms, cut from a held-out random walk of the data's policy
    /// (from a uniform free start, the door at its reset place) that passes the door within 25 steps, so the walk's
    /// 25 actions take the start to the goal. Walks are drawn by seeds derived from `seed` until
    /// one crosses.
    fn sample_start_goal(&mut self, seed: u64) -> Result<StartGoal> {
        for k in 0..MAX_PAIR_WALKS {
            let t = self.random_trajectory(rng::derive_seed(seed, k), PAIR_STEPS)?;
            let (start, goal) = (&t.states[0], &t.states[PAIR_STEPS]);
            match (Self::room(start[0]), Self::room(goal[0])) {
                (Some(a), Some(b)) if a != b => {
                    return Ok(StartGoal { start: start.clone(), goal: goal.clone(), actions: t.actions });
                }
                _ => {}
            }
        }
        Err(Error::InvalidArgument(format!("wall: no walk of {MAX_PAIR_WALKS} from seed {seed} passed the door")))
    }

    /// Heading as a von Mises random walk (κ = 5), step length ~ N(1, 0.4) truncated to
    /// [0.2, 1.8], from a uniform free start (the door at [`DOOR_Y`]).
    fn random_trajectory(&mut self, seed: u64, steps: usize) -> Result<Trajectory> {
        let mut r = rng::rng(seed);
        self.reset(rng::derive_seed(seed, 1));
        let heading = rng::uniform(&mut r, -std::f32::consts::PI, std::f32::consts::PI) as f64;
        self.walk(&mut r, steps, heading, |_, h| h)
    }

    /// The same walk, steered through the door: from a uniform free start, the heading
    /// is drawn around the direction of the door's near mouth, then of its far mouth, then of a
    /// uniform point in the other room (von Mises, κ = 5, the same step lengths), after which it
    /// walks freely as above. PLDM's Two-Rooms data makes 60 % of its trajectories cross
    /// (`cross_wall_rate`); uniform random walks of 50 steps seldom do (`env_contract`'s
    /// crossing test: at most 10 of 40).
    fn crossing_trajectory(&mut self, seed: u64, steps: usize) -> Result<Trajectory> {
        let mut r = rng::rng(seed);
        self.reset(rng::derive_seed(seed, 1));
        let left = self.x < (WALL_X0 + WALL_X1) / 2.0;
        let (near, far) = if left { (WALL_X0 - 3.0, WALL_X1 + 3.0) } else { (WALL_X1 + 3.0, WALL_X0 - 3.0) };
        let target = Self::random_free(&mut r, self.door_y, Some(left));
        let waypoints = [[near, self.door_y], [far, self.door_y], target];
        let mut next = 0;
        self.walk(&mut r, steps, 0.0, |env, heading| {
            while next < waypoints.len()
                && (waypoints[next][0] - env.x).hypot(waypoints[next][1] - env.y) < WAYPOINT_RADIUS
            {
                next += 1;
            }
            match waypoints.get(next) {
                Some(w) => ((w[1] - env.y) as f64).atan2((w[0] - env.x) as f64),
                None => heading,
            }
        })
    }

    fn is_free(&self, context: &[f32], x: f32, y: f32) -> bool {
        context.len() == 3 && Self::free(context[2], x, y)
    }

    fn place_agent(&self, context: &[f32], x: f32, y: f32) -> Result<Vec<f32>> {
        check_state_shape(self.state_names(), context)?;
        if !self.is_free(context, x, y) {
            return Err(Error::Blocked(format!("({x}, {y}) is inside a wall or outside the arena")));
        }
        Ok(vec![x, y, context[2]])
    }

    fn grid(&self) -> Grid {
        Grid { x0: LO, y0: LO, cell: 1.0, width: (HI - LO) as usize, height: (HI - LO) as usize }
    }
}
