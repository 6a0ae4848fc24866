//! Rolls scripted actions through PushT from given start states, for `scripts/research/compare-pusht.py`.
//!
//! Reads one JSON array of cases from stdin, each `{"state": [7 numbers], "actions": [[dx, dy], …]}`,
//! and prints one JSON array with, per case, the states s_0 … s_T (s_0 as `set_state` leaves it).
//!
//! `cargo run --release --example pusht_rollout < cases.json`

use std::io::Read;

use straightedge::env::{make, EnvKind};

#[derive(serde::Deserialize)]
struct Case {
    state: Vec<f32>,
    actions: Vec<[f32; 2]>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut input = String::new();
    std::io::stdin().read_to_string(&mut input)?;
    let cases: Vec<Case> = serde_json::from_str(&input)?;
    let mut env = make(EnvKind::Pusht);
    let mut out = Vec::with_capacity(cases.len());
    for case in cases {
        env.set_state(&case.state)?;
        let mut states = vec![env.state()];
        for a in case.actions {
            states.push(env.step(a)?.state);
        }
        out.push(states);
    }
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}
