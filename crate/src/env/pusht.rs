//! PushT: a circular pusher and a T-shaped block in a walled 512 × 512 arena, simulated with
//! rapier2d (after the Diffusion Policy / DINO-WM environment).
//!
//! The pusher (radius 15) is a velocity-driven body moved by a PD controller toward
//! `target = pusher + 100 · action` (fixed for the step; acceleration = 100·(target − p) −
//! 20·v), 10 physics substeps of 0.01 s per action. The T (crossbar 120 × 30, stem 30 × 90,
//! mass 1) is dynamic, strongly damped, and comes to rest whenever the pusher is not touching
//! it, so it moves only while pushed. Its pose is that of its centre of mass: in the T's own frame
//! the crossbar's centre is at (0, −25.71) and the stem's at (0, 34.29); at angle 0 the crossbar
//! is at the top (y grows downwards in frames).
//!
//! | action | meaning | range |
//! |---|---|---|
//! | `[dx, dy]` | PD target offset / 100 px | `[-1, 1]²` |
//!
//! | state | meaning | range |
//! |---|---|---|
//! | `agent_x`, `agent_y` | pusher centre (px) | inside the walls, not in the block |
//! | `block_x`, `block_y` | T centre of mass (px) | inside the walls |
//! | `block_angle` | T rotation (rad) | `(-π, π]` |
//! | `agent_vx`, `agent_vy` | pusher velocity (px / s) | finite |
//!
//! Success: ‖Δ(agent xy, block xy)‖ < 20 and |Δangle| < π/9 (wrapped).

use rapier2d::prelude::*;

use super::render::{Canvas, OrientedBox};
use super::rng::{self, Rng};
use super::{check_state_shape, ActionSpace, EnvKind, Environment, Grid, StartGoal, Step, Trajectory, PAIR_STEPS};
use crate::{Error, Result};

/// Side of the arena (px).
pub const ARENA: f32 = 512.0;
/// Inner faces of the walls: the free region is `[WALL, ARENA − WALL]²`.
pub const WALL: f32 = 6.0;
/// Pusher radius.
pub const AGENT_RADIUS: f32 = 15.0;
/// PD position gain.
pub const KP: f32 = 100.0;
/// PD velocity gain.
pub const KV: f32 = 20.0;
/// Pixels of target offset per unit of action.
pub const ACTION_SCALE: f32 = 100.0;
/// Mass of the pusher. Its velocity is re-imposed by the PD controller every substep, so it
/// pushes firmly whatever its mass; a heavier one pierces a block pinned against a wall.
pub const AGENT_MASS: f32 = 1.0;
/// Physics time step (s).
pub const DT: f32 = 0.01;
/// Physics steps per action.
pub const SUBSTEPS: usize = 10;
/// Linear and angular damping of the block: it stops within a step once released.
pub const BLOCK_DAMPING: f32 = 20.0;
/// Success: position tolerance on the stacked (agent xy, block xy) difference.
pub const SUCCESS_POS: f32 = 20.0;
/// Success: angle tolerance.
pub const SUCCESS_ANGLE: f32 = std::f32::consts::PI / 9.0;
/// How far the contact solver may let the pusher sink into the block or a wall before it counts
/// as overlapping (px).
pub const PENETRATION_TOLERANCE: f32 = 2.0;
/// Geodesic grid cell (px).
pub const GRID_CELL: f32 = 8.0;

/// The T's two boxes in its own frame: (centre x, centre y, half x, half y).
pub const T_PARTS: [(f32, f32, f32, f32); 2] = [(0.0, -180.0 / 7.0, 60.0, 15.0), (0.0, 240.0 / 7.0, 15.0, 45.0)];

/// The PushT environment.
pub struct PushTEnv {
    world: PhysicsWorld,
    agent: RigidBodyHandle,
    block: RigidBodyHandle,
}

/// The T's boxes in world coordinates for a pose.
pub fn t_boxes(bx: f32, by: f32, angle: f32) -> [OrientedBox; 2] {
    let (sin, cos) = (libm::sinf(angle), libm::cosf(angle));
    T_PARTS.map(|(lx, ly, hx, hy)| OrientedBox {
        cx: bx + cos * lx - sin * ly,
        cy: by + sin * lx + cos * ly,
        hx,
        hy,
        cos,
        sin,
    })
}

