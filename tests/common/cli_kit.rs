//! Running the `atrs` binary as a script does, and reading its JSON lines.

use std::process::{Command, Output};

/// Runs `atrs` with `args` from the repository's root.
pub fn atrs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run atrs")
}

/// Stdout as one JSON object per line.
pub fn json_lines(output: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}
