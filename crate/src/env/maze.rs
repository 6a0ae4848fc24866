//! PointMaze (UMaze, Medium) and Teleported-PointMaze: a point mass with inertia, simulated with
//! rapier2d (a ball collider against cuboid walls).
//!
//! Maze grids follow D4RL: row index = x, column index = y, `#` wall, `O` free; cell (r, c)
//! covers `x ∈ [r − ½, r + ½]`, `y ∈ [c − ½, c + ½]`. Frames show x to the right and y downwards,
//! so UMaze appears as a U: two vertical arms (x = 1 and x = 3) joined along the bottom (y = 3).
//!
//! | action | meaning | range |
//! |---|---|---|
//! | `[fx, fy]` | force / 100 | `[-1, 1]²` |
//!
//! | state | meaning | range |
//! |---|---|---|
//! | `x`, `y` | ball centre (maze units) | free space (≥ 0.1 from walls) |
//! | `vx`, `vy` | velocity (units / s) | `[-8, 8]` each (±5 after the clip, ≈ ±6.2 after a step) |
//!
//! Dynamics, as the paper's MuJoCo point mass (`env/pointmaze/maze_model.py`): radius 0.1, mass
//! 4.19, zero gravity, joint damping 1 (a force −1 · v, so velocity decays at 1 / 4.19 s⁻¹),
//! force = 100 · action, velocity clipped to ±5 per axis at the start of each env step, physics dt
//! 0.01, 5 physics steps per env step; frictionless walls that return a fraction [`RESTITUTION`] of the normal speed (MuJoCo's
//! soft contacts rebound 6–23 %, more at higher speed). Data episodes start with a random velocity
//! (uniform ±5.23 per axis, the wrapper's `STATE_RANGES`). Success: ‖Δxy‖ < 0.5.
//!
//! Teleported-PointMaze uses the UMaze layout. When a physics step leaves the ball's x beyond
//! [`TELEPORT_X`] (i.e. the ball touches the right wall of the right arm), x is set to
//! [`TELEPORT_LANDING_X`] (touching the left wall of the left arm), y is kept, and vx ← |vx|.

use rapier2d::prelude::*;

use super::render::Canvas;
use super::rng::{self, Rng};
use super::{check_state_shape, ActionSpace, EnvKind, Environment, Grid, StartGoal, Step, Trajectory, PAIR_STEPS};
use crate::{Error, Result};

/// The UMaze grid (row = x).
pub const UMAZE: [&str; 5] = ["#####", "#OOO#", "###O#", "#OOO#", "#####"];
/// The Medium maze grid (row = x).
pub const MEDIUM: [&str; 8] =
    ["########", "#OO##OO#", "#OO#OOO#", "##OOO###", "#OO#OOO#", "#O#OO#O#", "#OOO#OO#", "########"];

/// Radius of the ball collider.
pub const RADIUS: f32 = 0.1;
/// Radius the agent is drawn with (as in the paper's frames).
pub const DRAW_RADIUS: f32 = 0.2;
/// Mass of the point.
pub const MASS: f32 = 4.19;
/// Force per unit of action.
pub const GEAR: f32 = 100.0;
/// Per-axis velocity clip, applied at the start of each env step.
pub const MAX_SPEED: f32 = 5.0;
/// The largest per-axis speed a state may hold: the clip plus one env step of full force
/// (5 + 100 / 4.19 · 0.05 ≈ 6.2), with room to spare.
pub const STATE_SPEED: f32 = 8.0;
/// Physics time step (s).
pub const DT: f32 = 0.01;
/// MuJoCo's joint damping: a force of −`DAMPING` · v.
pub const DAMPING: f32 = 1.0;
/// Fraction of the normal speed a wall returns.
pub const RESTITUTION: f32 = 0.18;
/// Half-range of the uniform start velocity of data episodes (per axis; the first step clips it to ±5).
pub const START_SPEED: f32 = 5.23;
/// Physics steps per env step.
pub const SUBSTEPS: usize = 5;
/// Success threshold on ‖Δxy‖.
pub const SUCCESS_RADIUS: f32 = 0.5;
/// Teleported-PointMaze: an x beyond this triggers the teleport (right wall face 3.5, minus the
/// radius, minus a 0.02 contact margin so that touching the wall always fires it).
pub const TELEPORT_X: f32 = 3.5 - RADIUS - 0.02;
/// Teleported-PointMaze: where the teleport lands (left wall face 0.5, plus radius and margin).
pub const TELEPORT_LANDING_X: f32 = 0.5 + RADIUS + 0.02;
/// How far the solver may let the ball sink into a wall (rapier's allowed linear error is
/// 0.005) before a position counts as inside it.
pub const PENETRATION_TOLERANCE: f32 = 0.01;
/// Geodesic grid cells per maze unit.
pub const GRID_PER_UNIT: usize = 8;