/// Distance from a point to the T (negative inside).
fn t_distance(bx: f32, by: f32, angle: f32, x: f32, y: f32) -> f32 {
    t_boxes(bx, by, angle).iter().map(|b| b.signed_distance(x, y)).fold(f32::INFINITY, f32::min)
}

fn agent_in_arena(x: f32, y: f32) -> bool {
    let (lo, hi) = (WALL + AGENT_RADIUS - PENETRATION_TOLERANCE, ARENA - WALL - AGENT_RADIUS + PENETRATION_TOLERANCE);
    (lo..=hi).contains(&x) && (lo..=hi).contains(&y)
}

fn block_in_arena(bx: f32, by: f32, angle: f32) -> bool {
    t_boxes(bx, by, angle).iter().all(|b| {
        let ex = (b.hx * b.cos).abs() + (b.hy * b.sin).abs();
        let ey = (b.hx * b.sin).abs() + (b.hy * b.cos).abs();
        b.cx - ex >= WALL - 1.0
            && b.cx + ex <= ARENA - WALL + 1.0
            && b.cy - ey >= WALL - 1.0
            && b.cy + ey <= ARENA - WALL + 1.0
    })
}

fn angle_of(rot: &Rotation) -> f32 {
    libm::atan2f(rot.sin(), rot.cos())
}

/// A fresh world with the given state. Rebuilt on `set_state`, so the simulator is Markov.
fn build_world(s: &[f32]) -> (PhysicsWorld, RigidBodyHandle, RigidBodyHandle) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = DT;
    world.integration_parameters.length_unit = 100.0;
    world.integration_parameters.warmstart_coefficient = 0.0;
    world.integration_parameters.contact_recycling = false;
    world.integration_parameters.num_solver_iterations = 8;
    world.integration_parameters.normalized_prediction_distance = 0.1;
    world.integration_parameters.contact_softness.natural_frequency = 200.0;
    world.integration_parameters.static_contact_softness.natural_frequency = 400.0;
    let walls = world.insert_body(RigidBodyBuilder::fixed());
    let (mid, thick) = (ARENA / 2.0, 50.0);
    for (cx, cy, hx, hy) in [
        (mid, WALL - thick, mid + thick, thick),
        (mid, ARENA - WALL + thick, mid + thick, thick),
        (WALL - thick, mid, thick, mid + thick),
        (ARENA - WALL + thick, mid, thick, mid + thick),
    ] {
        let c = ColliderBuilder::cuboid(hx, hy).translation(Vector::new(cx, cy));
        world.colliders.insert_with_parent(c, walls, &mut world.bodies);
    }
    // The pusher's velocity is set by the PD controller every substep, as for a kinematic body,
    // but it is a dynamic body so that walls, and a block pinned against a wall, stop it
    // instead of being pierced.
    let agent_body = RigidBodyBuilder::dynamic()
        .translation(Vector::new(s[0], s[1]))
        .linvel(Vector::new(s[5], s[6]))
        .lock_rotations()
        .ccd_enabled(true)
        .can_sleep(false);
    let agent_collider = ColliderBuilder::ball(AGENT_RADIUS).mass(AGENT_MASS).friction(0.5);
    let (agent, _) = world.insert(agent_body, agent_collider);
    let block_body = RigidBodyBuilder::dynamic()
        .translation(Vector::new(s[2], s[3]))
        .rotation(s[4])
        .linear_damping(BLOCK_DAMPING)
        .angular_damping(BLOCK_DAMPING)
        .ccd_enabled(true)
        .can_sleep(false);
    let area: f32 = T_PARTS.iter().map(|p| 4.0 * p.2 * p.3).sum();
    let parts = T_PARTS
        .iter()
        .map(|&(lx, ly, hx, hy)| (Pose::from_translation(Vector::new(lx, ly)), SharedShape::cuboid(hx, hy)))
        .collect();
    let block_collider = ColliderBuilder::compound(parts).density(1.0 / area).friction(0.5);
    let (block, _) = world.insert(block_body, block_collider);
    (world, agent, block)
}

impl Default for PushTEnv {
    fn default() -> Self {
        Self::new()
    }
}

