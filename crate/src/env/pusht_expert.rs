//! A scripted, noisy PushT expert for datasets (`gen-data --env pusht --policy expert`): the
//! stand-in for DINO-WM's `pusht_noise` data (expert demonstrations replayed with noise), which
//! cannot be downloaded here.
//!
//! From a random start (the env's `reset` distribution) the expert draws a target pose for the T
//! (its centre of gravity 60–200 px away, turned by up to ±135°, 30 px clear of the walls; of 6
//! such draws, the one it can start pushing toward soonest) and, step by step:
//! 1. picks a contact: of points every ≈ 10 px along the T's outer edges (none where a round
//!    pusher could not touch that edge alone: within a pusher radius of the two inner corners),
//!    the one whose push (along the inward normal: the contacts are frictionless) moves the T
//!    most nearly toward the target, position and angle weighed by the T's radius of gyration
//!    (≈ 55 px per rad), less 0.2 per 100 px of travel to get there. The contact is kept while
//!    its push still helps; when the T has turned by 0.6 rad since it was picked (or after 30
//!    steps) the choice is made again, the current contact favoured (switching costs an
//!    approach);
//! 2. moves the pusher to just outside that point, around the T (via points on a circle about
//!    its centre of gravity) when the straight way is blocked;
//! 3. pushes through the point, re-aimed each step at where the point now is.
//!
//! A reached target (within 15 px and 0.2 rad), one not reached within 60 steps, or a contact
//! not reached within 10, gives way to a new target. On top: Gaussian noise on every action,
//! [`NOISE_STD`] per component (0.2 of [`ACTION_STD`], the measured std of these datasets'
//! actions, so 0.2 in the units the models see: training standardises actions by the dataset's
//! mean and std); pauses (zero action for 2–5 steps, started at 1.5 % of steps) and detours (to
//! a random point within 80 px for 3–6 steps, started at 1 % of steps). Everything is drawn from
//! one generator seeded by the episode's seed, so an episode is regenerable on its own.

use std::f32::consts::PI;

use super::pusht::{
    t_distance, t_wall_depth, PushTEnv, AGENT_RADIUS, ARENA, BLOCK_COG, BLOCK_INERTIA, BLOCK_MASS, WALL,
};
use super::rng::{self, Rng};
use super::{EnvKind, Environment, Trajectory};
use crate::{Error, Result};

/// Std of the actions (per component, env units) of expert datasets, measured on 200 episodes
/// of 100 steps (`expert_actions_have_the_documented_spread` checks it).
pub const ACTION_STD: f32 = 0.33;
/// Std of the Gaussian noise added to each action component: 0.2 of [`ACTION_STD`].
pub const NOISE_STD: f32 = 0.2 * ACTION_STD;
/// Length (px) that weighs a radian of turn against a pixel of travel: the T's radius of
/// gyration about its centre of gravity, √(inertia / mass).
const TURN_LENGTH: f32 = 54.8;
/// Gap (px) between the pusher's rim and the contact point when lining up for a push.
const STANDOFF: f32 = 8.0;
/// How far (px) past the contact point the PD target is put while pushing: sets the speed.
const PUSH_LEAD: f32 = 15.0;
/// Score bonus of the contact being pushed at when re-planning: switching costs an approach.
const KEEP_BONUS: f32 = 0.25;
/// Chance per step of starting a pause (zero action for 2–5 steps).
const PAUSE_RATE: f32 = 0.015;
/// Chance per step of starting a detour (a random point within 80 px, 3–6 steps).
const DETOUR_RATE: f32 = 0.01;
/// Radius (px) of the circle about the T's centre of gravity the pusher goes around it on
/// (the T's farthest point is 75 px from it).
const ORBIT: f32 = 75.0 + AGENT_RADIUS + 14.0;

/// A pushing point on the T's outline, in the T's own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Contact {
    /// The point on the edge.
    point: [f32; 2],
    /// The edge's outward unit normal.
    normal: [f32; 2],
}

