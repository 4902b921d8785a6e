//! Simulated studies depend on their seed alone: the same seed gives the same document whatever
//! the thread count, and a host so slow that every step is over budget changes the reported
//! timings, never the outcomes (simulated runs count overruns instead of stopping on them).
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::Calibration;
use atrs::engine::links::StepTimer;
use atrs::study::shard::Shard;
use atrs::study::simulate::{SimulationKit, SimulationStudy, SiteLinks, run_simulation};
use serde_json::Value;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

const TRIALS: usize = 6;
const SEED: u64 = 11;
const LUX: [f64; 3] = [5.0, 40.0, 95.0];

/// A step timer whose every reading is `tick_us` microseconds after the previous one: a host of
/// exactly known speed.
struct Ticking {
    readings: AtomicU64,
    tick_us: u64,
}

impl StepTimer for Ticking {
    fn now_s(&self) -> f64 {
        let reading = self.readings.fetch_add(1, Ordering::Relaxed);
        (reading * self.tick_us) as f64 * 1e-6
    }
}

fn kit_on_a_host_where_every_reading_takes(tick_us: u64) -> SimulationKit {
    let mut kit = SimulationKit::new(&Calibration::nominal().unwrap());
    kit.step_timer = Arc::new(move || {
        Box::new(Ticking {
            readings: AtomicU64::new(0),
            tick_us,
        })
    });
    kit
}

/// The study's JSON document, without `elapsed_s` (the wall time of the whole run).
fn study(kit: &SimulationKit, threads: usize) -> Value {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let study = SimulationStudy::new(&kit.calib, TRIALS, SEED, &LUX, SiteLinks::Simulated);
    let tally = pool.install(|| run_simulation(kit, &study, Shard::WHOLE, &|| {}));
    let mut json = serde_json::to_value(study.summary(&tally, 0.0)).unwrap();
    json.as_object_mut().unwrap().remove("elapsed_s");
    json
}

fn without(mut json: Value, fields: &[&str]) -> Value {
    for field in fields {
        json.as_object_mut().unwrap().remove(*field);
    }
    json
}

#[test]
fn one_seed_gives_one_document_whatever_the_thread_count() {
    let kit = kit_on_a_host_where_every_reading_takes(100);
    let two_threads = study(&kit, 2);
    assert_eq!(two_threads["trials"], TRIALS);
    assert_eq!(study(&kit, 2), two_threads, "run again");
    assert_eq!(study(&kit, 1), two_threads, "on one thread");
}

#[test]
fn a_host_too_slow_for_every_step_changes_the_timings_not_the_outcomes() {
    // 0.1 ms a reading: every step well within its 67 ms budget.
    let quick = study(&kit_on_a_host_where_every_reading_takes(100), 2);
    // 100 ms a reading: every step over budget.
    let slow = study(&kit_on_a_host_where_every_reading_takes(100_000), 2);
    assert_eq!(quick["timing"]["overruns"], 0);
    let overruns = slow["timing"]["overruns"].as_u64().unwrap();
    // A docking from the handoff box takes at least 4 s (60 steps) at 0.3 m/s: all over budget.
    assert!(
        overruns > 60 * TRIALS as u64,
        "{overruns} steps over budget"
    );
    assert_eq!(without(quick, &["timing"]), without(slow, &["timing"]));
}

/// `atrs simulate --json` on the same seed, as a script would run it.
fn simulate_cli() -> Value {
    let output = Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args([
            "simulate", "--trials", "4", "--seed", "3", "--lux", "5,95", "--json",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run atrs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("one JSON document")
}

#[test]
fn atrs_simulate_twice_with_one_seed_prints_the_same_results() {
    let first = simulate_cli();
    let second = simulate_cli();
    assert_eq!(first["successes"], 4, "{first}");
    // `elapsed_s` and `timing` are what this host measured; everything else is the seed's.
    assert_eq!(
        without(first, &["elapsed_s", "timing"]),
        without(second, &["elapsed_s", "timing"])
    );
}
