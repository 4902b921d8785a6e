//! The documented range of every numeric flag (README, "Flags and their ranges"), enforced
//! where the value enters: clap calls these parsers, so NaN, infinity and values that would
//! size work beyond reason (a billion trials, ten thousand threads, a gain list of 10^18
//! entries) are refused with the flag's range before anything is allocated.

use std::ops::RangeInclusive;

/// Dockings `atrs simulate` may run in one invocation (a docking is ~0.3 s of CPU: a million
/// is about 80 CPU-hours; bigger studies are sharded).
pub const SIMULATE_TRIALS: RangeInclusive<u64> = 1..=1_000_000;
/// Trials per gain of `atrs montecarlo`.
pub const MONTECARLO_TRIALS: RangeInclusive<u64> = 1..=10_000_000;
/// Trials over all gains of one `atrs montecarlo` run (about an hour on two cores).
pub const MONTECARLO_TOTAL_TRIALS: u64 = 1_000_000_000;
/// Shards a campaign is planned in.
pub const SHARDS: RangeInclusive<u64> = 1..=100_000;
/// Worker threads.
pub const THREADS: RangeInclusive<u64> = 1..=256;
/// Gains in a `--kp` or `--kd` list.
pub const MAX_GAINS: usize = 1000;
/// Illuminance, kilolux (full sun is about 100).
pub const LUX_KLUX: RangeInclusive<f64> = 0.0..=150.0;
/// Chair speed for motion blur, m/s (the chair's own limit is 0.3).
pub const SPEED_MPS: RangeInclusive<f64> = -2.0..=2.0;
/// A world coordinate on the site, metres.
pub const SITE_COORDINATE_M: RangeInclusive<f64> = -20.0..=20.0;
/// A heading, in absolute value, radians (two turns).
pub const HEADING_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Frames `atrs bench` renders, and times it processes each.
pub const BENCH_FRAMES: RangeInclusive<u64> = 1..=1000;
pub const BENCH_REPEATS: RangeInclusive<u64> = 1..=100;
/// A fraction, such as vignetting strength or the share of a ring covered.
pub const FRACTION: RangeInclusive<f64> = 0.0..=1.0;
/// Exposure relative to the camera's nominal one.
pub const EXPOSURE_SCALE: RangeInclusive<f64> = 0.01..=100.0;
/// Defocus blur sigma, pixels.
pub const DEFOCUS_SIGMA_PX: RangeInclusive<f64> = 0.0..=20.0;
/// `render --defocus-disc`: the circle of confusion's radius, pixels (a 21 x 21 kernel at most).
pub const DEFOCUS_DISC_RADIUS_PX: RangeInclusive<f64> = 0.0..=10.0;
/// A response curve's gamma exponent (0.4 lifts the dark tones strongly, 1 is linear).
pub const GAMMA_EXPONENT: RangeInclusive<f64> = 0.2..=3.0;
/// How long an emulator runs, seconds (a week).
pub const EMULATOR_SECONDS: RangeInclusive<f64> = 0.0..=604_800.0;

/// Parses a number and checks it is finite and within `range`.
pub fn number_in(text: &str, range: RangeInclusive<f64>) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|e| format!("`{text}` is not a number ({e})"))?;
    if !value.is_finite() || !range.contains(&value) {
        return Err(format!(
            "`{text}` is outside {} to {}",
            range.start(),
            range.end()
        ));
    }
    Ok(value)
}

/// Parses a whole number within `range`.
pub fn count_in(text: &str, range: RangeInclusive<u64>) -> Result<usize, String> {
    let value: u64 = text
        .trim()
        .parse()
        .map_err(|e| format!("`{text}` is not a whole number ({e})"))?;
    if !range.contains(&value) {
        return Err(format!(
            "`{text}` is outside {} to {}",
            range.start(),
            range.end()
        ));
    }
    usize::try_from(value).map_err(|_| format!("`{text}` is too large for this machine"))
}

/// `--lux` of `render`: kilolux.
pub fn lux_klux(text: &str) -> Result<f64, String> {
    number_in(text, LUX_KLUX)
}

/// `--defocus`: the blur's sigma, pixels.
pub fn defocus_sigma_px(text: &str) -> Result<f64, String> {
    number_in(text, DEFOCUS_SIGMA_PX)
}

/// `--defocus-disc`: the blur disc's radius, pixels.
pub fn defocus_disc_radius_px(text: &str) -> Result<f64, String> {
    number_in(text, DEFOCUS_DISC_RADIUS_PX)
}

/// `--response`: `linear`, `srgb` or `gamma:G`.
pub fn response_curve(text: &str) -> Result<crate::sim::render::ResponseCurve, String> {
    use crate::sim::render::ResponseCurve;
    match text.trim() {
        "linear" => Ok(ResponseCurve::Linear),
        "srgb" => Ok(ResponseCurve::Srgb),
        other => match other.strip_prefix("gamma:") {
            Some(exponent) => Ok(ResponseCurve::Gamma(number_in(exponent, GAMMA_EXPONENT)?)),
            None => Err(format!(
                "`{text}` is not a response curve: use linear, srgb or gamma:G (G from {} to {})",
                GAMMA_EXPONENT.start(),
                GAMMA_EXPONENT.end()
            )),
        },
    }
}

/// `--speed`: m/s.
pub fn speed_mps(text: &str) -> Result<f64, String> {
    number_in(text, SPEED_MPS)
}