impl PushTEnv {
    /// The environment in its default pose (the original's goal pose for the T).
    pub fn new() -> Self {
        let s = [128.0, 400.0, 256.0, 256.0, std::f32::consts::FRAC_PI_4, 0.0, 0.0];
        let (world, agent, block) = build_world(&s);
        PushTEnv { world, agent, block }
    }

    fn random_state(&self, rng: &mut Rng) -> Vec<f32> {
        use std::f32::consts::PI;
        loop {
            let bx = rng::uniform(rng, 120.0, 392.0);
            let by = rng::uniform(rng, 120.0, 392.0);
            let ang = rng::uniform(rng, -PI, PI);
            let ax = rng::uniform(rng, WALL + AGENT_RADIUS + 1.0, ARENA - WALL - AGENT_RADIUS - 1.0);
            let ay = rng::uniform(rng, WALL + AGENT_RADIUS + 1.0, ARENA - WALL - AGENT_RADIUS - 1.0);
            if block_in_arena(bx, by, ang) && t_distance(bx, by, ang, ax, ay) > AGENT_RADIUS + 5.0 {
                return vec![ax, ay, bx, by, ang, 0.0, 0.0];
            }
        }
    }

    fn put(&mut self, s: &[f32]) {
        (self.world, self.agent, self.block) = build_world(s);
    }

    fn touching(&self) -> bool {
        let (a, b) = (self.world.bodies[self.agent].translation(), &self.world.bodies[self.block]);
        let (p, angle) = (b.translation(), angle_of(b.rotation()));
        // Wider than the solver's speculative-contact margin (0.02 · length unit = 2 px), so
        // the block is never reset while a contact is acting on it.
        t_distance(p.x, p.y, angle, a.x, a.y) <= AGENT_RADIUS + 4.0
    }
}

impl Environment for PushTEnv {
    fn kind(&self) -> EnvKind {
        EnvKind::Pusht
    }