/// The T's outline as edges (start, end, outward normal) in its own frame, with the stretches a
/// lone pusher cannot touch (near the inner corners at (±15, 30)) left out.
const EDGES: [([f32; 2], [f32; 2], [f32; 2]); 8] = [
    ([-60.0, 0.0], [60.0, 0.0], [0.0, -1.0]),
    ([-60.0, 0.0], [-60.0, 30.0], [-1.0, 0.0]),
    ([60.0, 0.0], [60.0, 30.0], [1.0, 0.0]),
    ([-60.0, 30.0], [-15.0 - AGENT_RADIUS, 30.0], [0.0, 1.0]),
    ([15.0 + AGENT_RADIUS, 30.0], [60.0, 30.0], [0.0, 1.0]),
    ([-15.0, 30.0 + AGENT_RADIUS], [-15.0, 120.0], [-1.0, 0.0]),
    ([15.0, 30.0 + AGENT_RADIUS], [15.0, 120.0], [1.0, 0.0]),
    ([-15.0, 120.0], [15.0, 120.0], [0.0, 1.0]),
];

fn contacts() -> Vec<Contact> {
    let mut out = Vec::new();
    for (a, b, normal) in EDGES {
        let len = norm([b[0] - a[0], b[1] - a[1]]);
        // Points every ≈ 10 px, 3 px in from the ends (a push right on a corner is ill-defined).
        let n = ((len - 6.0) / 10.0).floor().max(0.0) as usize + 1;
        for i in 0..n {
            let t = if n == 1 { 0.5 } else { (3.0 + (len - 6.0) * i as f32 / (n - 1) as f32) / len };
            out.push(Contact { point: [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], normal });
        }
    }
    out
}

/// A block pose as (centre of gravity x, y, angle), the frame the expert plans in.
#[derive(Clone, Copy, Debug)]
struct Pose {
    x: f32,
    y: f32,
    angle: f32,
}

impl Pose {
    fn of_state(s: &[f32]) -> Self {
        let [cx, cy] = rotate(s[4], BLOCK_COG);
        Pose { x: s[2] + cx, y: s[3] + cy, angle: s[4] }
    }

    /// The state's block components (body origin) of this pose.
    fn origin(&self) -> [f32; 2] {
        let [cx, cy] = rotate(self.angle, BLOCK_COG);
        [self.x - cx, self.y - cy]
    }

    /// A point of the T's frame in world coordinates.
    fn to_world(self, p: [f32; 2]) -> [f32; 2] {
        let [rx, ry] = rotate(self.angle, [p[0] - BLOCK_COG[0], p[1] - BLOCK_COG[1]]);
        [self.x + rx, self.y + ry]
    }

    fn distance(&self, x: f32, y: f32) -> f32 {
        let [ox, oy] = self.origin();
        t_distance(ox, oy, self.angle, x, y)
    }
}

