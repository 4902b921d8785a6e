//! The headless build (`--no-default-features`: no `gui`, so no eframe, no windowing or GL
//! libraries), as the cluster images run it (deploy/): it runs the studies, and asked for the
//! app it says why there is none. CI runs these with `cargo test --no-default-features --test
//! headless`; a default build has the app, and these tests are not compiled into it.
#![cfg(not(feature = "gui"))]
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

const ATRS: &str = env!("CARGO_BIN_EXE_atrs");

#[test]
fn the_headless_binary_runs_a_simulated_study() {
    let output = Command::new(ATRS)
        .args(["simulate", "--trials", "2", "--seed", "3", "--json"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(document["trials"], 2);
    assert_eq!(document["false_poses"], 0);
}

#[test]
fn the_headless_binary_asked_for_the_app_says_it_has_none() {
    for args in [&[][..], &["app"][..]] {
        let output = Command::new(ATRS).args(args).output().unwrap();
        assert!(!output.status.success());
        let text = String::from_utf8_lossy(&output.stderr);
        assert!(text.contains("headless build"), "{text}");
    }
}
