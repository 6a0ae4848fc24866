//! PushT: a circular pusher and a T-shaped block in a walled 512 × 512 arena, simulated with
//! rapier2d after the reference, gym-pusht (the pymunk physics of DINO-WM's `pusht_env.py`).
//!
//! As in the reference, the pusher (radius 15) is kinematic: its velocity is set by a PD
//! controller toward `target = pusher + 100 · action` (fixed for the step; acceleration =
//! 100·(target − p) − 20·v), 10 physics substeps of 0.01 s per action, and contact never slows
//! it. The T (crossbar 120 × 30, stem 30 × 90) is dynamic with the reference's mass properties:
//! mass 1, centre of gravity 45 px from the crossbar's outer edge on the axis (the mean of the
//! two boxes' centres, not the area centroid at 40.7), moment of inertia 3,000 about it (pymunk
//! `moment_for_poly` of the crossbar about the body origin, counted twice). No friction
//! anywhere, no restitution, and the reference's space damping of 0 (every velocity is lost
//! before each substep's contact solve), so the block moves only while pushed and exactly as far
//! as the pusher drives it.
//!
//! The block's pose is the reference's body pose: its origin is the midpoint of the crossbar's
//! outer edge; in the T's own frame the crossbar spans y ∈ [0, 30] and the stem y ∈ [30, 120],
//! x ∈ [−60, 60] and [−15, 15]; at angle 0 the crossbar is at the top (y grows downwards in
//! frames, as pymunk's y in the reference's pygame drawing).
//!
//! Where we differ on purpose: the reference's pusher passes through the walls (pymunk does not
//! collide kinematic with static bodies), and a block pinned against a wall is squeezed through
//! it or past the pusher; ours stops at the walls' inner faces, and a substep that would sink the
//! pusher into the block, or the block into a wall, by more than 2 px is undone (the pusher halts
//! there). Our walls' inner faces are at 6 and 506 px (the reference's segments of radius 2 at 5
//! and 506 put them at 7 and 504). The solvers differ (rapier resolves a contact in the substep
//! it occurs, pymunk in the next), so along a push our block is up to ≈ 2 px from the reference's
//! and ends within 3 % of its displacement and rotation (`scripts/research/compare-pusht.py`).
//!
//! | action | meaning | range |
//! |---|---|---|
//! | `[dx, dy]` | PD target offset / 100 px | `[-1, 1]²` |
//!
//! | state | meaning | range |
//! |---|---|---|
//! | `agent_x`, `agent_y` | pusher centre (px) | inside the walls, not in the block |
//! | `block_x`, `block_y` | T body origin: midpoint of the crossbar's outer edge (px) | T inside the walls |
//! | `block_angle` | T rotation (rad) | `(-π, π]` |
//! | `agent_vx`, `agent_vy` | pusher velocity (px / s) | finite |
//!
//! Starting state (`reset`): as the reference's, block origin uniform in [100, 400]², angle
//! uniform in (−π, π], pusher uniform in [50, 450]², redrawn until the T fits inside the walls
//! and the pusher is clear of it.
//!
//! Success: ‖Δ(agent xy, block xy)‖ < 20 and |Δangle| < π/9 (wrapped), the stacked difference
//! of the first four state components: DINO-WM's `eval_state`, which the paper uses. (gym-pusht's
//! own success test is different: the T covers more than 95 % of the goal T's area, a shapely
//! intersection, with the goal pose fixed at (256, 256, π/4).)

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
/// Physics time step (s).
pub const DT: f32 = 0.01;
/// Physics steps per action.
pub const SUBSTEPS: usize = 10;
/// Mass of the T (the reference's).
pub const BLOCK_MASS: f32 = 1.0;
/// Centre of gravity of the T in its own frame (the reference's: the mean of its boxes' centres).
pub const BLOCK_COG: [f32; 2] = [0.0, 45.0];
/// Moment of inertia of the T about its centre of gravity (the reference's).
pub const BLOCK_INERTIA: f32 = 3000.0;
/// Success: position tolerance on the stacked (agent xy, block xy) difference.
pub const SUCCESS_POS: f32 = 20.0;
/// Success: angle tolerance.
pub const SUCCESS_ANGLE: f32 = std::f32::consts::PI / 9.0;
/// How far (px) the pusher may sink into the block, or the block into a wall, before a substep is
/// undone; and how far a state may have the pusher in the block or a wall.
pub const PENETRATION_TOLERANCE: f32 = 2.0;
/// The solver's length unit (px).
const LENGTH_UNIT: f32 = 100.0;
/// How near (px) shapes come before the solver makes a (speculative) contact between them: more
/// than the pusher moves in a substep.
const SPECULATIVE_MARGIN: f32 = 8.0;
/// Geodesic grid cell (px).
pub const GRID_CELL: f32 = 8.0;

