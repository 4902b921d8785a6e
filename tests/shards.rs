//! Studies in shards (CONTRACT.md, "Shards"): three shards of `atrs simulate` and of `atrs
//! montecarlo`, merged in any order, give the unsharded run's document; `atrs merge` refuses a
//! missing, repeated or mismatched shard, naming the file.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ATRS: &str = env!("CARGO_BIN_EXE_atrs");
const SIMULATE: [&str; 6] = ["simulate", "--trials", "7", "--seed", "4", "--json"];
const MONTECARLO: [&str; 10] = [
    "montecarlo",
    "--trials",
    "400",
    "--kp",
    "0.5,1.5",
    "--controller",
    "hybrid",
    "--noise",
    "harsh",
    "--json",
];

fn atrs(args: &[&str]) -> Output {
    Command::new(ATRS).args(args).output().unwrap()
}

/// Runs `args` (a study with `--json`) and parses its document.
fn document(args: &[&str]) -> Value {
    let output = atrs(args);
    assert!(output.status.success(), "{args:?}: {output:?}");
    serde_json::from_slice(&output.stdout).unwrap()
}

/// Writes the documents of `shards` of the study `args` split `count` ways into `dir`, named
/// after `study`.
fn write_shards(
    dir: &Path,
    study: &str,
    args: &[&str],
    shards: &[usize],
    count: usize,
) -> Vec<PathBuf> {
    shards
        .iter()
        .map(|index| {
            let shard = format!("{index}/{count}");
            let output = atrs(&[args, &["--shard", &shard]].concat());
            assert!(output.status.success(), "{output:?}");
            let path = dir.join(format!("{study}-shard-{index}-of-{count}.json"));
            std::fs::write(&path, &output.stdout).unwrap();
            path
        })
        .collect()
}

fn merge(paths: &[PathBuf]) -> Output {
    let mut command = Command::new(ATRS);
    command.arg("merge").args(paths);
    command.output().unwrap()
}

fn merged(paths: &[PathBuf]) -> Value {
    let output = merge(paths);
    assert!(output.status.success(), "{output:?}");
    serde_json::from_slice(&output.stdout).unwrap()
}

/// The document without the fields the host decides: the wall time and, for `simulate`, the
/// step times it measured.
fn seed_decided(mut json: Value) -> Value {
    let object = json.as_object_mut().unwrap();
    object.remove("elapsed_s");
    object.remove("timing");
    json
}

fn elapsed_s(json: &Value) -> f64 {
    json["elapsed_s"].as_f64().unwrap()
}

#[test]
fn three_simulate_shards_merged_in_any_order_give_the_unsharded_document() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let whole = document(&SIMULATE);
    let shards = write_shards(dir, "simulate", &SIMULATE, &[2, 0, 1], 3);
    let first: Value = serde_json::from_slice(&std::fs::read(&shards[1]).unwrap()).unwrap();
    assert_eq!(first["shard"], serde_json::json!([0, 3]));
    assert_eq!(first["trials"], 3, "shard 0 of 3 has trials 0, 3 and 6");
    let merged = merged(&shards);
    assert!(merged.get("shard").is_none() && merged.get("records").is_none());
    assert_eq!(seed_decided(merged.clone()), seed_decided(whole.clone()));
    assert_eq!(
        merged["timing"].as_object().unwrap().len(),
        whole["timing"].as_object().unwrap().len()
    );
    let shard_times: f64 = shards
        .iter()
        .map(|path| elapsed_s(&serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()))
        .sum();
    assert!((elapsed_s(&merged) - shard_times).abs() < 1e-9);
}

#[test]
fn three_montecarlo_shards_merged_in_any_order_give_the_unsharded_document() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let whole = document(&MONTECARLO);
    let shards = write_shards(dir, "montecarlo", &MONTECARLO, &[1, 2, 0], 3);
    let merged = merged(&shards);
    assert_eq!(seed_decided(merged.clone()), seed_decided(whole.clone()));
    // Field for field, the floats too: the same text but for the wall time.
    let (mut a, mut b) = (merged, whole);
    a["elapsed_s"] = Value::Null;
    b["elapsed_s"] = Value::Null;
    assert_eq!(a.to_string(), b.to_string());
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn merge_refuses_a_missing_a_repeated_or_a_mismatched_shard_naming_the_file() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let shards = write_shards(dir, "montecarlo", &MONTECARLO, &[0, 1, 2], 3);
    let other_seed = [&MONTECARLO[..], &["--seed", "9"]].concat();
    let other_seed = write_shards(dir, "seed-9", &other_seed, &[2], 3);
    let other_flags = [&MONTECARLO[..], &["--recovery", "spot"]].concat();
    let other_flags = write_shards(dir, "spot", &other_flags, &[2], 3);
    let other_trials = MONTECARLO.map(|arg| if arg == "400" { "401" } else { arg });
    let other_trials = write_shards(dir, "401-trials", &other_trials, &[2], 3);
    let other_count = write_shards(dir, "4-shards", &MONTECARLO, &[2], 4);
    let name = |path: &PathBuf| path.display().to_string();

    let missing = merge(&shards[..2]);
    assert!(!missing.status.success());
    assert!(
        stderr(&missing).contains("shards [2] of 3 are missing"),
        "{missing:?}"
    );

    let repeated = merge(&[shards.clone(), vec![shards[1].clone()]].concat());
    assert!(!repeated.status.success());
    assert!(
        stderr(&repeated).contains("repeats shard 1/3"),
        "{repeated:?}"
    );

    for (odd, field) in [
        (&other_seed[0], "study.seed"),
        (&other_flags[0], "study.recovery"),
        (&other_trials[0], "study.trials"),
        (&other_count[0], "shard"),
    ] {
        let output = merge(&[shards[0].clone(), shards[1].clone(), odd.clone()]);
        assert!(!output.status.success(), "{field}");
        let text = stderr(&output);
        assert!(text.contains(&name(odd)) && text.contains(field), "{text}");
    }
}

#[test]
fn merge_names_a_file_that_is_not_a_shard_or_whose_records_were_cut() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let shards = write_shards(dir, "simulate", &SIMULATE, &[0, 1], 2);
    let unsharded = dir.join("unsharded.json");
    std::fs::write(&unsharded, atrs(&MONTECARLO).stdout).unwrap();
    let output = merge(&[shards[0].clone(), unsharded.clone()]);
    let text = stderr(&output);
    assert!(
        !output.status.success() && text.contains("unsharded.json is not a shard"),
        "{text}"
    );
    assert_eq!(
        text.matches("missing field").count(),
        1,
        "the cause told once: {text}"
    );

    let mut cut: Value = serde_json::from_slice(&std::fs::read(&shards[1]).unwrap()).unwrap();
    cut["records"].as_array_mut().unwrap().pop();
    let cut_path = dir.join("cut.json");
    std::fs::write(&cut_path, cut.to_string()).unwrap();
    let output = merge(&[shards[0].clone(), cut_path]);
    let text = stderr(&output);
    assert!(
        !output.status.success() && text.contains("cut.json: its trial records"),
        "{text}"
    );

    let absent = dir.join("absent.json");
    let output = merge(&[shards[0].clone(), absent]);
    assert!(stderr(&output).contains("cannot read") && stderr(&output).contains("absent.json"));
}
