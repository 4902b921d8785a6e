//! The controller study: reproducible whatever the thread count, the paper's shape, the hybrid
//! beyond it, and `atrs montecarlo` as scripts use it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::Calibration;
use atrs::study::montecarlo::{
    ControllerKind, Gains, NoisePreset, RecoveryKind, Row, RowTally, StudyConfig, TrialDraws,
    run_rows, run_study, run_trial,
};
use std::process::Command;

fn study(controller: ControllerKind, kp: &[f64], trials: usize) -> StudyConfig {
    let site = Calibration::nominal().unwrap().site;
    let mut config = StudyConfig::paper(&site);
    config.controller = controller;
    config.trials = trials;
    config.gains = kp
        .iter()
        .map(|&kp| Gains {
            kp,
            kd: if controller == ControllerKind::P {
                0.0
            } else {
                2.0 * kp.sqrt()
            },
        })
        .collect();
    config
}

fn run_on(threads: usize, config: &StudyConfig) -> Vec<Row> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| run_study(config, &|_| {}))
}

#[test]
fn rows_stepped_in_lockstep_on_shared_draws_count_what_each_row_gives_alone() {
    for controller in [ControllerKind::Pd, ControllerKind::Hybrid] {
        let mut config = study(controller, &[0.1, 0.5, 1.0, 2.0], 40);
        config.noise = NoisePreset::Harsh.model();
        let mut together = vec![RowTally::default(); config.gains.len()];
        let mut alone = together.clone();
        for trial in 0..config.trials {
            run_rows(&config, &mut TrialDraws::new(&config, trial), &mut together);
            for (row, tally) in alone.iter_mut().enumerate() {
                tally.add(&run_trial(&config, row, trial, false));
            }
        }
        assert_eq!(together, alone, "{controller:?}");
        assert!(together.iter().all(|t| t.trials == config.trials));
    }
}

#[test]
fn the_same_seed_gives_the_same_table_on_one_and_two_threads() {
    let config = study(ControllerKind::Pd, &[0.3, 0.5, 1.2], 3000);
    assert_eq!(run_on(1, &config), run_on(2, &config));
    let other_seed = StudyConfig {
        seed: 2,
        ..config.clone()
    };
    assert_ne!(run_on(2, &config), run_on(2, &other_seed));
}

#[test]
fn the_paper_study_shape_is_reproduced() {
    let rows = run_on(2, &study(ControllerKind::Pd, &[0.5, 1.2, 2.0], 5000));
    // The stated model gives ~81 % at kp 0.5, ~98 % at 1.2, ~99.9 % at 2.0 (README table).
    assert!((rows[0].reliability - 0.81).abs() < 0.03, "{:?}", rows[0]);
    assert!(
        rows[1].reliability > 0.96 && rows[1].reliability < 0.995,
        "{:?}",
        rows[1]
    );
    assert!(rows[2].reliability > 0.995);
    assert!(
        rows[0].failures.lateral > 0,
        "kp 0.5 fails laterally: too little room to converge"
    );
}

#[test]
fn proportional_only_does_worse_than_pd() {
    let p = run_on(2, &study(ControllerKind::P, &[1.0], 3000));
    let pd = run_on(2, &study(ControllerKind::Pd, &[1.0], 3000));
    assert!(
        p[0].reliability + 0.2 < pd[0].reliability,
        "P {} vs PD {}",
        p[0].reliability,
        pd[0].reliability
    );
}

#[test]
fn the_hybrid_controller_reaches_three_nines_within_the_same_limits() {
    let rows = run_on(2, &study(ControllerKind::Hybrid, &[0.5, 1.0], 10_000));
    for row in rows {
        assert!(row.reliability >= 0.999, "{row:?}");
    }
}

