//! The five environments behind one Gymnasium-style contract ([`Environment`]), plus rendering,
//! ground-truth geodesic distances and random-trajectory datasets.
//!
//! Every environment has a 2-d action, a flat `f32` state with named components, and renders
//! into a square RGBA frame at any size (the model reads a small one, the UI a large one).

pub mod dataset;
pub mod geodesic;
pub mod maze;
pub mod pusht;
pub mod pusht_expert;
pub mod render;
pub mod rng;
pub mod wall;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Env steps from an evaluation pair's start to its goal: the planner's horizon of 5 model steps
/// of frameskip-5 chunks (the paper's "reachable within 25 steps").
pub const PAIR_STEPS: usize = 25;

/// Which environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvKind {
    /// Two rooms joined by a door in a vertical wall (pixel units, 65 × 65 arena).
    Wall,
    /// PointMaze UMaze: point mass with inertia in a U-shaped corridor.
    Umaze,
    /// PointMaze Medium: the 8 × 8 maze.
    Medium,
    /// Teleported-PointMaze: UMaze where touching the right wall teleports to the left.
    Teleport,
    /// PushT: a circular pusher and a T-shaped block.
    Pusht,
}

/// What a front end needs to draw and edit an env's scene, taken from the definitions the
/// simulator and its renderer use (so a page never copies them).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Geometry {
    /// World x (and y) at the square frame's top-left corner (x right, y down).
    pub x0: f32,
    /// World width (and height) the frame shows.
    pub extent: f32,
    /// Wall: the wall band and its door.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall: Option<WallGeometry>,
    /// PushT: the T's boxes in the block's own frame, `[cx, cy, half width, half height]`, whose
    /// origin is the block's position (the state's x, y; rotated by its angle).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub t_parts: Vec<[f32; 4]>,
}

/// Wall's wall band and door, in world pixels.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct WallGeometry {
    /// Left edge of the wall band.
    pub x0: f32,
    /// Right edge of the wall band.
    pub x1: f32,
    /// Half height of the drawn door.
    pub half: f32,
    /// Lowest door centre.
    pub lo: f32,
    /// Highest door centre.
    pub hi: f32,
}

impl EnvKind {
    /// The scene's geometry for drawing and editing (see [`Geometry`]).
    pub fn geometry(self) -> Geometry {
        let (x0, extent) = match self {
            EnvKind::Wall => (0.0, wall::ARENA),
            EnvKind::Umaze | EnvKind::Teleport => (-0.5, maze::UMAZE.len() as f32),
            EnvKind::Medium => (-0.5, maze::MEDIUM.len() as f32),
            EnvKind::Pusht => (0.0, pusht::ARENA),
        };
        let wall = (self == EnvKind::Wall).then_some(WallGeometry {
            x0: wall::WALL_X0,
            x1: wall::WALL_X1,
            half: wall::DOOR_HALF,
            lo: wall::DOOR_RANGE.0,
            hi: wall::DOOR_RANGE.1,
        });
        let t_parts = if self == EnvKind::Pusht {
            pusht::T_PARTS.iter().map(|&(a, b, c, d)| [a, b, c, d]).collect()
        } else {
            vec![]
        };
        Geometry { x0, extent, wall, t_parts }
    }

    /// All five, in the order the UI and the results tables list them.
    pub const ALL: [EnvKind; 5] = [EnvKind::Wall, EnvKind::Umaze, EnvKind::Medium, EnvKind::Teleport, EnvKind::Pusht];

