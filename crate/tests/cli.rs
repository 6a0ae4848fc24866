//! The `straightedge` CLI: each subcommand does its job, and bad input prints one clear line to
//! stderr and exits non-zero.
#![cfg(not(target_arch = "wasm32"))]

use std::process::{Command, Output};

use straightedge::env::dataset::Dataset;
use straightedge::env::EnvKind;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_straightedge")).args(args).output().expect("run straightedge")
}

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("straightedge-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).to_string_lossy().into_owned()
}

fn assert_one_line_error(out: &Output, needle: &str) {
    assert!(!out.status.success(), "expected failure");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "stderr {err:?} does not mention {needle:?}");
    assert_eq!(err.trim().lines().filter(|l| l.starts_with("error")).count(), 1, "stderr: {err}");
}

#[test]
fn render_writes_a_png_of_the_requested_size() {
    for env in ["wall", "umaze", "medium", "teleport", "pusht"] {
        let path = tmp(&format!("{env}.png"));
        let out = run(&["render", "--env", env, "--seed", "3", "--out", &path, "--size", "80"]);
        assert!(out.status.success(), "{env}: {}", String::from_utf8_lossy(&out.stderr));
        let img = image::open(&path).unwrap();
        assert_eq!((img.width(), img.height()), (80, 80));
    }
    let path = tmp("state.png");
    let out = run(&["render", "--env", "umaze", "--state", r#"{"x": 3.0, "y": 1.0}"#, "--out", &path]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bad_input_is_one_clear_error() {
    let png = tmp("bad.png");
    assert_one_line_error(&run(&["render", "--env", "maze9", "--out", &png]), "unknown environment 'maze9'");
    assert_one_line_error(&run(&["render", "--env", "umaze", "--state", "{x:", "--out", &png]), "not valid JSON");
    assert_one_line_error(
        &run(&["render", "--env", "umaze", "--state", r#"{"x": 2, "y": 1}"#, "--out", &png]),
        "inside a wall",
    );
    assert_one_line_error(&run(&["geodesic", "--env", "umaze", "--goal", "2,1", "--json"]), "inside a wall");
    assert_one_line_error(&run(&["geodesic", "--env", "umaze", "--goal", "abc", "--json"]), "--goal must be X,Y");
    assert_one_line_error(&run(&["geodesic", "--env", "umaze", "--goal", "1,1", "--neighbors", "5"]), "4 or 8");
    assert_one_line_error(
        &run(&["eval", "--env", "umaze", "--mode", "sideways"]),
        "invalid value 'sideways' for '--mode",
    );
    assert_one_line_error(
        &run(&["eval", "--env", "umaze", "--planner", "adam"]),
        "invalid value 'adam' for '--planner",
    );
    assert_one_line_error(
        &run(&["eval", "--env", "umaze", "--mode", "mpc", "--cost", "weighted"]),
        "--cost applies to open loop",
    );
}

/// A recipe sets every training option but λ, the length and the seed: naming one of the others
/// beside it is refused, naming both flags, before any data is read or file written.
#[test]
fn train_refuses_a_recipe_beside_an_option_it_sets() {
    let out = tmp("recipe.safetensors");
    for (flag, value) in
        [("--var-weight", "1"), ("--lr-encoder", "1e-6"), ("--lr-schedule", "cosine"), ("--batch", "8")]
    {
        let args = ["train", "--env", "wall", "--lambda", "1", "--recipe", "paper", flag, value];
        let result = run(&[&args[..], &["--data", "missing.safetensors", "--out", &out]].concat());
        assert_one_line_error(&result, "--recipe");
        let err = String::from_utf8_lossy(&result.stderr);
        assert!(err.contains(flag) && err.contains("cannot be used with"), "{flag}: {err}");
        assert!(!std::path::Path::new(&out).exists(), "{flag}: a file was written");
    }
    // λ, the length and the seed are the run's own: the recipe is accepted with them (and the
    // command gets as far as reading the data).
    let args = ["--recipe", "paper-hinge", "--lambda", "0", "--epochs", "2", "--windows", "1", "--seed", "4"];
    let result =
        run(&[&["train", "--env", "wall"], &args[..], &["--data", "missing.safetensors", "--out", &out]].concat());
    assert_one_line_error(&result, "cannot read missing.safetensors");
}

/// `--visual-dim N` sizes a global model's visual latent (the proprio embedding on top); zero or
/// a spatial latent is refused before any data is read.
#[test]
fn train_sizes_the_visual_latent_with_visual_dim() {
    let out = tmp("vdim.safetensors");
    for args in [&["--visual-dim", "0"][..], &["--visual-dim", "32", "--latent", "spatial"][..]] {
        let base = ["train", "--env", "wall", "--lambda", "0", "--data", "missing.safetensors", "--out", &out];
        assert_one_line_error(&run(&[&base[..], args].concat()), "--visual-dim");
    }
    let data = tmp("vdim-data.safetensors");
    let gen = run(&["gen-data", "--env", "wall", "--episodes", "12", "--steps", "24", "--seed", "1", "--out", &data]);
    assert!(gen.status.success(), "{}", String::from_utf8_lossy(&gen.stderr));
    let ckpt = tmp("vdim.ckpt");
    let args = ["--lambda", "0", "--epochs", "1", "--windows", "1", "--batch", "4", "--visual-dim", "24"];
    let train =
        run(&[&["train", "--env", "wall"], &args[..], &["--data", &data, "--out", &out, "--checkpoint", &ckpt]]
            .concat());
    assert!(train.status.success(), "{}", String::from_utf8_lossy(&train.stderr));
    let model = straightedge::model::weights::load(&std::fs::read(&out).unwrap(), Some(EnvKind::Wall)).unwrap();
    assert_eq!((model.cfg.visual_dim(), model.cfg.latent_dim), (24, 24 + model.cfg.proprio_emb));
    assert_eq!(model.cfg.proprio_emb, 10);
    // A resumed run keeps its checkpoint's λ: another one is refused, not ignored.
    let resume = ["--epochs", "1", "--data", &data, "--out", &out, "--resume", &ckpt];
    assert_one_line_error(&run(&[&["train", "--env", "wall", "--lambda", "1"], &resume[..]].concat()), "λ = 0");
    let again = run(&[&["train", "--env", "wall", "--lambda", "0"], &resume[..]].concat());
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
}

/// `eval --json` on the shipped UMaze models: the planner options are the one planner-options
/// type's flags, and the JSON has the documented shape.
#[test]
fn eval_prints_the_documented_json_with_the_planner_options_given() {
    let weights = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights");
    let args = ["eval", "--env", "umaze", "--episodes", "2", "--seeds", "0,1", "--weights", weights, "--json"];
    let out = run(&[&args[..], &["--restarts", "2", "--plan-seed", "3", "--budget", "7"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["env"].as_str(), v["planner"].as_str(), v["mode"].as_str()),
        (Some("umaze"), Some("gd"), Some("open-loop"))
    );
    assert_eq!((v["episodes"].as_u64(), v["mpc_budget_replans"].as_u64()), (Some(2), Some(7)));
    assert_eq!(v["seeds"], serde_json::json!([0, 1]));
    assert_eq!((v["pairs_protocol"].as_str(), v["pairs_salt"].as_str()), (Some("paper"), Some("0x6576616c70616972")));
    assert_eq!(
        v["pairs"].as_array().map(|p| p.iter().map(|s| s.as_array().unwrap().len()).collect()),
        Some(vec![2, 2])
    );
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 2, "the shipped straight and plain models");
    for r in results {
        let keys: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, ["model", "per_seed", "plan_ms_mean", "success_mean", "success_std", "variant"]);
        let seeds = r["per_seed"].as_array().unwrap();
        assert_eq!(seeds.len(), 2);
        let rate = seeds.iter().flat_map(|s| s["success"].as_array().unwrap()).filter(|b| b.as_bool().unwrap()).count();
        assert_eq!(r["success_mean"].as_f64(), Some(rate as f64 / 4.0));
        assert_eq!(seeds[0]["plan_cost"].as_array().map(Vec::len), Some(2), "open loop reports each plan's cost");
    }
    // The text output reads the same numbers.
    let text = run(&[&args[..args.len() - 1], &["--restarts", "2", "--plan-seed", "3"]].concat());
    let text = String::from_utf8_lossy(&text.stdout);
    for r in results {
        let line = format!(
            "\"{}\": {:.1} ± {:.1} % success",
            r["model"].as_str().unwrap(),
            100.0 * r["success_mean"].as_f64().unwrap(),
            100.0 * r["success_std"].as_f64().unwrap()
        );
        assert!(text.contains(&line), "{text:?} lacks {line:?}");
    }
}

#[test]
fn gen_data_writes_a_dataset_that_reads_back() {
    let path = tmp("wall.safetensors");
    let out = run(&["gen-data", "--env", "wall", "--episodes", "3", "--steps", "10", "--seed", "4", "--out", &path]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let data = Dataset::from_safetensors(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!((data.episodes, data.steps, data.image_size), (3, 10, 64));
    assert_eq!(data.obs.len(), 3 * 11 * 64 * 64 * 3);
    assert_eq!(data.state_names, ["x", "y", "door_y"]);
}

#[test]
fn geodesic_prints_the_documented_json() {
    let out = run(&["geodesic", "--env", "umaze", "--goal", "1,1", "--neighbors", "4", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["env"], "umaze");
    assert_eq!(v["grid"]["width"], 40);
    assert_eq!(v["cell_size"], 0.125);
    let rows = v["distances"].as_array().unwrap();
    assert_eq!(rows.len(), 40);
    assert!(rows[0][0].is_null(), "a wall cell is null");
    // The goal (1, 1) lies in cell (12, 12) at 8 cells per unit, origin −0.5.
    assert_eq!(rows[12][12], 0.0);
    let seeded = run(&["geodesic", "--env", "medium", "--goal-seed", "9", "--json"]);
    assert!(seeded.status.success());
    assert_eq!(seeded.stdout, run(&["geodesic", "--env", "medium", "--goal-seed", "9", "--json"]).stdout);
    // --goal-seed S is the goal of evaluation pair S, as heatmap's.
    let v: serde_json::Value = serde_json::from_slice(&seeded.stdout).unwrap();
    let g = straightedge::env::make(EnvKind::Medium).sample_start_goal(9).unwrap().goal;
    assert_eq!(v["goal"], serde_json::json!([g[0], g[1]]));
    let both = run(&["geodesic", "--env", "medium", "--goal-seed", "9", "--goal", "1,1"]);
    assert!(!both.status.success() && String::from_utf8_lossy(&both.stderr).contains("--goal"));
}

/// `bench` runs candle on one thread unless told otherwise; `CANDLE_NUM_THREADS` reaches candle's
/// matrix products (as `RAYON_NUM_THREADS`, the variable candle 0.11.1 reads for them), and an
/// explicit `RAYON_NUM_THREADS` wins. The JSON reports the count candle uses.
#[test]
fn bench_reports_the_thread_count_candle_uses() {
    let empty = tmp("no-weights");
    std::fs::create_dir_all(&empty).unwrap();
    let run = |vars: &[(&str, &str)]| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_straightedge"));
        cmd.args(["bench", "--weights", &empty, "--json"])
            .env_remove("RAYON_NUM_THREADS")
            .env_remove("CANDLE_NUM_THREADS");
        for (k, v) in vars {
            cmd.env(k, v);
        }
        cmd.output().expect("run straightedge")
    };
    let threads = |vars: &[(&str, &str)]| {
        let out = run(vars);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("bench prints JSON");
        assert_eq!(json["cases"].as_array().map(Vec::len), Some(0), "no weights, no cases: {json}");
        json["threads"].as_u64().expect("a thread count")
    };
    assert_eq!(threads(&[]), 1);
    assert_eq!(threads(&[("CANDLE_NUM_THREADS", "3")]), 3);
    assert_eq!(threads(&[("CANDLE_NUM_THREADS", "3"), ("RAYON_NUM_THREADS", "2")]), 2);
    // Not a thread count: an error naming the variable, not a silent thread per core.
    for (var, value) in [("CANDLE_NUM_THREADS", "one"), ("RAYON_NUM_THREADS", "0"), ("CANDLE_NUM_THREADS", "-2")] {
        let out = run(&[(var, value)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(var) && err.contains("whole number"), "{var}={value}: {err}");
    }
}
