//! Training a world model with (λ > 0) or without (λ = 0) temporal straightening.
//!
//! A sample is 4 frames spaced by the frameskip and the 3 action chunks between them. The
//! encoder embeds all 4; the predictor, given frames 0–2 and their chunks, predicts latents 1–3
//! against a **stop-gradient** target: L_pred = MSE(ẑ, sg(z)). L_curv = 1 − cos(v_t, v_{t+1})
//! over the sample's 3 latent velocities (pairs with a velocity norm ≤ 1e-6 masked). A VICReg
//! variance hinge (weight `var_weight`, per-dimension std ≥ 1) guards against collapse, which the
//! stop-gradient alone does not prevent. The decoder learns from detached latents only.
//!
//! Optionally (`rollout > 0`, not in the paper) an autoregressive rollout loss L_roll: from the
//! sample's first latent alone the predictor rolls out 3 steps feeding back its own predictions,
//! as a planner does, against the same stop-gradient targets. Teacher forcing trains each step on
//! true history only, so the errors a plan's 5-step rollout compounds are never trained away.
//!
//! Optionally (`idm > 0`, not in the paper; PLDM's inverse-dynamics term) an inverse-dynamics
//! loss L_idm: a small MLP head, used only in training and not shipped, predicts each normalised
//! action chunk from the latent before it and the latent's change over it, and its gradient
//! reaches the encoder through both. The prediction loss alone rewards a latent that ignores what the actions move
//! (it is then trivially predictable); L_idm rewards one that encodes it.
//!
//! Total = L_pred + λ·L_curv + var_weight·L_var + rollout·L_roll + idm·L_idm + L_dec, with one
//! AdamW per parameter group.
//! An epoch draws `windows` random windows from every training episode (90% of the episodes;
//! the last 10% are held out for validation, on fixed windows). The core does no I/O: the CLI
//! writes the checkpoints and logs this module returns.
//!
//! `options.rs` holds what a run does ([`TrainOptions`] and the named [`Recipe`]s), `trainer.rs`
//! the run itself and its joint phase (`predictor_phase.rs` the predictor-only one), `losses.rs`
//! the loss terms, `forward.rs` the forward pass that computes them and validation,
//! `checkpoint.rs` the files a run writes and resumes from.

pub mod adamw;
mod checkpoint;
mod forward;
mod losses;
mod options;
mod predictor_phase;
mod trainer;

pub use checkpoint::CHECKPOINT_FORMAT;
pub use losses::{BatchLosses, LossTerms};
pub use options::{LearningRates, LrSchedule, Recipe, TrainOptions, VarKind};
pub use trainer::{EpochLog, Trainer};

/// Frames per training sample (K = 3 history plus the last target).
pub const WINDOW: usize = 4;
/// Samples per batch whose first frame trains the decoder.
pub const DECODED: usize = 8;
