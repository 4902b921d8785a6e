//! The fuzzing corpus replayed on stable: every input the fuzzers kept (`fuzz/corpus/<target>/`,
//! minimised), the hand-made seeds (`fuzz/seeds/<target>/`), and every input that once broke a
//! parser (`fuzz/regressions/<target>/`), goes through the same entry point as the fuzz target
//! (`atrs::inputs`). An entry point that panics fails this test; one that hangs, never ends it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::inputs::{ENTRY_POINTS, protocol_stream};
use std::path::{Path, PathBuf};

fn inputs_of(folder: &str, target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(folder)
        .join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.is_file())
        .collect();
    files.sort();
    files
}

#[test]
fn every_kept_input_goes_through_its_entry_point_without_a_panic() {
    for (target, entry) in ENTRY_POINTS {
        let corpus = inputs_of("corpus", target);
        assert!(!corpus.is_empty(), "no corpus for {target}");
        let seeds = inputs_of("seeds", target);
        assert!(!seeds.is_empty(), "no seeds for {target}");
        let regressions = inputs_of("regressions", target);
        for path in corpus.iter().chain(&seeds).chain(&regressions) {
            let bytes = std::fs::read(path).unwrap();
            let outcome = std::panic::catch_unwind(|| entry(&bytes));
            assert!(outcome.is_ok(), "{target} panicked on {}", path.display());
        }
    }
}

#[test]
fn the_protocol_seeds_are_real_frames() {
    let seed = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/protocol_stream/frames_whole"),
    )
    .unwrap();
    assert_eq!(protocol_stream(&seed), 5, "the five seed frames decode");
}

#[test]
fn the_study_seeds_are_accepted_so_the_fuzzers_start_from_valid_documents() {
    for (target, entry) in [
        (
            "campaign_json",
            atrs::inputs::campaign_json as fn(&[u8]) -> bool,
        ),
        ("shard_json", atrs::inputs::shard_json),
    ] {
        for path in inputs_of("seeds", target) {
            let bytes = std::fs::read(&path).unwrap();
            assert!(entry(&bytes), "{target} refused {}", path.display());
        }
    }
}
