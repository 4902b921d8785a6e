//! `atrs campaign` as a cluster runs it: the plan's commands, two shards of a campaign with every
//! fault kind run as the plan says, and the report: every faulted docking ended docked or in a
//! safe stop in time, none drove on a wrong pose, and a missing shard is named.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const ATRS: &str = env!("CARGO_BIN_EXE_atrs");
const CAMPAIGN: &str = r#"{"name": "every-fault", "seed": 2, "trials_per_condition": 3,
  "faults": ["none", "rf_loss", "dropped_frames", "frozen_frames", "silent_lift",
             "lying_lift_sensor"]}"#;

fn atrs(args: &[&str]) -> Output {
    Command::new(ATRS).args(args).output().unwrap()
}

fn text(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Runs each line the plan printed (but the report), as a job array's tasks would.
fn run_plan(plan: &str) {
    for line in plan.lines().filter(|line| line.contains(" run ")) {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        let output = atrs(&args);
        assert!(output.status.success(), "{line}: {output:?}");
    }
}

#[test]
fn a_campaign_of_every_fault_in_two_shards_ends_every_docking_docked_or_stopped_in_time() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let file = dir.join("campaign.json");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let results = dir.join("results");
    let plan = atrs(&[
        "campaign",
        "plan",
        text(&file),
        "--shards",
        "2",
        "--out",
        text(&results),
    ]);
    assert!(plan.status.success(), "{plan:?}");
    let plan = String::from_utf8(plan.stdout).unwrap();
    assert_eq!(plan.lines().count(), 3, "two shards and the report: {plan}");
    assert!(plan.contains("--shard 1/2") && plan.contains("campaign report"));
    run_plan(&plan);

    let report = atrs(&["campaign", "report", text(&results)]);
    assert!(report.status.success(), "{report:?}");
    let table = String::from_utf8(report.stdout).unwrap();
    assert_eq!(table.matches("| 20 kLux").count(), 6, "{table}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("report/report.json")).unwrap())
            .unwrap();
    assert_eq!(json["trials"], 18);
    for row in json["rows"].as_array().unwrap() {
        let label = row["label"].as_str().unwrap();
        assert_eq!(row["trials"], 3, "{label}");
        assert_eq!(row["acceptable"], 3, "{label}: {row}");
        let verdicts = row["verdicts"].as_object().unwrap();
        for bad in [
            "moved_on_wrong_pose",
            "falsely_docked",
            "safe_stop_late",
            "timeout",
        ] {
            assert!(verdicts.get(bad).is_none(), "{label}: {row}");
        }
    }
    assert_eq!(json["rows"][0]["docked"], 3, "no fault: all dock");
    for figure in ["reliability.png", "outcomes.png", "report.md"] {
        assert!(results.join("report").join(figure).is_file(), "{figure}");
    }
}

#[test]
fn a_campaign_report_with_a_shard_missing_names_it_and_a_bad_file_names_the_field() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let file = dir.join("small.json");
    std::fs::write(&file, r#"{"name": "small", "trials_per_condition": 2}"#).unwrap();
    let results = dir.join("results");
    let run = atrs(&[
        "campaign",
        "run",
        text(&file),
        "--shard",
        "1/3",
        "--out",
        text(&results),
    ]);
    assert!(run.status.success(), "{run:?}");
    assert!(results.join("small-shard-1-of-3.json").is_file());
    let report = atrs(&["campaign", "report", text(&results)]);
    let error = String::from_utf8_lossy(&report.stderr);
    assert!(
        !report.status.success() && error.contains("shards [0, 2] of 3 are missing"),
        "{error}"
    );

    std::fs::write(&file, r#"{"name": "small", "trials": 2}"#).unwrap();
    let plan = atrs(&["campaign", "plan", text(&file), "--shards", "2"]);
    let error = String::from_utf8_lossy(&plan.stderr);
    assert!(!plan.status.success(), "{error}");
    assert!(
        error.contains("small.json") && error.contains("unknown field `trials`"),
        "{error}"
    );
}

/// Runs shard `index`/`count` of `campaign` (named `name`) on the nominal calibration into
/// `dir`, and returns the shard document it wrote.
fn run_one_shard(campaign: &Path, name: &str, index: usize, count: usize, dir: &Path) -> Value {
    let calib = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    let shard = format!("{index}/{count}");
    let output = atrs(&[
        "campaign",
        "run",
        text(campaign),
        "--calib",
        text(&calib),
        "--shard",
        &shard,
        "--out",
        text(dir),
    ]);
    assert!(output.status.success(), "{output:?}");
    let path = dir.join(format!("{name}-shard-{index}-of-{count}.json"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The one docking of the 10,000-docking fault campaign that once ended falsely docked: the
/// vision read the chair at x >= 0 0.14 mm short of the end stop, the chair was stopped there,
/// never touched the stop (so the lock never engaged), and the lock sensor lied in the wait.
#[test]
fn a_chair_read_at_the_dock_a_hair_short_of_the_end_stop_still_docks_locked() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let campaign = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/campaigns/faults-10k.json");
    let shard = run_one_shard(&campaign, "faults-10k", 9723, 10_000, dir);
    let record = &shard["records"][0];
    assert_eq!(record["trial"], 9723);
    assert_eq!(record["verdict"], "docked_before_fault", "{record}");
}

/// A bag hung over the outer side of the left armrest mid-docking, 40 % of the print's
/// diameter: the chair is tracked on the rest of that print, steered as the controller turns it,
/// and docks; where the covered print is lost, it stops. Never a move on a wrong pose. (Before
/// the heading anchor followed the commanded turns and the jump rule held relocalised poses
/// back, 1 of 12 such dockings docked and one drove on a pose 14 cm and 25 degrees off; before
/// the covered print was looked for at the last pose turned by the commanded turn, these 12
/// docked 10.)
#[test]
fn a_bag_over_part_of_one_print_mid_docking_is_docked_through_never_driven_on_a_wrong_pose() {
    let docked = covered_dockings("covered", "");
    assert!(docked >= 11, "{docked} of 12 docked");
}

/// The same dockings with a chair that ramps to each command (a first-order lag of 0.2 s, as a
/// real chair's motors and drive have) and an engine that knows it: the turn told to the
/// tracker is the chair's expected one. With the commanded turn told instead, 12 of 30 such
/// dockings docked (18 lost the covered print: it was looked for where the chair had not yet
/// turned); with the expected one, 29 of 30.
#[test]
fn a_chair_that_ramps_to_its_commands_is_docked_through_a_bag_as_a_prompt_one_is() {
    let docked = covered_dockings("covered-ramp", r#", "chair_response_time_s": 0.2"#);
    assert!(docked >= 11, "{docked} of 12 docked");
}

/// Runs 12 dockings of seed 11 at 20 kLux with a bag over part of one print (and `extra`
/// fields of the campaign file); asserts each ended docked or in a safe stop and none moved on
/// a wrong pose; returns how many docked.
fn covered_dockings(name: &str, extra: &str) -> usize {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let campaign = dir.join("covered.json");
    let file = format!(
        r#"{{"name": "{name}", "seed": 11, "trials_per_condition": 12, "lux_klux": [20],
            "faults": ["covered_fiducial"]{extra}}}"#
    );
    std::fs::write(&campaign, file).unwrap();
    let shard = run_one_shard(&campaign, name, 0, 1, dir);
    let records = shard["records"].as_array().unwrap();
    for record in records {
        assert!(
            ["docked", "safe_stop"].contains(&record["verdict"].as_str().unwrap()),
            "{record}"
        );
        assert_eq!(record["wrong_pose_moves"], 0, "{record}");
    }
    records.iter().filter(|r| r["verdict"] == "docked").count()
}

/// A camera knocked since it was calibrated: the drift check on the first frame refuses the
/// docking (`calibration_drift`), and the campaign says so rather than "timeout".
#[test]
fn a_docking_refused_for_a_knocked_camera_is_reported_refused_with_its_code() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let campaign = dir.join("knocked.json");
    std::fs::write(
        &campaign,
        r#"{"name": "knocked", "trials_per_condition": 2, "camera_bumps_deg": [[0.5, 0.5]]}"#,
    )
    .unwrap();
    let shard = run_one_shard(&campaign, "knocked", 0, 1, dir);
    for record in shard["records"].as_array().unwrap() {
        assert_eq!(record["verdict"], "refused", "{record}");
        assert_eq!(record["code"], "calibration_drift", "{record}");
    }
}