/// A PointMaze environment (UMaze, Medium or Teleported).
pub struct MazeEnv {
    kind: EnvKind,
    layout: &'static [&'static str],
    world: PhysicsWorld,
    ball: RigidBodyHandle,
}

fn layout_of(kind: EnvKind) -> &'static [&'static str] {
    match kind {
        EnvKind::Medium => &MEDIUM,
        _ => &UMAZE,
    }
}

impl MazeEnv {
    /// A maze of the given kind (`Umaze`, `Medium` or `Teleport`), the ball in the first free cell.
    pub fn new(kind: EnvKind) -> Self {
        assert!(matches!(kind, EnvKind::Umaze | EnvKind::Medium | EnvKind::Teleport), "not a maze: {kind}");
        let layout = layout_of(kind);
        let start = free_cells(layout)[0];
        let (world, ball) = build_world(layout, [start.0 as f32, start.1 as f32], [0.0, 0.0]);
        MazeEnv { kind, layout, world, ball }
    }

    fn teleports(&self) -> bool {
        self.kind == EnvKind::Teleport
    }

    /// Side of the square world region (grid rows = columns for both mazes).
    fn extent(&self) -> f32 {
        self.layout.len() as f32
    }

    fn is_wall_cell(&self, r: i64, c: i64) -> bool {
        r < 0
            || c < 0
            || r as usize >= self.layout.len()
            || c as usize >= self.layout[0].len()
            || self.layout[r as usize].as_bytes()[c as usize] == b'#'
    }

