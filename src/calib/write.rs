//! Writing `camera.json` after a calibration: the CONTRACT layout, a timestamped backup of the
//! file it replaces (so that the technician's Revert, or a person, can restore it), and an
//! atomic replace (a crash mid-write leaves the old file or the new one, never half of one).

use super::{CalibError, CameraCalib};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

const SECONDS_PER_DAY: u64 = 86_400;

/// The contents of a `camera.json` for `calib` (CONTRACT.md), pretty-printed.
pub fn camera_json(calib: &CameraCalib) -> String {
    let r = &calib.camera_from_world_rotation;
    let t = &calib.camera_from_world_translation;
    let document = json!({
        "image_width": calib.image_width,
        "image_height": calib.image_height,
        "fx": calib.fx, "fy": calib.fy, "cx": calib.cx, "cy": calib.cy,
        "dist": calib.dist,
        "world_to_camera": {
            "rotation": (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect::<Vec<_>>(),
            "translation": [t.x, t.y, t.z],
        },
    });
    let mut text = serde_json::to_string_pretty(&document).unwrap_or_default();
    text.push('\n');
    text
}

impl CameraCalib {
    /// A short id of the calibration: the CRC-32 of its [`camera_json`] (so the same values give
    /// the same id however the file was formatted). The dashboard shows it in hex.
    pub fn id(&self) -> u32 {
        crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(camera_json(self).as_bytes())
    }
}

/// `YYYYMMDD-HHMMSS` (UTC) of a moment, for backup names that sort by time.
pub fn timestamp(now: SystemTime) -> String {
    let seconds = now.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, of_day) = (seconds / SECONDS_PER_DAY, seconds % SECONDS_PER_DAY);
    let (year, month, day) = civil_from_days(days as i64);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        of_day / 3600,
        of_day % 3600 / 60,
        of_day % 60
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z.rem_euclid(146_097);
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let mp = (5 * day_of_year + 2) / 153;
    let day = (day_of_year - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// Replaces `path` with `contents`, first copying the old file (if any) to
/// `NAME.YYYYMMDD-HHMMSS.bak` beside it. Returns the backup's path.
pub fn replace_with_backup(
    path: &Path,
    contents: impl AsRef<[u8]>,
    now: SystemTime,
) -> Result<Option<PathBuf>, CalibError> {
    let failed = |cause| CalibError::Read {
        path: path.to_path_buf(),
        cause,
    };
    let backup = if path.exists() {
        let name = path
            .file_name()
            .map_or_else(Default::default, |n| n.to_string_lossy().into_owned());
        let backup = path.with_file_name(format!("{name}.{}.bak", timestamp(now)));
        std::fs::copy(path, &backup).map_err(failed)?;
        Some(backup)
    } else {
        None
    };
    let extension = path
        .extension()
        .map_or_else(String::new, |e| e.to_string_lossy().into());
    let partial = path.with_extension(format!("{extension}.partial"));
    std::fs::write(&partial, contents).map_err(failed)?;
    std::fs::rename(&partial, path).map_err(failed)?;
    Ok(backup)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        assert_eq!(timestamp(UNIX_EPOCH), "19700101-000000");
        // 2026-12-15 01:02:03 UTC.
        let moment = UNIX_EPOCH + Duration::from_secs(1_797_296_523);
        assert_eq!(timestamp(moment), "20261215-010203");
        // A leap day.
        assert_eq!(
            timestamp(UNIX_EPOCH + Duration::from_secs(951_782_400)),
            "20000229-000000"
        );
    }

    #[test]
    fn a_calibration_of_arbitrary_values_reads_back_bit_for_bit_with_the_same_id() {
        let mut calib = crate::calib::Calibration::nominal().unwrap().camera;
        calib.fx = 560.059_314_159_265_3;
        calib.cy = 383.424_512_345_678_9;
        calib.dist[1] = 0.090_213_456_789_012_34;
        let rotation =
            nalgebra::Rotation3::new(nalgebra::Vector3::new(0.312_345_678_9, -1.1, 0.77));
        calib.camera_from_world_rotation = *rotation.matrix();
        let path = std::env::temp_dir().join(format!("atrs-roundtrip-{}.json", std::process::id()));
        let text = camera_json(&calib);
        let read = CameraCalib::parse(&path, text.as_bytes()).unwrap();
        assert_eq!(read, calib);
        assert_eq!(read.id(), calib.id());
    }

    #[test]
    fn a_written_camera_file_reads_back_equal_and_the_old_one_is_kept() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let nominal = crate::calib::Calibration::nominal().unwrap().camera;
        let path = dir.join("camera.json");
        std::fs::write(&path, "old").unwrap();
        let backup = replace_with_backup(&path, camera_json(&nominal), UNIX_EPOCH)
            .unwrap()
            .unwrap();
        assert_eq!(std::fs::read_to_string(&backup).unwrap(), "old");
        assert!(backup.ends_with("camera.json.19700101-000000.bak"));
        assert_eq!(CameraCalib::load(&path).unwrap(), nominal);
    }
}
