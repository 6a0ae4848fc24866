//! `manifest`: rebuilds `weights/manifest.json` from the weight files in a folder (each file's
//! config and training summary are in its own metadata).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use straightedge::model::weights::{self, Manifest, ManifestEntry};

use super::write_atomic;

/// `manifest`'s arguments.
#[derive(Args)]
pub struct ManifestArgs {
    /// Folder of .safetensors model files.
    #[arg(long, default_value = "weights")]
    dir: PathBuf,
}

impl ManifestArgs {
    /// Reads every `.safetensors` file of the folder (sorted by name) and writes the manifest.
    pub fn run(self) -> Result<()> {
        let dir = self.dir;
        let mut models = Vec::new();
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
            .collect();
        files.sort();
        for path in files {
            let bytes = std::fs::read(&path)?;
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let cfg = weights::read_config(&bytes, None).with_context(|| name.clone())?;
            let training: serde_json::Value = serde_json::from_str(
                &weights::metadata_entry(&bytes, "training")?
                    .with_context(|| format!("{name} has no training summary"))?,
            )?;
            let get =
                |k: &str| training.get(k).cloned().with_context(|| format!("{name}: training summary has no {k}"));
            models.push(ManifestEntry {
                file: name.clone(),
                env: cfg.env,
                latent: serde_json::from_value(get("latent")?)?,
                variant: serde_json::from_value(get("variant")?)?,
                lambda: serde_json::from_value(get("lambda")?)?,
                config: cfg,
                dataset: serde_json::from_value(get("dataset")?)?,
                train_seconds: serde_json::from_value(get("train_seconds")?)?,
                epochs: serde_json::from_value(get("epochs")?)?,
                val_pred_loss: serde_json::from_value(get("val_pred_loss")?)?,
                val_cosine: serde_json::from_value(get("val_cosine")?)?,
                latent_std: serde_json::from_value(get("latent_std")?)?,
                sha256: weights::sha256_hex(&bytes),
                bytes: bytes.len(),
            });
        }
        let path = dir.join("manifest.json");
        let mut text = serde_json::to_string_pretty(&Manifest { models })?;
        text.push('\n');
        write_atomic(&path, text.as_bytes())?;
        eprintln!("wrote {}", path.display());
        Ok(())
    }
}