fn rotate(angle: f32, v: [f32; 2]) -> [f32; 2] {
    let (s, c) = (libm::sinf(angle), libm::cosf(angle));
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

fn wrap(a: f32) -> f32 {
    rng::wrap_angle(a as f64) as f32
}

fn norm(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// How the T moves per pixel the contact point is pushed in along `-normal` (frictionless,
/// quasi-static: the reference's damping 0), as (dx, dy, dangle).
fn push_response(pose: &Pose, c: &Contact) -> [f32; 3] {
    let p = pose.to_world(c.point);
    let f = rotate(pose.angle, [-c.normal[0], -c.normal[1]]);
    let r = [p[0] - pose.x, p[1] - pose.y];
    let torque = r[0] * f[1] - r[1] * f[0];
    let k = 1.0 / BLOCK_MASS + torque * torque / BLOCK_INERTIA;
    [f[0] / (BLOCK_MASS * k), f[1] / (BLOCK_MASS * k), torque / (BLOCK_INERTIA * k)]
}

/// Cosine between the motion a push makes and the motion wanted, turns weighed by [`TURN_LENGTH`].
fn alignment(pose: &Pose, goal: &Pose, c: &Contact) -> f32 {
    let m = push_response(pose, c);
    let w = [goal.x - pose.x, goal.y - pose.y, wrap(goal.angle - pose.angle)];
    let (m2, w2) = ([m[0], m[1], TURN_LENGTH * m[2]], [w[0], w[1], TURN_LENGTH * w[2]]);
    let dot = m2[0] * w2[0] + m2[1] * w2[1] + m2[2] * w2[2];
    let len = |v: [f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    dot / (len(m2) * len(w2)).max(1e-6)
}

/// Where the pusher's centre is when it touches the contact, plus `gap`.
fn standoff(pose: &Pose, c: &Contact, gap: f32) -> [f32; 2] {
    let p = pose.to_world(c.point);
    let n = rotate(pose.angle, c.normal);
    [p[0] + n[0] * (AGENT_RADIUS + gap), p[1] + n[1] * (AGENT_RADIUS + gap)]
}

fn pusher_fits(x: f32, y: f32) -> bool {
    let (lo, hi) = (WALL + AGENT_RADIUS + 1.0, ARENA - WALL - AGENT_RADIUS - 1.0);
    (lo..=hi).contains(&x) && (lo..=hi).contains(&y)
}

/// Whether the pusher can travel straight from `a` to `b` without touching the T.
fn clear_path(pose: &Pose, a: [f32; 2], b: [f32; 2]) -> bool {
    let n = (norm([b[0] - a[0], b[1] - a[1]]) / 5.0).ceil().max(1.0) as usize;
    (1..=n).all(|i| {
        let t = i as f32 / n as f32;
        pose.distance(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])) > AGENT_RADIUS + 2.0
    })
}

/// The contact being pushed at: where, the T's angle when it was chosen, steps since, and
/// whether the pusher has reached it.
#[derive(Clone, Copy, Debug)]
struct Plan {
    contact: Contact,
    angle: f32,
    age: usize,
    pushing: bool,
}

/// The scripted expert's memory between steps.
struct Expert {
    contacts: Vec<Contact>,
    goal: Pose,
    goal_age: usize,
    plan: Option<Plan>,
    pause: usize,
    detour: Option<([f32; 2], usize)>,
}

/// Heading of a point seen from the T's centre of gravity.
fn heading(pose: &Pose, p: [f32; 2]) -> f32 {
    libm::atan2f(p[1] - pose.y, p[0] - pose.x)
}

/// How good a contact is to push at next: how well its push aligns with the wanted motion, less
/// 0.2 per 100 px the pusher has to travel to it.
fn contact_score(pose: &Pose, goal: &Pose, agent: [f32; 2], c: &Contact) -> f32 {
    alignment(pose, goal, c) - 0.002 * approach_length(pose, agent, c)
}

/// About how far (px) the pusher travels from `agent` to line up on a contact: straight when
/// the way is clear, else around the T.
fn approach_length(pose: &Pose, agent: [f32; 2], c: &Contact) -> f32 {
    let w = standoff(pose, c, STANDOFF);
    let straight = norm([w[0] - agent[0], w[1] - agent[1]]);
    if clear_path(pose, agent, w) {
        straight
    } else {
        straight + ORBIT * wrap(heading(pose, w) - heading(pose, agent)).abs()
    }
}

impl Expert {
    fn new(r: &mut Rng, s: &[f32]) -> Self {
        let mut e =
            Expert { contacts: contacts(), goal: Pose::of_state(s), goal_age: 0, plan: None, pause: 0, detour: None };
        e.new_goal(r, s);
        e
    }

    /// Draws the next target: of 6 candidates (see [`random_goal`]), the one whose best contact
    /// is quickest to start pushing at, so more of the episode is spent pushing.
    fn new_goal(&mut self, r: &mut Rng, s: &[f32]) {
        let pose = Pose::of_state(s);
        let agent = [s[0], s[1]];
        let mut best = (f32::NEG_INFINITY, pose);
        for _ in 0..6 {
            let goal = random_goal(r, &pose);
            let score = self
                .candidates(&pose, &goal)
                .map(|c| contact_score(&pose, &goal, agent, c))
                .fold(f32::NEG_INFINITY, f32::max);
            if score > best.0 {
                best = (score, goal);
            }
        }
        self.goal = best.1;
        self.goal_age = 0;
        self.plan = None;
    }

    /// The contacts the pusher could push at now toward `goal`.
    fn candidates<'a>(&'a self, pose: &'a Pose, goal: &'a Pose) -> impl Iterator<Item = &'a Contact> + 'a {
        self.contacts.iter().filter(move |c| {
            let [x, y] = standoff(pose, c, 0.0);
            pusher_fits(x, y) && pose.distance(x, y) > AGENT_RADIUS - 1.0 && alignment(pose, goal, c) > 0.3
        })
    }

    /// The plan to follow now: the current one while its push still helps and the T has not
    /// turned much since it was made; else the best contact by [`contact_score`], the current
    /// one (if it still helps at all) favoured by [`KEEP_BONUS`].
    fn replan(&mut self, pose: &Pose, agent: [f32; 2]) -> Option<Plan> {
        let current = self.plan.filter(|p| alignment(pose, &self.goal, &p.contact) > 0.15);
        if let Some(p) = current.filter(|p| p.age < 30 && wrap(pose.angle - p.angle).abs() < 0.6) {
            self.plan = Some(Plan { age: p.age + 1, ..p });
            return self.plan;
        }
        let is_current = |c: &Contact| current.is_some_and(|p| p.contact == *c);
        let best = self
            .candidates(pose, &self.goal)
            .map(|c| (contact_score(pose, &self.goal, agent, c) + if is_current(c) { KEEP_BONUS } else { 0.0 }, *c))
            .fold(None, |best: Option<(f32, Contact)>, (a, c)| match best {
                Some((b, _)) if b >= a => best,
                _ => Some((a, c)),
            });
        self.plan = best.map(|(_, contact)| match current {
            Some(p) if p.contact == contact => Plan { angle: pose.angle, age: 0, ..p },
            _ => Plan { contact, angle: pose.angle, age: 0, pushing: false },
        });
        self.plan
    }

    /// The noiseless action for this state.
    fn act(&mut self, r: &mut Rng, s: &[f32]) -> [f32; 2] {
        let pose = Pose::of_state(s);
        let (agent, vel) = ([s[0], s[1]], [s[5], s[6]]);
        self.goal_age += 1;
        let dp = norm([self.goal.x - pose.x, self.goal.y - pose.y]);
        if (dp < 15.0 && wrap(self.goal.angle - pose.angle).abs() < 0.2) || self.goal_age > 60 {
            self.new_goal(r, s);
        }
        if self.pause > 0 {
            self.pause -= 1;
            return [0.0, 0.0];
        }
        if let Some((w, left)) = self.detour {
            self.detour = (left > 1).then_some((w, left - 1));
            return drive(agent, vel, w);
        }
        if rng::uniform(r, 0.0, 1.0) < PAUSE_RATE {
            self.pause = 1 + rng::index(r, 4);
            return [0.0, 0.0];
        }
        if rng::uniform(r, 0.0, 1.0) < DETOUR_RATE {
            let w = [agent[0] + rng::uniform(r, -80.0, 80.0), agent[1] + rng::uniform(r, -80.0, 80.0)];
            self.detour = Some((w, 2 + rng::index(r, 4)));
            self.plan = None;
            return drive(agent, vel, w);
        }
        // A new target when no push helps from here (e.g. the T is against a wall) or the
        // pusher has not reached its contact in 10 steps (the way round blocked by a wall).
        let plan = match self.replan(&pose, agent) {
            Some(p) if p.pushing || p.age <= 10 => p,
            _ => {
                self.new_goal(r, s);
                match self.replan(&pose, agent) {
                    Some(p) => p,
                    None => return [0.0, 0.0],
                }
            }
        };
        let c = plan.contact;
        let touch = standoff(&pose, &c, 0.0);
        let line_up = standoff(&pose, &c, STANDOFF);
        let near = |p: [f32; 2], d: f32| norm([agent[0] - p[0], agent[1] - p[1]]) < d;
        // Pushing once lined up, for as long as the pusher stays at the contact.
        let pushing = if plan.pushing { near(touch, 25.0) } else { near(line_up, 8.0) || near(touch, 10.0) };
        if let Some(p) = self.plan.as_mut() {
            p.pushing = pushing;
        }
        if pushing {
            // Through the contact point, faster when the target is far.
            let n = rotate(pose.angle, c.normal);
            let dw = wrap(self.goal.angle - pose.angle).abs() * TURN_LENGTH;
            let lead = PUSH_LEAD * ((dp + dw) / 60.0).clamp(0.4, 1.0);
            return toward(agent, [touch[0] - n[0] * lead, touch[1] - n[1] * lead]);
        }
        if clear_path(&pose, agent, line_up) {
            return drive(agent, vel, line_up);
        }
        // Around the T: toward and past a point on the orbit up to 40° further toward the
        // line-up point (the pusher need not stop there), or straight out to the orbit when
        // even that is blocked.
        let (from, to) = (heading(&pose, agent), heading(&pose, line_up));
        let step = wrap(to - from).clamp(-40f32.to_radians(), 40f32.to_radians());
        let lo = WALL + AGENT_RADIUS + 2.0;
        let hi = ARENA - WALL - AGENT_RADIUS - 2.0;
        let orbit =
            |a: f32| [(pose.x + ORBIT * libm::cosf(a)).clamp(lo, hi), (pose.y + ORBIT * libm::sinf(a)).clamp(lo, hi)];
        let w = orbit(from + step);
        if clear_path(&pose, agent, w) {
            return toward(agent, [agent[0] + 1.6 * (w[0] - agent[0]), agent[1] + 1.6 * (w[1] - agent[1])]);
        }
        toward(agent, orbit(from))
    }
}

