//! Wall: two rooms joined by a door (after the PLDM / DINO-WM "wall" dataset).
//!
//! Units are pixels of the 65 × 65 arena. The free interior is `[4, 61]²` (black border
//! outside); a vertical wall covers `x ∈ [29, 36]` (7 px, centred on the interior's middle) except
//! for a door 9 px high centred at `door_y`, which varies per trajectory.
//!
//! | action | meaning | range |
//! |---|---|---|
//! | `[dx, dy]` | displacement / 2 (position += 2·action) | `[-2, 2]²` |
//!
//! | state | meaning | range |
//! |---|---|---|
//! | `x`, `y` | agent position (px) | free interior, never inside the wall |
//! | `door_y` | door centre (px) | `[16.5, 48.5]`; every reset puts it at [`DOOR_Y`] = 30 |
//!
//! Success: ‖Δxy‖ < 4.5 px. The agent is a point drawn as a red Gaussian dot (σ = 1.7 px); a
//! move that would enter a wall stops at the last free sub-step (a small push-back).

use super::render::Canvas;
use super::rng::{self, Rng};
use super::{check_state_shape, ActionSpace, EnvKind, Environment, Grid, StartGoal, Step, Trajectory, PAIR_STEPS};
use crate::{Error, Result};

/// Side of the square arena (px).
pub const ARENA: f32 = 65.0;
/// Inner edge of the border on the low side.
pub const LO: f32 = 4.0;
/// Inner edge of the border on the high side.
pub const HI: f32 = 61.0;
/// The wall's left face.
pub const WALL_X0: f32 = 29.0;
/// The wall's right face.
pub const WALL_X1: f32 = 36.0;
/// Half the door's height.
pub const DOOR_HALF: f32 = 4.5;
/// How far from the door's centre the agent's centre may pass through it (DINO-WM's `env/wall`:
/// ±4 px of the centre).
pub const DOOR_PASSAGE: f32 = 4.0;
/// Range of the door centre (a state may put it anywhere in it).
pub const DOOR_RANGE: (f32, f32) = (16.5, 48.5);
/// Where every reset puts the door: the paper's Wall has one layout (its code's `wall_single`
/// data: `fix_door_location: 30`), so data episodes and evaluation pairs share it.
pub const DOOR_Y: f32 = 30.0;
/// How close the agent's centre may come to a wall face (it has a visible extent).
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

    fn free(door_y: f32, x: f32, y: f32) -> bool {
        let inside = (LO + MARGIN..=HI - MARGIN).contains(&x) && (LO + MARGIN..=HI - MARGIN).contains(&y);
        let in_wall_band = (WALL_X0 - MARGIN..=WALL_X1 + MARGIN).contains(&x);
        let in_door = (y - door_y).abs() <= DOOR_PASSAGE;
        inside && (!in_wall_band || in_door)
    }

    /// The room `x` lies in (`true`: right), `None` in the wall's band (the door's passage).
    fn room(x: f32) -> Option<bool> {
        if x < WALL_X0 - MARGIN {
            Some(false)
        } else if x > WALL_X1 + MARGIN {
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
        let (dx, dy) = (2.0 * a[0], 2.0 * a[1]);
        let n = ((dx * dx + dy * dy).sqrt() / 0.25).ceil().clamp(1.0, 32.0) as usize;
        let (sx, sy) = (dx / n as f32, dy / n as f32);
        for _ in 0..n {
            let (nx, ny) = (self.x + sx, self.y + sy);
            if !Self::free(self.door_y, nx, ny) {
                break;
            }
            (self.x, self.y) = (nx, ny);
        }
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
    /// one crosses (about one in 38: 106 of the first 4,000).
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
    /// (`cross_wall_rate`); in uniform random walks of 50 steps about 1 in 10 does.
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
