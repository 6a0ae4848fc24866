//! The `straightedge` command-line tool: render frames, generate datasets, compute geodesic maps,
//! train world models, plan, evaluate and benchmark. Each subcommand lives in `cli/`; this file
//! sets up the process (candle's threads, the allocator) and dispatches.

mod cli;

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "straightedge",
    version,
    about = "Temporal straightening for latent planning: environments, world models, planners"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render one frame of an environment as PNG.
    Render(cli::render::RenderArgs),
    /// Generate trajectories (frames, actions, true states) as a safetensors dataset.
    GenData(cli::gen_data::GenDataArgs),
    /// Ground-truth shortest-path distance map from a goal, on the env's fine grid of free cells.
    Geodesic(cli::geodesic::GeodesicArgs),
    /// Train a world model (λ > 0: straightened; λ = 0: its unstraightened twin).
    Train(cli::train::TrainArgs),
    /// Cosine similarity of successive latent velocities on held-out trajectories (Fig. 5).
    Curvature(cli::curvature::CurvatureArgs),
    /// Planning success on held-out start/goal pairs (judged by the simulator).
    Eval(cli::eval::EvalArgs),
    /// Latent distance to a goal over every free cell, beside the geodesic distance.
    Heatmap(cli::heatmap::HeatmapArgs),
    /// Benchmark medians: encode, GD and CEM plans, grid encode, new-goal heatmap.
    Bench(cli::bench::BenchArgs),
    /// Effective condition number of the planning Jacobian at the start of GD, per model.
    Conditioning(cli::conditioning::ConditioningArgs),
    /// Action-space loss landscape: the first action fixed on a grid, the rest optimised by GD.
    Landscape(cli::landscape::LandscapeArgs),
    /// Open-loop rollout error against the simulator's frames, per model step, on held-out
    /// trajectories (relative to "the latent stays put").
    Rollout(cli::rollout::RolloutArgs),
    /// R² of ridge and k-NN read-outs of the true state from each model's latent, on held-out
    /// episodes.
    Probe(cli::probe::ProbeArgs),
    /// Rebuild weights/manifest.json from the weight files in a folder.
    Manifest(cli::manifest::ManifestArgs),
}

impl Command {
    fn run(self) -> Result<()> {
        match self {
            Command::Render(a) => a.run(),
            Command::GenData(a) => a.run(),
            Command::Geodesic(a) => a.run(),
            Command::Train(a) => a.run(),
            Command::Curvature(a) => a.run(),
            Command::Eval(a) => a.run(),
            Command::Heatmap(a) => a.run(),
            Command::Bench(a) => a.run(),
            Command::Conditioning(a) => a.run(),
            Command::Landscape(a) => a.run(),
            Command::Rollout(a) => a.run(),
            Command::Probe(a) => a.run(),
            Command::Manifest(a) => a.run(),
        }
    }
}

/// Sizes candle's CPU thread pool. candle 0.11.1 splits its matmuls over `RAYON_NUM_THREADS`
/// threads, or else one per physical core; `CANDLE_NUM_THREADS` sizes only the pool of its
/// quantized ARM kernels. `CANDLE_NUM_THREADS`, which our scripts and README set, is passed on as
/// `RAYON_NUM_THREADS` unless that is set; `bench` measures on one thread unless either is set
/// (its targets are one-thread figures). With `CANDLE_NUM_THREADS=1` alone, perf showed gemm
/// still running on two pool threads beside the main one, and encoding PushT's grid took
/// 1.4–1.8 s against 1.1 s on one thread.
///
/// A value that is not a whole number of threads ≥ 1 is an error: rayon and candle would ignore
/// it and silently use a thread per core.
fn set_threads(cli: &Cli) -> Result<()> {
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if let Some(v) = std::env::var_os(var) {
            let ok = v.to_str().and_then(|s| s.trim().parse::<usize>().ok()).is_some_and(|n| n >= 1);
            anyhow::ensure!(ok, "{var} must be a whole number of threads, at least 1 (got {v:?})");
        }
    }
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return Ok(());
    }
    let n = match std::env::var("CANDLE_NUM_THREADS") {
        Ok(n) => n.trim().to_string(),
        Err(_) if matches!(cli.command, Command::Bench(_)) => "1".into(),
        Err(_) => return Ok(()),
    };
    // Before any thread exists: nothing else reads the environment concurrently.
    std::env::set_var("RAYON_NUM_THREADS", n);
    Ok(())
}

/// Keeps freed memory in the process (glibc only). candle allocates a fresh buffer for every
/// op's output; glibc hands blocks above its mmap threshold back to the kernel when they are
/// freed and trims the heap's top, so the next step faults the same pages in and zeroes them
/// again. perf on a Wall training put a fifth of the samples in the kernel, mostly
/// page faults, page clearing and unmapping; one epoch alone took 36–40 s, 10.9–11.8 s of it
/// system time. With the thresholds set through `GLIBC_TUNABLES` instead (top pad 256 MiB) it took
/// 28–30 s (2.4–2.7 s system), and with this call 32.7 s (3.4 s system, one run), with the same
/// losses and the same peak memory (2.36 GB). A `GLIBC_TUNABLES` that sets malloc tunables is
/// left to decide.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("glibc.malloc.")) {
            return;
        }
        // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
        // exists. Blocks above 32 MiB still come from mmap.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
            libc::mallopt(libc::M_TOP_PAD, 64 << 20);
        }
    }
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    match set_threads(&cli).and_then(|()| cli.command.run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