/// A world coordinate such as `--shadow-x`: metres.
pub fn site_coordinate_m(text: &str) -> Result<f64, String> {
    number_in(text, SITE_COORDINATE_M)
}

/// `--vignetting`, `--occlude`: a fraction.
pub fn fraction(text: &str) -> Result<f64, String> {
    number_in(text, FRACTION)
}

/// `atrs render --exposure`.
pub fn exposure_scale(text: &str) -> Result<f64, String> {
    number_in(text, EXPOSURE_SCALE)
}

/// `--seconds` of the emulators.
pub fn emulator_seconds(text: &str) -> Result<f64, String> {
    number_in(text, EMULATOR_SECONDS)
}

/// A point on the site, `X,Y` in metres (`--near`, `--ring`).
pub fn site_point(text: &str) -> Result<[f64; 2], String> {
    let point = super::parse_numbers::<2>(text)?;
    within_site(text, &point)?;
    Ok(point)
}

/// The largest camera bump a simulation applies: degrees per axis, metres per axis.
const BUMP_DEG: f64 = 10.0;
const BUMP_SHIFT_M: f64 = 0.2;

/// A camera bump's rotation, `PITCH,YAW` in degrees (`--bump`).
pub fn bump_deg(text: &str) -> Result<[f64; 2], String> {
    numbers_within(text, BUMP_DEG, "deg")
}

/// A camera bump's shift, `X,Y,Z` in metres (`--bump-shift`).
pub fn bump_shift_m(text: &str) -> Result<[f64; 3], String> {
    numbers_within(text, BUMP_SHIFT_M, "m")
}

/// `N` comma-separated numbers, each within `+-limit` (in `unit`).
fn numbers_within<const N: usize>(text: &str, limit: f64, unit: &str) -> Result<[f64; N], String> {
    let numbers = super::parse_numbers::<N>(text)?;
    match numbers.iter().all(|n| n.abs() <= limit) {
        true => Ok(numbers),
        false => Err(format!(
            "`{text}`: each number must be within +-{limit} {unit}"
        )),
    }
}

/// A chair pose on the site, `X,Y,THETA` in metres and radians (`--pose`).
pub fn site_pose(text: &str) -> Result<[f64; 3], String> {
    let pose = super::parse_numbers::<3>(text)?;
    within_site(text, &pose[..2])?;
    if pose[2].abs() > HEADING_RAD {
        return Err(format!(
            "`{text}`: the heading must be within +-{HEADING_RAD} rad"
        ));
    }
    Ok(pose)
}

fn within_site(text: &str, coordinates: &[f64]) -> Result<(), String> {
    match coordinates.iter().all(|c| SITE_COORDINATE_M.contains(c)) {
        true => Ok(()),
        false => Err(format!(
            "`{text}` is off the site: coordinates {} to {} m",
            SITE_COORDINATE_M.start(),
            SITE_COORDINATE_M.end()
        )),
    }
}

/// `--frames` of `bench`.
pub fn bench_frames(text: &str) -> Result<usize, String> {
    count_in(text, BENCH_FRAMES)
}

/// `--repeat` of `bench`.
pub fn bench_repeats(text: &str) -> Result<usize, String> {
    count_in(text, BENCH_REPEATS)
}

/// `--trials` of `simulate`.
pub fn simulate_trials(text: &str) -> Result<usize, String> {
    count_in(text, SIMULATE_TRIALS)
}

/// `--trials` of `montecarlo`.
pub fn montecarlo_trials(text: &str) -> Result<usize, String> {
    count_in(text, MONTECARLO_TRIALS)
}

/// `--threads`.
pub fn threads(text: &str) -> Result<usize, String> {
    count_in(text, THREADS)
}

pub fn shards(text: &str) -> Result<usize, String> {
    count_in(text, SHARDS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_infinity_and_out_of_range_values_are_refused_with_the_range() {
        for bad in ["nan", "NaN", "inf", "-inf", "1e300", "-0.1"] {
            let error = lux_klux(bad).unwrap_err();
            assert!(error.contains(bad), "{error}");
        }
        assert!(lux_klux("200").unwrap_err().contains("0 to 150"));
        assert_eq!(lux_klux("5"), Ok(5.0));
    }

    #[test]
    fn counts_are_bounded_before_anything_is_sized_by_them() {
        assert!(
            simulate_trials("1000000000")
                .unwrap_err()
                .contains("1 to 1000000")
        );
        assert!(montecarlo_trials("18446744073709551615").is_err());
        assert!(threads("10000").unwrap_err().contains("1 to 256"));
        assert!(threads("0").is_err());
        assert!(threads("-3").is_err());
        assert_eq!(threads("2"), Ok(2));
    }

    #[test]
    fn response_curves_are_named_or_a_gamma_in_its_range() {
        use crate::sim::render::ResponseCurve;
        assert_eq!(response_curve("srgb"), Ok(ResponseCurve::Srgb));
        assert_eq!(response_curve("linear"), Ok(ResponseCurve::Linear));
        assert_eq!(response_curve("gamma:0.45"), Ok(ResponseCurve::Gamma(0.45)));
        assert!(response_curve("gamma:9").unwrap_err().contains("0.2 to 3"));
        assert!(response_curve("gamma:nan").is_err());
        assert!(
            response_curve("log")
                .unwrap_err()
                .contains("linear, srgb or gamma:G")
        );
        assert!(defocus_sigma_px("-1").is_err());
        assert!(defocus_disc_radius_px("10.5").is_err());
        assert_eq!(defocus_disc_radius_px("2.5"), Ok(2.5));
    }
}
