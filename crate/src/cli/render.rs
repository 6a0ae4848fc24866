//! `render`: one frame of an environment as PNG.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use straightedge::env::{make, state_from_json, EnvKind};

/// `render`'s arguments.
#[derive(Args)]
pub struct RenderArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Reset seed (the state drawn when no --state is given, and the base for a partial one).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// State as JSON: an object of named components (missing ones come from the seed's
    /// reset) or an array in state order.
    #[arg(long)]
    state: Option<String>,
    /// Output PNG path.
    #[arg(long)]
    out: PathBuf,
    /// Side of the square image in pixels.
    #[arg(long, default_value_t = 256)]
    size: usize,
}

impl RenderArgs {
    /// Renders the frame and writes the PNG.
    pub fn run(self) -> Result<()> {
        let size = self.size;
        if !(8..=4096).contains(&size) {
            bail!("--size {size} is outside 8..=4096");
        }
        let mut sim = make(self.env);
        let base = sim.reset(self.seed);
        if let Some(json) = &self.state {
            let s = state_from_json(sim.as_ref(), json, Some(&base))?;
            sim.set_state(&s)?;
        }
        let rgba = sim.render(size);
        let img = image::RgbaImage::from_raw(size as u32, size as u32, rgba).context("frame has the wrong size")?;
        img.save_with_format(&self.out, image::ImageFormat::Png)
            .with_context(|| format!("cannot write {}", self.out.display()))?;
        eprintln!("wrote {}", self.out.display());
        Ok(())
    }
}
