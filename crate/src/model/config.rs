//! The world model's hyperparameters: serialisable, stored in every weights file's metadata,
//! with a named preset per environment.

use serde::{Deserialize, Serialize};

use crate::env::EnvKind;
use crate::{Error, Result};

/// Everything needed to rebuild a world model's tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Environment the model was trained on.
    pub env: EnvKind,
    /// Side of the square RGB input frame (px).
    pub image_size: usize,
    /// Output channels of the encoder's stride-2 stages (each halves the resolution); the
    /// last `res_stages` stages also have a residual 3×3 block.
    pub channels: Vec<usize>,
    /// How many of the last stages carry a residual block (the early, large-resolution stages
    /// are left plain: they dominate the CPU cost).
    pub res_stages: usize,
    /// Width of the hidden layer of the encoder's projection head.
    pub head_hidden: usize,
    /// Size of the latent z: the visual latent (after LayerNorm), then the proprio embedding's
    /// `proprio_emb` entries, if the model has a proprio encoder.
    pub latent_dim: usize,
    /// Env actions per model step (the frameskip).
    pub frameskip: usize,
    /// Size of one env action.
    pub action_dim: usize,
    /// Size of the action embedding (from a frameskip chunk of normalised actions).
    pub action_emb: usize,
    /// History length K of the predictor.
    pub history: usize,
    /// Predictor transformer width.
    pub pred_dim: usize,
    /// Predictor transformer depth.
    pub pred_layers: usize,
    /// Attention heads per predictor layer.
    pub pred_heads: usize,
    /// Hidden width of the predictor's MLP.
    pub pred_mlp: usize,
    /// Channels of the decoder's first (4 × 4) feature map; halved at each upsampling.
    pub decoder_channels: usize,
    /// Per-component mean of env actions in the training data (for normalisation).
    pub action_mean: Vec<f32>,
    /// Per-component std of env actions in the training data.
    pub action_std: Vec<f32>,
    /// The predictor outputs the change of the latent: ẑ_{t+1} = z_t + f(z_{≤t}, a_{≤t}). Staying
    /// put is then the starting point, so a small budget goes into learning the action's effect
    /// instead of into reproducing the whole latent. (Absent in older files: false.)
    #[serde(default)]
    pub residual: bool,
    /// What the encoder outputs (absent in older files: global).
    #[serde(default)]
    pub latent: LatentKind,
    /// Spatial latents: channels per token (the grid is the last stage's feature map, so
    /// `latent_dim` = side² · token_channels). 0 for global latents.
    #[serde(default)]
    pub token_channels: usize,
    /// Output size of the aggregation head (an MLP over the token grid, trained only through
    /// the `agg` curvature loss); 0 = no head (global latents).
    #[serde(default)]
    pub agg_dim: usize,
    /// The curvature variant the model was trained with; `curvature` and the validation cosine
    /// measure this one. (Absent in older files: flatten.)
    #[serde(default)]
    pub curv: CurvKind,
    /// Inputs of the proprio encoder: the env's [`EnvKind::proprio`] (PushT: the pusher's x, y,
    /// vx, vy), normalised by `proprio_mean` / `proprio_std`; 0 = frames only. (Absent in older
    /// files: 0.)
    #[serde(default)]
    pub proprio_dim: usize,
    /// Size of the proprio embedding (a linear map, then LayerNorm), the last entries of z: the
    /// predictor sees it beside the visual latent, predicts it, and the planning cost includes it.
    #[serde(default)]
    pub proprio_emb: usize,
    /// Per-component mean of the proprio inputs in the training data.
    #[serde(default)]
    pub proprio_mean: Vec<f32>,
    /// Per-component std of the proprio inputs in the training data.
    #[serde(default)]
    pub proprio_std: Vec<f32>,
    /// BatchNorm after every convolution of the encoder's trunk (the paper's `resblock`: conv →
    /// BN → activation), so that a slowly trained or frozen trunk still gives normalised
    /// features. Training checkpoints only: a shipped file has each BatchNorm folded into its
    /// convolution (`weights::fold_batch_norm`) and this false. (Absent in older files: false.)
    #[serde(default)]
    pub batch_norm: bool,
    /// The predictor's prediction ends in a LayerNorm over the whole latent (the paper's
    /// `Transformer` returns `self.norm(x)`), so it lives on the scale of the LayerNorm'd targets:
    /// ẑ_{t+1} = LN(z_t + f(·)) for a residual predictor, LN(f(·)) otherwise. (Absent in older
    /// files: false.)
    #[serde(default)]
    pub pred_out_norm: bool,
    /// Two coordinate channels (x and y, −1 to 1 across the frame) beside the RGB input of the
    /// encoder's first convolution (CoordConv), so that its features can say where in the frame
    /// they are. (Absent in older files: false.)
    #[serde(default)]
    pub coord_channels: bool,
}

