//! The `straightedge` CLI: each subcommand does its job, and bad input prints one clear line to
//! stderr and exits non-zero.
#![cfg(not(target_arch = "wasm32"))]

use std::process::{Command, Output};

use straightedge::env::dataset::Dataset;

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