/// The action whose PD target is `w`.
fn toward(agent: [f32; 2], w: [f32; 2]) -> [f32; 2] {
    [((w[0] - agent[0]) / 100.0).clamp(-1.0, 1.0), ((w[1] - agent[1]) / 100.0).clamp(-1.0, 1.0)]
}

/// The action that brings the pusher to rest at `w` quickly: a PD target past `w`, less a brake
/// on the pusher's velocity (about critically damped at √2.5 × the controller's own rate).
fn drive(agent: [f32; 2], vel: [f32; 2], w: [f32; 2]) -> [f32; 2] {
    let t = |i: usize| agent[i] + 2.5 * (w[i] - agent[i]) - 0.12 * vel[i];
    toward(agent, [t(0), t(1)])
}

/// A target pose 60–200 px from the current one, turned by up to ±135°, with the T inside the
/// walls (30 px clear of them).
fn random_goal(r: &mut Rng, pose: &Pose) -> Pose {
    for _ in 0..1000 {
        let d = rng::uniform(r, 60.0, 200.0);
        let dir = rng::uniform(r, -PI, PI);
        let angle = wrap(pose.angle + rng::uniform(r, -0.75 * PI, 0.75 * PI));
        let goal = Pose { x: pose.x + d * libm::cosf(dir), y: pose.y + d * libm::sinf(dir), angle };
        let [ox, oy] = goal.origin();
        if t_wall_depth(ox, oy, angle) <= -30.0 {
            return goal;
        }
    }
    // Unreachable in practice (the arena's middle always fits); stay put.
    *pose
}