/// The encoder's output kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LatentKind {
    /// One vector per frame (an MLP head over the CNN's last feature map, LayerNorm).
    #[default]
    Global,
    /// A grid of tokens: the CNN's last feature map projected to a few channels per cell,
    /// LayerNorm'd per token, flattened token-major (row, column, channel).
    Spatial,
}

impl LatentKind {
    /// `global` or `spatial`.
    pub fn name(self) -> &'static str {
        match self {
            LatentKind::Global => "global",
            LatentKind::Spatial => "spatial",
        }
    }
}

impl std::str::FromStr for LatentKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "global" => Ok(LatentKind::Global),
            "spatial" => Ok(LatentKind::Spatial),
            other => Err(Error::InvalidArgument(format!("latent kind must be global or spatial, got '{other}'"))),
        }
    }
}

/// How the cosine of successive latent velocities is taken (the paper's four variants). With
/// global latents (one token per frame) patch, mean and flatten are the same cosine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CurvKind {
    /// One cosine over the whole latent.
    #[default]
    Flatten,
    /// A cosine per token (tokens whose velocities vanish are masked), averaged.
    Patch,
    /// The cosine of the tokens' mean.
    Mean,
    /// The cosine after the learned aggregation head (spatial latents only).
    Agg,
}

impl CurvKind {
    /// `flatten`, `patch`, `mean` or `agg`.
    pub fn name(self) -> &'static str {
        match self {
            CurvKind::Flatten => "flatten",
            CurvKind::Patch => "patch",
            CurvKind::Mean => "mean",
            CurvKind::Agg => "agg",
        }
    }
}

impl std::str::FromStr for CurvKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "flatten" => Ok(CurvKind::Flatten),
            "patch" => Ok(CurvKind::Patch),
            "mean" => Ok(CurvKind::Mean),
            "agg" => Ok(CurvKind::Agg),
            other => Err(Error::InvalidArgument(format!(
                "curvature variant must be agg, patch, mean or flatten, got '{other}'"
            ))),
        }
    }
}

impl Config {
    /// The browser-sized preset: a 4-stage CNN (8→16→32→64 channels, a residual block on the
    /// 4 × 4 stage; ≈3.4 M multiply-adds a frame by count, chosen for the planner issue's
    /// grid-encode target, not yet benchmarked) on 64 × 64 frames to a 64-d latent, and a 2-layer, 64-wide predictor (sized
    /// for ≤ 30 ms GD plans in wasm). Action statistics are placeholders until training measures
    /// them on the dataset.
    pub fn global(env: EnvKind) -> Self {
        Config {
            env,
            image_size: 64,
            channels: vec![8, 16, 32, 64],
            res_stages: 1,
            head_hidden: 256,
            latent_dim: 64,
            frameskip: 5,
            action_dim: 2,
            action_emb: 10,
            history: 3,
            pred_dim: 64,
            pred_layers: 2,
            pred_heads: 4,
            pred_mlp: 128,
            decoder_channels: 64,
            action_mean: vec![0.0; 2],
            action_std: vec![1.0; 2],
            residual: false,
            latent: LatentKind::Global,
            token_channels: 0,
            agg_dim: 0,
            curv: CurvKind::Flatten,
            proprio_dim: 0,
            proprio_emb: 0,
            proprio_mean: Vec::new(),
            proprio_std: Vec::new(),
            batch_norm: false,
            pred_out_norm: false,
            coord_channels: false,
        }
        .with_proprio()
    }

    /// Gives a global-latent config the env's proprio encoder (PushT: 4 inputs to a 10-d
    /// embedding, as the paper's, after a 64-d visual latent), or none for an env without one.
    /// Statistics are placeholders until training measures them.
    pub fn with_proprio(mut self) -> Self {
        let n = self.env.proprio_dim();
        let emb = if n > 0 { 10 } else { 0 };
        self.latent_dim = self.visual_dim() + emb;
        (self.proprio_dim, self.proprio_emb, self.proprio_mean, self.proprio_std) =
            (n, emb, vec![0.0; n], vec![1.0; n]);
        self
    }