#[test]
fn the_curved_recovery_docks_as_reliably_as_the_turn_on_the_spot_and_nearly_as_fast_as_the_straight_line()
 {
    let curve = study(ControllerKind::Hybrid, &[0.5, 2.0], 5000);
    let spot = StudyConfig {
        recovery: RecoveryKind::Spot,
        ..curve.clone()
    };
    let (curve_rows, spot_rows) = (run_on(2, &curve), run_on(2, &spot));
    for (curved, spotted) in curve_rows.iter().zip(&spot_rows) {
        assert!(curved.reliability >= 0.999, "{curved:?}");
        // Same starts, same noise: the same yardstick for both.
        assert_eq!(curved.mean_straight_time_s, spotted.mean_straight_time_s);
        let (curved_s, spotted_s) = (curved.mean_time_s.unwrap(), spotted.mean_time_s.unwrap());
        assert!(
            curved_s < 0.8 * spotted_s,
            "{curved_s} s against {spotted_s} s"
        );
        // The target: no more than 20 % above the straight line from the same starts.
        let straight_s = curved.mean_straight_time_s.unwrap();
        assert!(
            curved_s <= 1.2 * straight_s,
            "{curved_s} s against {straight_s} s"
        );
        assert!(curved.p95_time_s.unwrap() >= curved_s);
        assert!(
            (curved.spot_turns as f64) < 0.05 * curved.trials as f64,
            "{curved:?}"
        );
        assert_eq!(spotted.spot_turns, spotted.recoveries);
    }
}

#[test]
fn under_harsh_noise_the_curved_recovery_stays_near_the_turn_on_the_spot() {
    let mut curve = study(ControllerKind::Hybrid, &[1.0], 5000);
    curve.noise = NoisePreset::Harsh.model();
    let spot = StudyConfig {
        recovery: RecoveryKind::Spot,
        ..curve.clone()
    };
    let (curved, spotted) = (&run_on(2, &curve)[0], &run_on(2, &spot)[0]);
    assert!(curved.reliability >= 0.99, "{curved:?}");
    assert!(
        curved.reliability >= spotted.reliability - 0.005,
        "{curved:?} against {spotted:?}"
    );
}

fn atrs(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn montecarlo_json_has_the_contract_fields() {
    let output = atrs(&["montecarlo", "--trials", "500", "--kp", "0.5,1.0", "--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(document["trials"], 500);
    assert_eq!(document["seed"], 1);
    assert!(document["elapsed_s"].is_number());
    let rows = document["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["controller"], "pd");
    assert_eq!(rows[0]["kp"], 0.5);
    assert!((rows[0]["kd"].as_f64().unwrap() - std::f64::consts::SQRT_2).abs() < 1e-9);
    for key in ["trials", "successes", "reliability"] {
        assert!(rows[1][key].is_number(), "{key}");
    }
    assert_eq!(rows[1]["ci95"].as_array().unwrap().len(), 2);
    for key in ["lateral", "heading", "timeout"] {
        assert!(rows[1]["failures"][key].is_number(), "{key}");
    }
    for key in [
        "spot_turns",
        "mean_time_s",
        "p95_time_s",
        "mean_straight_time_s",
    ] {
        assert!(rows[1][key].is_number(), "{key}");
    }
    assert_eq!(document["recovery"], "curve");
    // The human table goes to stderr with --json.
    assert!(String::from_utf8_lossy(&output.stderr).contains("95% interval"));
}

#[test]
fn a_gain_range_expands_like_the_paper_sweep() {
    let output = atrs(&[
        "montecarlo",
        "--trials",
        "50",
        "--kp",
        "0.1:2.0:0.1",
        "--json",
    ]);
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let kps: Vec<f64> = document["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["kp"].as_f64().unwrap())
        .collect();
    assert_eq!(kps.len(), 20);
    assert_eq!((kps[0], kps[19]), (0.1, 2.0));
}

#[test]
fn bad_flags_are_clear_errors() {
    for (args, expected) in [
        (vec!["--kp", "fast"], "`fast`"),
        (vec!["--kp", "1:0:0.1"], "start <= stop"),
        (
            vec!["--kp", "0.5,1", "--kd", "1,2,3"],
            "--kd has 3 values for 2 kp values",
        ),
        (vec!["--threads", "0"], "`0` is outside 1 to 256"),
        (vec!["--latency", "9"], "9"),
        (vec!["--start-box", "-1,-2,0,1"], "X0 <= X1"),
        (vec!["--trials", "0"], "`0` is outside 1 to 10000000"),
    ] {
        let mut full = vec!["montecarlo"];
        full.extend(args.iter());
        let output = atrs(&full);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && stderr.contains(expected) && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}
