//! Running the `atrs` binary as a script does, and reading its JSON lines.

use std::path::Path;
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

/// Panics with its stderr unless the command succeeded.
pub fn succeeded(output: &Output) -> &Output {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// A calibration folder of its own (`name` keeps parallel tests apart): the nominal camera and
/// site, no reference view and no template.
pub fn calib_copy(name: &str) -> tempfile::TempDir {
    let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let dir = scratch.path();
    let nominal = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    for file in ["camera.json", "site.json"] {
        std::fs::copy(nominal.join(file), dir.join(file)).unwrap();
    }
    scratch
}

/// `atrs render --calib CALIB --out OUT` with `extra` flags, which must succeed.
pub fn render(calib: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "render",
        "--calib",
        calib.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    succeeded(&atrs(&args));
}