    /// The CLI / file-name spelling.
    pub fn name(self) -> &'static str {
        match self {
            EnvKind::Wall => "wall",
            EnvKind::Umaze => "umaze",
            EnvKind::Medium => "medium",
            EnvKind::Teleport => "teleport",
            EnvKind::Pusht => "pusht",
        }
    }

    /// What a frame shows moving, in world units, as a point whose successive differences are
    /// the visible motion: the agent's x, y (Wall and the mazes; velocities are not visible in
    /// one frame, Wall's door does not move along a trajectory); PushT adds the block's centre
    /// and a point 60 px along its axis, so a rotation moves that point by its arc (no wrap at
    /// ±π). The reference for the latent curvature (`eval::curvature::pose_cosines`).
    pub fn pose(self, state: &[f32]) -> Vec<f32> {
        match self {
            EnvKind::Pusht => {
                let (bx, by, a) = (state[2], state[3], state[4]);
                vec![state[0], state[1], bx, by, bx + 60.0 * a.cos(), by + 60.0 * a.sin()]
            }
            _ => vec![state[0], state[1]],
        }
    }

    /// Where in the state the agent's own state lies, which a proprio encoder sees beside the
    /// frame, as the paper's code gives every env (`conf/train.yaml`: `proprio_encoder: proprio`):
    /// Wall the dot's x, y; the mazes x, y, vx, vy; PushT the pusher's x, y, vx, vy.
    fn proprio_indices(self) -> &'static [usize] {
        match self {
            EnvKind::Wall => &[0, 1],
            EnvKind::Umaze | EnvKind::Medium | EnvKind::Teleport => &[0, 1, 2, 3],
            EnvKind::Pusht => &[0, 1, 5, 6],
        }
    }

    /// The proprio inputs of `state` (see `proprio_indices`).
    pub fn proprio(self, state: &[f32]) -> Vec<f32> {
        self.proprio_indices().iter().map(|&i| state[i]).collect()
    }

    /// Length of [`proprio`](Self::proprio).
    pub fn proprio_dim(self) -> usize {
        self.proprio_indices().len()
    }

    /// Names of the proprio inputs, for messages.
    pub fn proprio_names(self) -> &'static str {
        match self {
            EnvKind::Wall => "x, y",
            EnvKind::Umaze | EnvKind::Medium | EnvKind::Teleport => "x, y, vx, vy",
            EnvKind::Pusht => "pusher x, y, vx, vy",
        }
    }

    /// Weight α of the proprio term in the planning cost (mean visual MSE + α · mean proprio
    /// MSE, `planning/objectives.py` of the paper's code): 1 for PushT, 0 for Wall and the mazes,
    /// whose goals are judged by position alone and whose proprio carries a velocity the goal
    /// frame does not fix.
    pub fn proprio_cost_weight(self) -> f32 {
        match self {
            EnvKind::Pusht => 1.0,
            _ => 0.0,
        }
    }

    /// Actions per episode of the training data (the paper's: Wall 50, the mazes 100, PushT 100
    /// here): the paper's evaluation pairs are segments of held-out episodes of this length.
    pub fn episode_steps(self) -> usize {
        match self {
            EnvKind::Wall => 50,
            _ => 100,
        }
    }
}

impl fmt::Display for EnvKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EnvKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        EnvKind::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| Error::UnknownEnv(s.to_string()))
    }
}

/// Box bounds of the 2-d action.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionSpace {
    /// Lower bound per component.
    pub low: [f32; 2],
    /// Upper bound per component.
    pub high: [f32; 2],
}

impl ActionSpace {
    /// Rejects non-finite actions and clips finite ones into the box.
    pub fn check_and_clip(&self, a: [f32; 2]) -> Result<[f32; 2]> {
        if !a.iter().all(|v| v.is_finite()) {
            return Err(Error::InvalidAction(format!("[{}, {}] has a non-finite component", a[0], a[1])));
        }
        Ok([a[0].clamp(self.low[0], self.high[0]), a[1].clamp(self.low[1], self.high[1])])
    }
}

/// What one `step` returns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// The state after the step.
    pub state: Vec<f32>,
    /// The episode reached a terminal state (none of our envs has one: always false).
    pub terminated: bool,
    /// The episode was cut by a time limit (envs have none of their own: always false).
    pub truncated: bool,
    /// Teleported-PointMaze only: the teleport rule fired during this step.
    pub teleported: bool,
}

/// A random trajectory: `steps + 1` states and `steps` actions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// States s_0 … s_T.
    pub states: Vec<Vec<f32>>,
    /// Actions a_0 … a_{T−1} (already clipped to the action space).
    pub actions: Vec<[f32; 2]>,
}

/// An evaluation pair: the goal is reachable from the start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartGoal {
    /// Start state.
    pub start: Vec<f32>,
    /// Goal state.
    pub goal: Vec<f32>,
    /// The env actions that took the simulator from `start` to `goal` (every env's pairs are cut
    /// from a random trajectory: 25 actions); empty for a pair made by hand. Evaluation prices
    /// them with the model (`reference_cost`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actions: Vec<[f32; 2]>,
}

/// The grid on which geodesic distances and heatmaps are computed (cell centres at
/// `origin + (i + ½, j + ½) · cell`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// World x of the grid's left edge.
    pub x0: f32,
    /// World y of the grid's top edge.
    pub y0: f32,
    /// Cell side in world units.
    pub cell: f32,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
}

impl Grid {
    /// World centre of cell (i, j).
    pub fn center(&self, i: usize, j: usize) -> [f32; 2] {
        [self.x0 + (i as f32 + 0.5) * self.cell, self.y0 + (j as f32 + 0.5) * self.cell]
    }

    /// The cell containing a world point, if any.
    pub fn cell_of(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let i = ((x - self.x0) / self.cell).floor();
        let j = ((y - self.y0) / self.cell).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height)
            .then_some((i as usize, j as usize))
    }
}