    /// Per-dimension weights of the planning cost: a mean over the visual dimensions plus α times
    /// a mean over the proprio embedding's ([`EnvKind::proprio_cost_weight`]; the paper's
    /// `planning/objectives.py`). `None` for a frames-only model: one mean over all of z.
    pub fn cost_weights(&self) -> Option<Vec<f32>> {
        if self.proprio_emb == 0 {
            return None;
        }
        let (v, p) = (self.visual_dim(), self.proprio_emb);
        let alpha = self.env.proprio_cost_weight();
        Some((0..v).map(|_| 1.0 / v as f32).chain((0..p).map(|_| alpha / p as f32)).collect())
    }

    /// The same model without a proprio encoder: frames only (as files made before every env had
    /// proprio inputs).
    pub fn frames_only(mut self) -> Self {
        self.latent_dim = self.visual_dim();
        (self.proprio_dim, self.proprio_emb, self.proprio_mean, self.proprio_std) = (0, 0, Vec::new(), Vec::new());
        self
    }

    /// Size of the visual part of z (all of it without a proprio encoder).
    pub fn visual_dim(&self) -> usize {
        self.latent_dim.saturating_sub(self.proprio_emb)
    }

    /// The spatial preset: a 3-stage CNN (8→16→32 channels, a residual block on the 8 × 8
    /// stage; ≈2.6 M multiply-adds a frame by count, against the global encoder's ≈3.4 M) whose
    /// 8 × 8 map is projected to 8 channels per cell: an 8 × 8 × 8 token grid (512 values, the
    /// paper's 14 × 14 × 8 scaled to our 64 px frames), with a 128-d aggregation head for the
    /// `agg` curvature loss (the paper's best variant). The predictor is the global preset's
    /// frame-level transformer over the flattened grid (one token per frame): a token-level
    /// predictor over 3 × 64 tokens would need at least 64× the multiply-adds per plan (the
    /// linear layers alone, by count; not measured), far beyond the browser's budget.
    pub fn spatial(env: EnvKind) -> Self {
        Config {
            channels: vec![8, 16, 32],
            latent_dim: 8 * 8 * 8,
            latent: LatentKind::Spatial,
            token_channels: 8,
            agg_dim: 128,
            curv: CurvKind::Agg,
            proprio_dim: 0,
            proprio_emb: 0,
            proprio_mean: Vec::new(),
            proprio_std: Vec::new(),
            ..Self::global(env)
        }
    }

    /// Tokens per frame (1 for global latents).
    pub fn tokens(&self) -> usize {
        match self.latent {
            LatentKind::Global => 1,
            LatentKind::Spatial => self.final_side() * self.final_side(),
        }
    }

    /// Channels per token (`latent_dim` for global latents).
    pub fn token_dim(&self) -> usize {
        match self.latent {
            LatentKind::Global => self.latent_dim,
            LatentKind::Spatial => self.token_channels,
        }
    }

    /// Named presets: `wall-global`, `umaze-global`, … (one per env).
    pub fn preset(name: &str) -> Result<Self> {
        let (env, kind) = name
            .rsplit_once('-')
            .ok_or_else(|| Error::InvalidArgument(format!("unknown preset '{name}' (try umaze-global)")))?;
        let env: EnvKind = env.parse()?;
        match kind {
            "global" => Ok(Self::global(env)),
            "spatial" => Ok(Self::spatial(env)),
            _ => Err(Error::InvalidArgument(format!(
                "unknown latent kind '{kind}' in preset '{name}' (available: global, spatial)"
            ))),
        }
    }

    /// Size of one action chunk fed to the action encoder.
    pub fn chunk_dim(&self) -> usize {
        self.frameskip * self.action_dim
    }

    /// Side of the encoder's last feature map.
    pub fn final_side(&self) -> usize {
        self.image_size >> self.channels.len()
    }