    fn state_names(&self) -> &'static [&'static str] {
        &["agent_x", "agent_y", "block_x", "block_y", "block_angle", "agent_vx", "agent_vy"]
    }

    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let s = self.random_state(&mut rng::rng(seed));
        self.put(&s);
        s
    }

    fn step(&mut self, action: [f32; 2]) -> Result<Step> {
        let a = self.action_space().check_and_clip(action)?;
        let p0 = self.world.bodies[self.agent].translation();
        let target = Vector::new(p0.x + ACTION_SCALE * a[0], p0.y + ACTION_SCALE * a[1]);
        for _ in 0..SUBSTEPS {
            let body = &mut self.world.bodies[self.agent];
            let (p, v) = (body.translation(), body.linvel());
            let acc = (target - p) * KP - v * KV;
            let v = v + acc * DT;
            body.set_linvel(v, true);
            let pose = *self.world.bodies[self.block].position();
            self.world.step();
            if !self.touching() {
                // Quasi-static pushing: the block moves only in substeps where it is pushed;
                // otherwise it stays exactly where it was (not even the solver's rounding).
                let block = &mut self.world.bodies[self.block];
                block.set_position(pose, false);
                block.set_linvel(Vector::ZERO, false);
                block.set_angvel(0.0, false);
            }
        }
        Ok(Step { state: self.state(), terminated: false, truncated: false, teleported: false })
    }

    fn state(&self) -> Vec<f32> {
        let a = &self.world.bodies[self.agent];
        let b = &self.world.bodies[self.block];
        let (ap, av, bp) = (a.translation(), a.linvel(), b.translation());
        vec![ap.x, ap.y, bp.x, bp.y, angle_of(b.rotation()), av.x, av.y]
    }

    fn set_state(&mut self, state: &[f32]) -> Result<()> {
        check_state_shape(self.state_names(), state)?;
        if !block_in_arena(state[2], state[3], state[4]) {
            return Err(Error::Blocked(format!(
                "the block at ({}, {}) does not fit inside the arena",
                state[2], state[3]
            )));
        }
        if !self.is_free(state, state[0], state[1]) {
            return Err(Error::Blocked(format!(
                "the pusher at ({}, {}) overlaps the block or a wall",
                state[0], state[1]
            )));
        }
        if state[5].abs() > 1e4 || state[6].abs() > 1e4 {
            return Err(Error::InvalidState(format!("agent velocity ({}, {}) is out of range", state[5], state[6])));
        }
        let mut s = state.to_vec();
        s[4] = rng::wrap_angle(s[4] as f64) as f32;
        self.put(&s);
        Ok(())
    }

    fn render_state(&self, s: &[f32], size: usize) -> Vec<u8> {
        let mut c = Canvas::new(size, 0.0, 0.0, ARENA, [255, 255, 255]);
        let wall = [160, 160, 160];
        c.disjoint_rects(
            &[
                [0.0, 0.0, ARENA, WALL],
                [0.0, ARENA - WALL, ARENA, ARENA],
                [0.0, WALL, WALL, ARENA - WALL],
                [ARENA - WALL, WALL, ARENA, ARENA - WALL],
            ],
            wall,
        );
        c.boxes(&t_boxes(s[2], s[3], s[4]), [119, 136, 153]);
        c.disc(s[0], s[1], AGENT_RADIUS, [65, 105, 225]);
        c.into_rgba()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace { low: [-1.0, -1.0], high: [1.0, 1.0] }
    }

    fn is_success(&self, state: &[f32], goal: &[f32]) -> bool {
        let d2: f32 = (0..4).map(|i| (state[i] - goal[i]) * (state[i] - goal[i])).sum();
        let da = rng::wrap_angle((state[4] - goal[4]) as f64).abs() as f32;
        d2.sqrt() < SUCCESS_POS && da < SUCCESS_ANGLE
    }

    /// Start and goal [`PAIR_STEPS`] steps apart on a random trajectory of the data-collection policy.
    fn sample_start_goal(&mut self, seed: u64) -> Result<StartGoal> {
        let t = self.random_trajectory(seed, PAIR_STEPS)?;
        let mut start = t.states[0].clone();
        start[5] = 0.0;
        start[6] = 0.0;
        Ok(StartGoal { start, goal: t.states[PAIR_STEPS].clone(), actions: t.actions })
    }

    /// Random exploration that seeks contact but ignores any goal: every few steps the pusher
    /// picks a new waypoint, half the time near the block, and heads for it with noise.
    fn random_trajectory(&mut self, seed: u64, steps: usize) -> Result<Trajectory> {
        let mut r = rng::rng(seed);
        let s = self.random_state(&mut r);
        self.put(&s);
        let mut states = vec![self.state()];
        let mut actions = Vec::with_capacity(steps);
        let mut waypoint = [0.0f32; 2];
        for t in 0..steps {
            let s = self.state();
            if t % 8 == 0 {
                waypoint = if rng::index(&mut r, 2) == 0 {
                    [s[2] + rng::uniform(&mut r, -80.0, 80.0), s[3] + rng::uniform(&mut r, -80.0, 80.0)]
                } else {
                    [rng::uniform(&mut r, 30.0, 482.0), rng::uniform(&mut r, 30.0, 482.0)]
                };
            }
            let a = [
                (waypoint[0] - s[0]) / (2.0 * ACTION_SCALE) + 0.3 * rng::normal(&mut r) as f32,
                (waypoint[1] - s[1]) / (2.0 * ACTION_SCALE) + 0.3 * rng::normal(&mut r) as f32,
            ];
            let a = self.action_space().check_and_clip(a)?;
            states.push(self.step(a)?.state);
            actions.push(a);
        }
        Ok(Trajectory { states, actions })
    }

    fn is_free(&self, context: &[f32], x: f32, y: f32) -> bool {
        context.len() == 7
            && agent_in_arena(x, y)
            && t_distance(context[2], context[3], context[4], x, y) > AGENT_RADIUS - PENETRATION_TOLERANCE
    }

    fn place_agent(&self, context: &[f32], x: f32, y: f32) -> Result<Vec<f32>> {
        check_state_shape(self.state_names(), context)?;
        if !self.is_free(context, x, y) {
            return Err(Error::Blocked(format!("({x}, {y}) overlaps the block or a wall")));
        }
        let mut s = context.to_vec();
        (s[0], s[1], s[5], s[6]) = (x, y, 0.0, 0.0);
        Ok(s)
    }

    fn grid(&self) -> Grid {
        let n = (ARENA / GRID_CELL) as usize;
        Grid { x0: 0.0, y0: 0.0, cell: GRID_CELL, width: n, height: n }
    }
}