/// The Gymnasium-style contract every environment meets.
pub trait Environment {
    /// Which environment this is.
    fn kind(&self) -> EnvKind;
    /// Names of the state vector's components, in order.
    fn state_names(&self) -> &'static [&'static str];
    /// Starts a new episode from a seed (identical seeds give identical states) and returns the state.
    fn reset(&mut self, seed: u64) -> Vec<f32>;
    /// Advances one env step. NaN or infinite actions are an error; finite ones are clipped.
    fn step(&mut self, action: [f32; 2]) -> Result<Step>;
    /// The current state.
    fn state(&self) -> Vec<f32>;
    /// Places the simulator in a state; refuses states inside walls or out of range.
    fn set_state(&mut self, state: &[f32]) -> Result<()>;
    /// Renders any state of this environment as `size × size` RGBA, without touching the
    /// simulator (the state is not validated beyond its length).
    fn render_state(&self, state: &[f32], size: usize) -> Vec<u8>;
    /// Renders the current state as `size × size` RGBA.
    fn render(&self, size: usize) -> Vec<u8> {
        self.render_state(&self.state(), size)
    }
    /// Bounds of the action.
    fn action_space(&self) -> ActionSpace;
    /// Whether `state` counts as reaching `goal` (the paper's thresholds).
    fn is_success(&self, state: &[f32], goal: &[f32]) -> bool;
    /// A start and goal for evaluation, the goal reachable within [`PAIR_STEPS`] env steps.
    fn sample_start_goal(&mut self, seed: u64) -> Result<StartGoal>;
    /// A random (non-expert, not goal-directed) trajectory as in the paper's data collection.
    fn random_trajectory(&mut self, seed: u64, steps: usize) -> Result<Trajectory>;
    /// A random trajectory steered through the environment's bottleneck (Wall: the door), for
    /// datasets that need more crossings than random walks make. Only Wall has one.
    fn crossing_trajectory(&mut self, _seed: u64, _steps: usize) -> Result<Trajectory> {
        Err(Error::InvalidArgument(format!(
            "{} has no crossing trajectories (only wall has a door)",
            self.kind().name()
        )))
    }
    /// Whether the agent could stand at (x, y), with the rest of `context` (door, block) fixed.
    fn is_free(&self, context: &[f32], x: f32, y: f32) -> bool;
    /// `context` with the agent moved to (x, y) and at rest; refuses blocked positions.
    fn place_agent(&self, context: &[f32], x: f32, y: f32) -> Result<Vec<f32>>;
    /// The geodesic / heatmap grid.
    fn grid(&self) -> Grid;
    /// Where a one-way teleport from (x, y) lands, if (x, y) triggers one.
    fn teleport_from(&self, _x: f32, _y: f32) -> Option<[f32; 2]> {
        None
    }
}

/// A fresh environment of the given kind (reset with seed 0).
pub fn make(kind: EnvKind) -> Box<dyn Environment> {
    let mut env: Box<dyn Environment> = match kind {
        EnvKind::Wall => Box::new(wall::WallEnv::new()),
        EnvKind::Umaze | EnvKind::Medium | EnvKind::Teleport => Box::new(maze::MazeEnv::new(kind)),
        EnvKind::Pusht => Box::new(pusht::PushTEnv::new()),
    };
    env.reset(0);
    env
}

/// Checks a state vector's length and finiteness against an environment's names.
pub fn check_state_shape(names: &[&str], state: &[f32]) -> Result<()> {
    if state.len() != names.len() {
        return Err(Error::InvalidState(format!(
            "expected {} values ({}), got {}",
            names.len(),
            names.join(", "),
            state.len()
        )));
    }
    if let Some((i, v)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::InvalidState(format!("{} is {v}, not a finite number", names[i])));
    }
    Ok(())
}

/// The state as a JSON object keyed by component name.
pub fn state_to_json(env: &dyn Environment, state: &[f32]) -> serde_json::Value {
    let map = env.state_names().iter().zip(state).map(|(k, v)| ((*k).to_string(), serde_json::json!(v))).collect();
    serde_json::Value::Object(map)
}

/// Parses a state from JSON: an object with every named component (extra keys are an error), or
/// an array in `state_names` order. Missing components are taken from `base`, if given.
pub fn state_from_json(env: &dyn Environment, json: &str, base: Option<&[f32]>) -> Result<Vec<f32>> {
    let names = env.state_names();
    let value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| Error::InvalidState(format!("not valid JSON: {e}")))?;
    let number = |name: &str, v: &serde_json::Value| {
        v.as_f64().map(|x| x as f32).ok_or_else(|| Error::InvalidState(format!("{name} must be a number, got {v}")))
    };
    let state = match value {
        serde_json::Value::Array(items) => {
            if items.len() != names.len() {
                return Err(Error::InvalidState(format!(
                    "expected an array of {} numbers ({}), got {}",
                    names.len(),
                    names.join(", "),
                    items.len()
                )));
            }
            names.iter().zip(&items).map(|(n, v)| number(n, v)).collect::<Result<Vec<_>>>()?
        }
        serde_json::Value::Object(map) => {
            if let Some(k) = map.keys().find(|k| !names.contains(&k.as_str())) {
                return Err(Error::InvalidState(format!("unknown field '{k}' (fields: {})", names.join(", "))));
            }
            names
                .iter()
                .enumerate()
                .map(|(i, n)| match (map.get(*n), base) {
                    (Some(v), _) => number(n, v),
                    (None, Some(b)) => Ok(b[i]),
                    (None, None) => Err(Error::InvalidState(format!("missing field '{n}'"))),
                })
                .collect::<Result<Vec<_>>>()?
        }
        other => return Err(Error::InvalidState(format!("expected an object or an array, got {other}"))),
    };
    check_state_shape(names, &state)?;
    Ok(state)
}