    fn position_free(&self, x: f32, y: f32) -> bool {
        if !(x.is_finite() && y.is_finite()) {
            return false;
        }
        if self.teleports() && x > TELEPORT_X {
            return false;
        }
        let (r0, c0) = ((x + 0.5).floor() as i64, (y + 0.5).floor() as i64);
        if self.is_wall_cell(r0, c0) {
            return false;
        }
        // The ball may not overlap any neighbouring wall cell.
        for r in r0 - 1..=r0 + 1 {
            for c in c0 - 1..=c0 + 1 {
                if self.is_wall_cell(r, c) {
                    let dx = (x - r as f32).abs() - 0.5;
                    let dy = (y - c as f32).abs() - 0.5;
                    let (ox, oy) = (dx.max(0.0), dy.max(0.0));
                    if (ox * ox + oy * oy).sqrt() < RADIUS - PENETRATION_TOLERANCE {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The solver's contacts are soft: under full force the ball can sink a little into a wall.
    /// Walls are hard in the paper's simulator, so project the ball back onto the surface and
    /// drop the velocity component pointing into it.
    fn push_out_of_walls(&self, mut p: Vector, mut v: Vector) -> (Vector, Vector) {
        let (r0, c0) = ((p.x + 0.5).floor() as i64, (p.y + 0.5).floor() as i64);
        for r in r0 - 1..=r0 + 1 {
            for c in c0 - 1..=c0 + 1 {
                if !self.is_wall_cell(r, c) {
                    continue;
                }
                let q =
                    Vector::new(p.x.clamp(r as f32 - 0.5, r as f32 + 0.5), p.y.clamp(c as f32 - 0.5, c as f32 + 0.5));
                let d = p - q;
                let len = d.length();
                if len < RADIUS && len > 1e-9 {
                    let n = d / len;
                    p = q + n * RADIUS;
                    let vn = v.dot(n);
                    if vn < 0.0 {
                        v -= n * vn;
                    }
                }
            }
        }
        (p, v)
    }

    fn random_free(&self, rng: &mut Rng) -> [f32; 2] {
        let cells = free_cells(self.layout);
        loop {
            let (r, c) = cells[rng::index(rng, cells.len())];
            let x = r as f32 + rng::uniform(rng, -0.5 + RADIUS, 0.5 - RADIUS);
            let y = c as f32 + rng::uniform(rng, -0.5 + RADIUS, 0.5 - RADIUS);
            if self.position_free(x, y) {
                return [x, y];
            }
        }
    }

    fn body(&self) -> &RigidBody {
        &self.world.bodies[self.ball]
    }

    fn put(&mut self, pos: [f32; 2], vel: [f32; 2]) {
        (self.world, self.ball) = build_world(self.layout, pos, vel);
    }
}

fn free_cells(layout: &[&str]) -> Vec<(usize, usize)> {
    free_or_wall_cells(layout, b'O')
}

/// The (row, column) of every cell marked `mark` (`b'#'` walls, `b'O'` free).
fn free_or_wall_cells(layout: &[&str], mark: u8) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (r, row) in layout.iter().enumerate() {
        for (c, ch) in row.bytes().enumerate() {
            if (ch == b'#') == (mark == b'#') {
                out.push((r, c));
            }
        }
    }
    out
}

/// A fresh physics world: wall cells merged into runs along y, the ball at `pos` with `vel`.
/// Rebuilding on `set_state` keeps the simulator Markov: no contact cache survives a placement.
fn build_world(layout: &[&str], pos: [f32; 2], vel: [f32; 2]) -> (PhysicsWorld, RigidBodyHandle) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = DT;
    // One solver pass per physics step, as MuJoCo integrates each 0.01 s step once: rapier's
    // default of 4 sub-steps moves a pushed ball 13 · a · dt² over an env step where MuJoCo's
    // semi-implicit Euler moves it 15 · a · dt² (`scripts/research/compare-maze.py`).
    world.integration_parameters.num_solver_iterations = 1;
    world.integration_parameters.warmstart_coefficient = 0.0;
    world.integration_parameters.contact_recycling = false;
    let walls = world.insert_body(RigidBodyBuilder::fixed());
    for (r, row) in layout.iter().enumerate() {
        let bytes = row.as_bytes();
        let mut c = 0;
        while c < bytes.len() {
            if bytes[c] != b'#' {
                c += 1;
                continue;
            }
            let start = c;
            while c < bytes.len() && bytes[c] == b'#' {
                c += 1;
            }
            let half_len = (c - start) as f32 / 2.0;
            let centre_y = start as f32 - 0.5 + half_len;
            let collider = ColliderBuilder::cuboid(0.5, half_len)
                .translation(Vector::new(r as f32, centre_y))
                .friction(0.0)
                .restitution(RESTITUTION);
            world.colliders.insert_with_parent(collider, walls, &mut world.bodies);
        }
    }
    let body = RigidBodyBuilder::dynamic()
        .translation(Vector::new(pos[0], pos[1]))
        .linvel(Vector::new(vel[0], vel[1]))
        // rapier's damping is a rate (dv/dt = −d · v); MuJoCo's is a force, so the rate is d / m.
        .linear_damping(DAMPING / MASS)
        .ccd_enabled(true)
        .can_sleep(false);
    let collider = ColliderBuilder::ball(RADIUS)
        .mass(MASS)
        .friction(0.0)
        .restitution(RESTITUTION)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution_combine_rule(CoefficientCombineRule::Min);
    let (ball, _) = world.insert(body, collider);
    (world, ball)
}

impl Environment for MazeEnv {
    fn kind(&self) -> EnvKind {
        self.kind
    }

    fn state_names(&self) -> &'static [&'static str] {
        &["x", "y", "vx", "vy"]
    }

    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let mut r = rng::rng(seed);
        let p = self.random_free(&mut r);
        self.put(p, [0.0, 0.0]);
        self.state()
    }

    fn step(&mut self, action: [f32; 2]) -> Result<Step> {
        let a = self.action_space().check_and_clip(action)?;
        let mut teleported = false;
        // The paper's step clips the velocity once, then runs its physics steps unclipped, so a
        // state's speed can exceed the clip by what one env step of full force adds.
        let v = self.body().linvel();
        self.world.bodies[self.ball]
            .set_linvel(Vector::new(v.x.clamp(-MAX_SPEED, MAX_SPEED), v.y.clamp(-MAX_SPEED, MAX_SPEED)), true);
        for _ in 0..SUBSTEPS {
            {
                let body = &mut self.world.bodies[self.ball];
                body.reset_forces(false);
                body.add_force(Vector::new(GEAR * a[0], GEAR * a[1]), true);
            }
            self.world.step();
            let (p, v) = (self.body().translation(), self.body().linvel());
            let (mut p, mut v) = self.push_out_of_walls(p, v);
            if self.kind == EnvKind::Teleport && p.x > TELEPORT_X {
                p.x = TELEPORT_LANDING_X;
                v.x = v.x.abs();
                teleported = true;
            }
            let body = &mut self.world.bodies[self.ball];
            body.set_translation(p, true);
            body.set_linvel(v, true);
        }
        Ok(Step { state: self.state(), terminated: false, truncated: false, teleported })
    }

    fn state(&self) -> Vec<f32> {
        let (p, v) = (self.body().translation(), self.body().linvel());
        vec![p.x, p.y, v.x, v.y]
    }

    fn set_state(&mut self, state: &[f32]) -> Result<()> {
        check_state_shape(self.state_names(), state)?;
        if !self.position_free(state[0], state[1]) {
            return Err(Error::Blocked(format!(
                "position ({}, {}) is inside a wall or outside the maze",
                state[0], state[1]
            )));
        }
        if !(state[2].abs() <= STATE_SPEED && state[3].abs() <= STATE_SPEED) {
            return Err(Error::InvalidState(format!(
                "velocity ({}, {}) exceeds ±{STATE_SPEED} per axis",
                state[2], state[3]
            )));
        }
        self.put([state[0], state[1]], [state[2], state[3]]);
        Ok(())
    }

    fn render_state(&self, s: &[f32], size: usize) -> Vec<u8> {
        let mut c = Canvas::new(size, -0.5, -0.5, self.extent(), [236, 236, 228]);
        let walls: Vec<[f32; 4]> = free_or_wall_cells(self.layout, b'#')
            .into_iter()
            .map(|(r, col)| [r as f32 - 0.5, col as f32 - 0.5, r as f32 + 0.5, col as f32 + 0.5])
            .collect();
        c.disjoint_rects(&walls, [139, 90, 43]);
        c.disc(s[0], s[1], DRAW_RADIUS, [30, 160, 60]);
        c.into_rgba()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace { low: [-1.0, -1.0], high: [1.0, 1.0] }
    }

    fn is_success(&self, state: &[f32], goal: &[f32]) -> bool {
        let (dx, dy) = (state[0] - goal[0], state[1] - goal[1]);
        (dx * dx + dy * dy).sqrt() < SUCCESS_RADIUS
    }

    /// The start is a uniform free position with a random velocity, as the data's episodes; the
    /// goal is where [`PAIR_STEPS`] steps of the random data-collection policy take it (so it is
    /// reachable within that many steps).
    fn sample_start_goal(&mut self, seed: u64) -> Result<StartGoal> {
        let t = self.random_trajectory(seed, PAIR_STEPS)?;
        let goal = t.states.last().cloned().unwrap_or_default();
        Ok(StartGoal { start: t.states[0].clone(), goal, actions: t.actions })
    }

    /// Independent uniform actions in [-1, 1]² from a uniform free start with a uniform velocity
    /// (±[`START_SPEED`] per axis, the paper's `STATE_RANGES`); inertia turns them into a
    /// wandering random walk.
    fn random_trajectory(&mut self, seed: u64, steps: usize) -> Result<Trajectory> {
        let mut r = rng::rng(seed);
        let p = self.random_free(&mut r);
        let mut speed = || rng::uniform(&mut r, -START_SPEED, START_SPEED);
        let v = [speed(), speed()];
        self.put(p, v);
        let mut states = vec![self.state()];
        let mut actions = Vec::with_capacity(steps);
        for _ in 0..steps {
            let a = [rng::uniform(&mut r, -1.0, 1.0), rng::uniform(&mut r, -1.0, 1.0)];
            states.push(self.step(a)?.state);
            actions.push(a);
        }
        Ok(Trajectory { states, actions })
    }

    fn is_free(&self, _context: &[f32], x: f32, y: f32) -> bool {
        self.position_free(x, y)
    }

    fn place_agent(&self, context: &[f32], x: f32, y: f32) -> Result<Vec<f32>> {
        check_state_shape(self.state_names(), context)?;
        if !self.position_free(x, y) {
            return Err(Error::Blocked(format!("({x}, {y}) is inside a wall or outside the maze")));
        }
        Ok(vec![x, y, 0.0, 0.0])
    }

    fn grid(&self) -> Grid {
        let n = self.layout.len() * GRID_PER_UNIT;
        Grid { x0: -0.5, y0: -0.5, cell: 1.0 / GRID_PER_UNIT as f32, width: n, height: n }
    }

    fn teleport_from(&self, x: f32, y: f32) -> Option<[f32; 2]> {
        (self.teleports() && x > TELEPORT_X).then_some([TELEPORT_LANDING_X, y])
    }
}
