//! Every parser of outside input as one function of bytes, the fuzzing entry points: the fuzz
//! targets (`fuzz/`, nightly `cargo fuzz`) and the corpus replay (`tests/fuzz_corpus.rs`, stable
//! `cargo test`) call exactly these. Each must return, never panic or hang, whatever the bytes;
//! what they return is only whether the input was accepted.

use crate::calib::{CameraCalib, SiteCalib, check_geometry};
use crate::io::hardware::HardwareConfig;
use crate::io::protocol::Decoder;
use std::path::Path;

/// The serial links' stream decoder, fed `bytes` in pieces of the sizes the first byte gives
/// (a serial port delivers what it has, not whole frames); how many frames came out.
pub fn protocol_stream(bytes: &[u8]) -> usize {
    let Some((&piece, rest)) = bytes.split_first() else {
        return 0;
    };
    let piece = usize::from(piece).max(1);
    let mut decoder = Decoder::default();
    let mut frames = 0;
    for chunk in rest.chunks(piece) {
        decoder.push(chunk);
        while decoder.next_frame().is_some() {
            frames += 1;
        }
    }
    frames
}

/// A `camera.json`.
pub fn camera_json(bytes: &[u8]) -> bool {
    CameraCalib::parse(Path::new("camera.json"), bytes).is_ok()
}

/// A `site.json`.
pub fn site_json(bytes: &[u8]) -> bool {
    SiteCalib::parse(Path::new("site.json"), bytes).is_ok()
}

/// A whole calibration: `camera.json` and `site.json` separated by a NUL byte, each parsed,
/// then checked together.
pub fn calibration(bytes: &[u8]) -> bool {
    let mut files = bytes.splitn(2, |&b| b == 0);
    let (Some(camera), Some(site)) = (files.next(), files.next()) else {
        return false;
    };
    let camera_path = Path::new("camera.json");
    match (
        CameraCalib::parse(camera_path, camera),
        SiteCalib::parse(Path::new("site.json"), site),
    ) {
        (Ok(camera), Ok(site)) => check_geometry(camera, site, camera_path).is_ok(),
        _ => false,
    }
}

/// A `hardware.json`.
pub fn hardware_json(bytes: &[u8]) -> bool {
    HardwareConfig::parse(Path::new("hardware.json"), bytes).is_ok()
}

/// An image file (PNG or JPEG) read as a camera frame.
pub fn image_file(bytes: &[u8]) -> bool {
    crate::io::image_file::decode_gray(bytes).is_ok()
}

/// A campaign file (`atrs campaign`).
pub fn campaign_json(bytes: &[u8]) -> bool {
    crate::study::campaign::CampaignFile::parse(Path::new("campaign.json"), bytes).is_ok()
}

/// A study's shard document, as `atrs merge` reads it: the header, then its kind's part and its
/// records against its shard (merged alone, as if it were the only shard).
pub fn shard_json(bytes: &[u8]) -> bool {
    let path = Path::new("shard.json");
    crate::study::shard::ShardFile::from_bytes(path, bytes)
        .and_then(|file| crate::study::merge_shards(&[file]))
        .is_ok()
}

/// An entry point and its name (the fuzz target's and its corpus folder's).
pub type EntryPoint = (&'static str, fn(&[u8]));

/// Every entry point by name.
pub const ENTRY_POINTS: [EntryPoint; 8] = [
    ("protocol_stream", |b| {
        protocol_stream(b);
    }),
    ("camera_json", |b| {
        camera_json(b);
    }),
    ("site_json", |b| {
        site_json(b);
    }),
    ("calibration", |b| {
        calibration(b);
    }),
    ("hardware_json", |b| {
        hardware_json(b);
    }),
    ("image_file", |b| {
        image_file(b);
    }),
    ("campaign_json", |b| {
        campaign_json(b);
    }),
    ("shard_json", |b| {
        shard_json(b);
    }),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal(file: &str) -> Vec<u8> {
        std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("calib")
                .join(file),
        )
        .unwrap()
    }

    #[test]
    fn the_committed_files_are_accepted_by_their_entry_points() {
        assert!(camera_json(&nominal("camera.json")));
        assert!(site_json(&nominal("site.json")));
        assert!(hardware_json(&nominal("hardware.json")));
        let both = [nominal("camera.json"), vec![0], nominal("site.json")].concat();
        assert!(calibration(&both));
    }

    #[test]
    fn a_stream_of_frames_in_small_pieces_decodes_whole() {
        use crate::io::protocol::{Message, encode};
        let stream: Vec<u8> = (0..5)
            .flat_map(|s| encode(s, &Message::Heartbeat))
            .collect();
        assert_eq!(protocol_stream(&[[3].as_slice(), &stream].concat()), 5);
        assert_eq!(protocol_stream(&[]), 0);
    }
}