    /// Checks internal consistency (sizes that the layers below rely on).
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidArgument(format!("model config: {m}")));
        if self.channels.is_empty() || self.channels.len() > 6 || self.res_stages > self.channels.len() {
            return bad("channels must have 1 to 6 stages and res_stages ≤ their count".into());
        }
        // Bounds before anything is allocated: a file's metadata must not be able to ask for an
        // arbitrarily large model.
        let limits = [
            ("a channel count", self.channels.iter().copied().max().unwrap_or(0), 512),
            ("head_hidden", self.head_hidden, 4096),
            ("latent_dim", self.latent_dim, 1024),
            ("frameskip", self.frameskip, 32),
            ("action_emb", self.action_emb, 256),
            ("history", self.history, 16),
            ("pred_dim", self.pred_dim, 1024),
            ("pred_layers", self.pred_layers, 16),
            ("pred_heads", self.pred_heads, 64),
            ("pred_mlp", self.pred_mlp, 4096),
            ("decoder_channels", self.decoder_channels, 1024),
        ];
        if let Some((name, v, max)) = limits.iter().find(|(_, v, max)| v > max) {
            return bad(format!("{name} is {v}, more than {max}"));
        }
        if self.channels.contains(&0)
            || self.head_hidden == 0
            || self.pred_dim == 0
            || self.pred_mlp == 0
            || self.action_emb == 0
            || self.decoder_channels == 0
        {
            return bad("layer widths must be positive".into());
        }
        if self.action_dim != 2 {
            return bad(format!("action_dim is {}, the environments' actions are 2-d", self.action_dim));
        }
        if !self.image_size.is_multiple_of(1 << self.channels.len()) || self.final_side() < 1 {
            return bad(format!("image_size {} is not divisible by 2^{}", self.image_size, self.channels.len()));
        }
        if !self.image_size.is_multiple_of(super::DECODED_SIZE) {
            return bad(format!(
                "image_size {} is not a multiple of the decoder's {} px (it learns from the frame pooled to that side)",
                self.image_size,
                super::DECODED_SIZE
            ));
        }
        if self.pred_heads == 0 || !self.pred_dim.is_multiple_of(self.pred_heads) {
            return bad(format!("pred_dim {} is not divisible by pred_heads {}", self.pred_dim, self.pred_heads));
        }
        if self.action_mean.len() != self.action_dim || self.action_std.len() != self.action_dim {
            return bad("action_mean/action_std must have action_dim entries".into());
        }
        if self.action_std.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || self.action_mean.iter().any(|m| !m.is_finite())
        {
            return bad("action statistics must be finite, std > 0".into());
        }
        if self.history == 0 || self.latent_dim == 0 || self.frameskip == 0 {
            return bad("history, latent_dim and frameskip must be positive".into());
        }
        if self.agg_dim > 1024 || self.token_channels > 512 {
            return bad(format!(
                "agg_dim {} / token_channels {} too large (≤ 1024 / 512)",
                self.agg_dim, self.token_channels
            ));
        }
        if (self.proprio_dim == 0) != (self.proprio_emb == 0) {
            return bad(format!(
                "proprio_dim {} and proprio_emb {} must both be 0 or both positive",
                self.proprio_dim, self.proprio_emb
            ));
        }
        if self.proprio_dim > 0 {
            if self.proprio_dim != self.env.proprio_dim() {
                return bad(format!(
                    "proprio_dim is {}, {} has {} proprio inputs",
                    self.proprio_dim,
                    self.env,
                    self.env.proprio_dim()
                ));
            }
            if self.proprio_emb > 256 || self.proprio_emb >= self.latent_dim {
                return bad(format!(
                    "proprio_emb {} must be at most 256 and less than latent_dim {}",
                    self.proprio_emb, self.latent_dim
                ));
            }
            if self.latent != LatentKind::Global {
                return bad("a proprio encoder is supported for global latents only".into());
            }
        }
        if self.proprio_mean.len() != self.proprio_dim || self.proprio_std.len() != self.proprio_dim {
            return bad("proprio_mean/proprio_std must have proprio_dim entries".into());
        }
        if self.proprio_std.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || self.proprio_mean.iter().any(|m| !m.is_finite())
        {
            return bad("proprio statistics must be finite, std > 0".into());
        }
        match self.latent {
            LatentKind::Global => {
                if self.token_channels != 0 || self.agg_dim != 0 {
                    return bad(
                        "token_channels and agg_dim are for spatial latents; global latents have neither".into()
                    );
                }
                if self.curv == CurvKind::Agg {
                    return bad("the agg curvature needs spatial latents (an aggregation head over tokens)".into());
                }
            }
            LatentKind::Spatial => {
                let side = self.final_side();
                if self.token_channels == 0 || self.latent_dim != side * side * self.token_channels {
                    return bad(format!(
                        "spatial latent_dim {} must be the {side} × {side} grid times token_channels {}",
                        self.latent_dim, self.token_channels
                    ));
                }
                if self.agg_dim == 0 {
                    return bad("spatial latents need an aggregation head (agg_dim > 0)".into());
                }
            }
        }
        Ok(())
    }
}