/// One expert episode of `steps` actions from the env's random start drawn from `seed`.
/// Refuses environments other than PushT.
pub fn expert_trajectory(env: &mut dyn Environment, seed: u64, steps: usize) -> Result<Trajectory> {
    if env.kind() != EnvKind::Pusht {
        return Err(Error::InvalidArgument(format!(
            "the expert policy exists only for pusht, not {} (use the random policy)",
            env.kind().name()
        )));
    }
    let mut r = rng::rng(seed);
    let start = PushTEnv::random_state(&mut r);
    env.set_state(&start)?;
    let mut s = env.state();
    let mut states = vec![s.clone()];
    let mut actions = Vec::with_capacity(steps);
    let mut expert = Expert::new(&mut r, &s);
    for _ in 0..steps {
        let a = expert.act(&mut r, &s);
        let noisy = [a[0] + NOISE_STD * rng::normal(&mut r) as f32, a[1] + NOISE_STD * rng::normal(&mut r) as f32];
        let a = env.action_space().check_and_clip(noisy)?;
        s = env.step(a)?.state;
        states.push(s.clone());
        actions.push(a);
    }
    Ok(Trajectory { states, actions })
}

/// Fraction of a trajectory's steps in which the block moved: its origin by more than 0.5 px or
/// its angle by more than 0.01 rad.
pub fn block_moving_fraction(states: &[Vec<f32>]) -> f32 {
    let moved = states.windows(2).filter(|w| block_moved(&w[0], &w[1])).count();
    moved as f32 / (states.len().saturating_sub(1)).max(1) as f32
}

/// Whether the block moved between two PushT states (see [`block_moving_fraction`]).
pub fn block_moved(a: &[f32], b: &[f32]) -> bool {
    norm([b[2] - a[2], b[3] - a[3]]) > 0.5 || wrap(b[4] - a[4]).abs() > 0.01
}