/// The T's two boxes in its own frame (origin: the midpoint of the crossbar's outer edge):
/// (centre x, centre y, half x, half y).
pub const T_PARTS: [(f32, f32, f32, f32); 2] = [(0.0, 15.0, 60.0, 15.0), (0.0, 75.0, 15.0, 45.0)];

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

/// Distance from a point to the T at a pose (negative inside).
pub fn t_distance(bx: f32, by: f32, angle: f32, x: f32, y: f32) -> f32 {
    t_boxes(bx, by, angle).iter().map(|b| b.signed_distance(x, y)).fold(f32::INFINITY, f32::min)
}

fn agent_in_arena(x: f32, y: f32) -> bool {
    let (lo, hi) = (WALL + AGENT_RADIUS - PENETRATION_TOLERANCE, ARENA - WALL - AGENT_RADIUS + PENETRATION_TOLERANCE);
    (lo..=hi).contains(&x) && (lo..=hi).contains(&y)
}

/// How far the T at a pose reaches into the walls: the depth (px) of its deepest corner past
/// their inner faces (negative: its clearance from the nearest wall).
pub fn t_wall_depth(bx: f32, by: f32, angle: f32) -> f32 {
    let mut depth = f32::NEG_INFINITY;
    for b in t_boxes(bx, by, angle) {
        let ex = (b.hx * b.cos).abs() + (b.hy * b.sin).abs();
        let ey = (b.hx * b.sin).abs() + (b.hy * b.cos).abs();
        for d in [WALL - (b.cx - ex), b.cx + ex - (ARENA - WALL), WALL - (b.cy - ey), b.cy + ey - (ARENA - WALL)] {
            depth = depth.max(d);
        }
    }
    depth
}

/// Whether the T at a pose lies inside the walls (1 px of slack).
pub fn block_in_arena(bx: f32, by: f32, angle: f32) -> bool {
    t_wall_depth(bx, by, angle) <= 1.0
}

fn angle_of(rot: &Rotation) -> f32 {
    libm::atan2f(rot.sin(), rot.cos())
}

