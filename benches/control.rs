//! Criterion benches of the controller study: one Monte Carlo trial per controller.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::Calibration;
use atrs::study::montecarlo::{ControllerKind, Gains, StudyConfig, run_trial};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn trial_benches(c: &mut Criterion) {
    let site = Calibration::nominal().expect("nominal calibration").site;
    for controller in [ControllerKind::Pd, ControllerKind::Hybrid] {
        let mut config = StudyConfig::paper(&site);
        config.controller = controller;
        config.gains = vec![Gains { kp: 1.0, kd: 2.0 }];
        let mut trial = 0;
        c.bench_function(
            &format!("one {controller:?} trial (kp 1.0)").to_lowercase(),
            |b| {
                b.iter(|| {
                    trial += 1;
                    run_trial(black_box(&config), 0, trial, false)
                })
            },
        );
    }
}

criterion_group!(benches, trial_benches);
criterion_main!(benches);