/// A fresh world with the given state. Rebuilt on `set_state`, so the simulator is Markov.
fn build_world(s: &[f32]) -> (PhysicsWorld, RigidBodyHandle, RigidBodyHandle) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = DT;
    world.integration_parameters.length_unit = LENGTH_UNIT;
    world.integration_parameters.warmstart_coefficient = 0.0;
    world.integration_parameters.contact_recycling = false;
    world.integration_parameters.num_solver_iterations = 8;
    world.integration_parameters.normalized_prediction_distance = SPECULATIVE_MARGIN / LENGTH_UNIT;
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
        let c = ColliderBuilder::cuboid(hx, hy).translation(Vector::new(cx, cy)).friction(0.0);
        world.colliders.insert_with_parent(c, walls, &mut world.bodies);
    }
    // Every collider is frictionless, as the reference's (pymunk shapes default to friction 0; its
    // `body.friction = 1` sets an attribute pymunk never reads).
    let agent_body = RigidBodyBuilder::kinematic_velocity_based()
        .translation(Vector::new(s[0], s[1]))
        .linvel(Vector::new(s[5], s[6]))
        .lock_rotations()
        .can_sleep(false);
    let agent_collider = ColliderBuilder::ball(AGENT_RADIUS).friction(0.0);
    let (agent, _) = world.insert(agent_body, agent_collider);
    let block_body = RigidBodyBuilder::dynamic()
        .translation(Vector::new(s[2], s[3]))
        .rotation(s[4])
        .additional_mass_properties(MassProperties::new(
            Vector::new(BLOCK_COG[0], BLOCK_COG[1]),
            BLOCK_MASS,
            BLOCK_INERTIA,
        ))
        .can_sleep(false);
    let parts = T_PARTS
        .iter()
        .map(|&(lx, ly, hx, hy)| (Pose::from_translation(Vector::new(lx, ly)), SharedShape::cuboid(hx, hy)))
        .collect();
    // Density 0: the body's mass properties are exactly the ones above.
    let block_collider = ColliderBuilder::compound(parts).density(0.0).friction(0.0);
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

    /// A random start (see the module's Starting state).
    pub fn random_state(rng: &mut Rng) -> Vec<f32> {
        use std::f32::consts::PI;
        loop {
            let bx = rng::uniform(rng, 100.0, 400.0);
            let by = rng::uniform(rng, 100.0, 400.0);
            let ang = rng::uniform(rng, -PI, PI);
            let ax = rng::uniform(rng, 50.0, 450.0);
            let ay = rng::uniform(rng, 50.0, 450.0);
            if block_in_arena(bx, by, ang) && t_distance(bx, by, ang, ax, ay) > AGENT_RADIUS + 5.0 {
                return vec![ax, ay, bx, by, ang, 0.0, 0.0];
            }
        }
    }

    fn put(&mut self, s: &[f32]) {
        (self.world, self.agent, self.block) = build_world(s);
    }

    /// How deep the pusher is in the T (px; negative: the gap between them).
    fn pusher_depth(&self) -> f32 {
        let (a, b) = (self.world.bodies[self.agent].translation(), &self.world.bodies[self.block]);
        let (p, angle) = (b.translation(), angle_of(b.rotation()));
        AGENT_RADIUS - t_distance(p.x, p.y, angle, a.x, a.y)
    }

    /// How far the T's deepest corner is inside a wall (px; negative: clear of the walls).
    fn block_wall_depth(&self) -> f32 {
        let b = &self.world.bodies[self.block];
        let p = b.translation();
        t_wall_depth(p.x, p.y, angle_of(b.rotation()))
    }

    fn touching(&self) -> bool {
        // Wider than the solver's speculative-contact margin, so the block is never reset while
        // a contact is acting on it.
        self.pusher_depth() >= -(SPECULATIVE_MARGIN + 2.0)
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
        let s = Self::random_state(&mut rng::rng(seed));
        self.put(&s);
        s
    }

    fn step(&mut self, action: [f32; 2]) -> Result<Step> {
        let a = self.action_space().check_and_clip(action)?;
        let p0 = self.world.bodies[self.agent].translation();
        let target = Vector::new(p0.x + ACTION_SCALE * a[0], p0.y + ACTION_SCALE * a[1]);
        let (lo, hi) = (WALL + AGENT_RADIUS, ARENA - WALL - AGENT_RADIUS);
        for _ in 0..SUBSTEPS {
            let agent = &mut self.world.bodies[self.agent];
            let (p, v) = (agent.translation(), agent.linvel());
            let mut v = v + ((target - p) * KP - v * KV) * DT;
            // The walls stop the pusher (the reference's passes through them).
            for (pi, vi) in [(p.x, &mut v.x), (p.y, &mut v.y)] {
                let next = pi + *vi * DT;
                if next < lo || next > hi {
                    *vi = (next.clamp(lo, hi) - pi) / DT;
                }
            }
            agent.set_linvel(v, true);
            let block = &mut self.world.bodies[self.block];
            let pose = *block.position();
            // The reference's space damping 0: no velocity survives into the next solve.
            block.set_linvel(Vector::ZERO, false);
            block.set_angvel(0.0, false);
            self.world.step();
            if self.pusher_depth() > PENETRATION_TOLERANCE || self.block_wall_depth() > PENETRATION_TOLERANCE {
                // The block could not give way (pinned against a wall): undo the substep and
                // halt the pusher where it was.
                let agent = &mut self.world.bodies[self.agent];
                agent.set_translation(p, false);
                agent.set_linvel(Vector::ZERO, false);
                self.world.bodies[self.block].set_position(pose, false);
            } else if !self.touching() {
                // Nothing acts on the block: it stays exactly where it was (not even the
                // solver's rounding moves it).
                self.world.bodies[self.block].set_position(pose, false);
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
        let s = Self::random_state(&mut r);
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
