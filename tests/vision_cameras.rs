//! What real cameras do to the fiducials: response curves that lift the dark tones (gamma 0.4 to
//! 1, sRGB), defocus up to 1.5 px, MJPEG at q60 with vignetting, video-range luma (black at 16),
//! pixels stuck white.
//! At 5, 20 and 95 kLux the chair is found on at least 99 % of the frames and never at a wrong
//! pose; an empty site is never a chair, and in deep dusk the engine never acts on a wrong pose however many frames it searches.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::camera::exposure::ExposureConfig;
use atrs::sim::render::{ResponseCurve, Scene};
use atrs::sim::sequences::{docking_sequence, random_handoff_poses};
use atrs::study::shard::Shard;
use atrs::study::simulate::{SimulationKit, SimulationStudy, SiteLinks, run_simulation};
use atrs::vision::{SearchPrior, TrackConfig, Tracker};
use common::{assert_not_wrong, nominal};
use image::GrayImage;

const DAYLIGHT_KLUX: [f64; 3] = [5.0, 20.0, 95.0];
/// Handoff poses per light level and condition.
const POSES: usize = 12;

/// Renders `variant` of a plain scene over handoff poses at each daylight level; panics on a
/// wrong pose and returns the share found.
fn found_share(name: &str, variant: impl Fn(Scene) -> Scene) -> f64 {
    found_share_decoded(name, variant, |frame| frame)
}

/// [`found_share`] of the frames as `decode` hands them over (what a camera's driver does to
/// the pixels after the sensor).
fn found_share_decoded(
    name: &str,
    variant: impl Fn(Scene) -> Scene,
    decode: impl Fn(GrayImage) -> GrayImage,
) -> f64 {
    let (calib, renderer, mut vision) = nominal();
    let mut found = 0;
    let mut total = 0;
    for lux in DAYLIGHT_KLUX {
        for (index, (pose, _)) in random_handoff_poses(&calib.site, POSES, 31)
            .into_iter()
            .enumerate()
        {
            let scene = variant(Scene::chair_at(pose, lux, 900 + index as u64));
            let frame = decode(renderer.render(&scene).unwrap());
            let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
            let what = format!("{name}, {pose:?}, {lux} kLux");
            found += usize::from(assert_not_wrong(&outcome, pose, &what));
            total += 1;
        }
    }
    found as f64 / total as f64
}

fn assert_found_everywhere(name: &str, variant: impl Fn(Scene) -> Scene) {
    let share = found_share(name, variant);
    assert!(
        share >= 0.99,
        "{name}: found on {:.1} % of frames",
        100.0 * share
    );
}

#[test]
fn gamma_curves_from_0_4_to_1_do_not_hide_the_fiducials() {
    for exponent in [0.4, 0.6, 0.8, 1.0] {
        assert_found_everywhere(&format!("gamma {exponent}"), |scene| Scene {
            response: ResponseCurve::Gamma(exponent),
            ..scene
        });
    }
}

#[test]
fn an_srgb_camera_sees_the_fiducials() {
    assert_found_everywhere("sRGB", |scene| Scene {
        response: ResponseCurve::Srgb,
        ..scene
    });
}

#[test]
fn defocus_up_to_1_5_px_still_localises() {
    for sigma in [0.5, 1.0, 1.5] {
        assert_found_everywhere(&format!("defocus {sigma} px"), |scene| Scene {
            defocus_sigma_px: sigma,
            ..scene
        });
    }
}

/// A real lens's defocus is the image of its round aperture, a disc, not a Gaussian: a disc of
/// radius R spreads a point as far as a Gaussian of sigma R / 2 but keeps no sharp core. Discs up
/// to 2.5 px (sigma 1.25) are found as the Gaussians are; a 3 px one on 83 % of the frames
/// (the coarse scan's sharp template then scores the print 0.66-0.83, barely over the blurred
/// ground), never at a wrong pose.
#[test]
fn a_lens_whose_blur_is_a_disc_up_to_3_px_still_localises_and_a_wider_one_is_never_wrong() {
    let disc = |radius: f64| {
        move |scene| Scene {
            defocus_disc_radius_px: radius,
            ..scene
        }
    };
    let (calib, renderer, _) = nominal();
    let sharp = Scene::chair_at(calib.site.handoff_pose, 20.0, 1);
    assert_ne!(
        renderer.render(&disc(2.0)(sharp.clone())).unwrap(),
        renderer.render(&sharp).unwrap(),
        "the renderer ignores the disc"
    );
    // A 3 px disc spreads a point by 1.5 px (its sigma per axis), the softest lens.
    for radius in [1.0, 1.5, 2.0, 2.5, 3.0] {
        assert_found_everywhere(&format!("disc {radius} px"), disc(radius));
    }
    // Wrong poses panic inside; the share is for the record.
    let share = found_share("disc 4 px", disc(4.0));
    eprintln!("disc of 4 px: found on {:.1} % of frames", 100.0 * share);
}

#[test]
fn the_strongest_curve_with_the_softest_lens_still_localises() {
    // The pair that lowers the print's modulation most, the floor's reason to be where it is.
    assert_found_everywhere("gamma 0.4 + 1.5 px", |scene| Scene {
        response: ResponseCurve::Gamma(0.4),
        defocus_sigma_px: 1.5,
        ..scene
    });
}

/// Video-range luma (ITU-R BT.601): black at 16 and white at 235, what a UVC camera's stream
/// looks like when its range is not expanded on decoding.
fn video_range(frame: GrayImage) -> GrayImage {
    let mut frame = frame;
    for pixel in frame.pixels_mut() {
        pixel.0[0] = (16.0 + f64::from(pixel.0[0]) * 219.0 / 255.0).round() as u8;
    }
    frame
}

#[test]
fn a_camera_sending_video_range_luma_still_localises() {
    // The black level at 16 lowers each block's sigma over mean (the print-modulation test)
    // most in the darkest frames, here 5 kLux through a linear camera: a black level of 30
    // with white at 234 finds 67 % of these.
    for response in [ResponseCurve::Linear, ResponseCurve::Srgb] {
        let name = format!("video range, {response:?}");
        let variant = |scene| Scene { response, ..scene };
        let share = found_share_decoded(&name, variant, video_range);
        assert!(share >= 0.99, "{name}: found on {:.1} %", 100.0 * share);
    }
}

#[test]
fn mjpeg_q60_with_vignetting_still_localises() {
    assert_found_everywhere("JPEG q60 + vignetting", |scene| Scene {
        jpeg_quality: Some(60),
        vignetting: 0.6,
        ..scene
    });
}

#[test]
fn an_srgb_soft_mjpeg_camera_is_never_wrong() {
    // All at once is beyond what must be found, never beyond what must not be wrong.
    found_share("sRGB + 1.5 px + q60", |scene| Scene {
        response: ResponseCurve::Srgb,
        defocus_sigma_px: 1.5,
        jpeg_quality: Some(60),
        vignetting: 0.5,
        ..scene
    });
}

/// Tracks a straight approach of `frames` frames at `lux_klux` through the camera `variant`
/// makes; panics on a wrong pose or a lost frame, and returns whether each was confirmed.
fn tracked_approach(
    (frames, lux_klux, seed): (usize, f64, u64),
    variant: impl Fn(Scene) -> Scene,
) -> Vec<bool> {
    let (calib, renderer, vision) = nominal();
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let sequence = docking_sequence(&calib.site, frames, lux_klux, seed);
    let mut confirmed = Vec::new();
    for (index, scene) in sequence.into_iter().enumerate() {
        let truth = scene.chair.unwrap();
        let report = tracker
            .step(&renderer.render(&variant(scene)).unwrap())
            .unwrap();
        let found = assert_not_wrong(&report.outcome, truth, &format!("frame {index}"));
        assert!(found, "frame {index} lost: {:?}", report.outcome);
        confirmed.push(report.confirmed);
    }
    confirmed
}

#[test]
fn a_soft_gamma_mjpeg_camera_tracks_a_whole_approach_confirmed_from_the_third_frame() {
    let confirmed = tracked_approach((60, 20.0, 5), |scene| Scene {
        response: ResponseCurve::Gamma(0.5),
        defocus_sigma_px: 1.2,
        jpeg_quality: Some(70),
        vignetting: 0.4,
        ..scene
    });
    for (index, confirmed) in confirmed.into_iter().enumerate() {
        assert_eq!(confirmed, index >= 2, "frame {index}");
    }
}

#[test]
fn a_sensor_with_one_percent_of_its_pixels_stuck_white_still_localises() {
    // Without the repair before the warp 41.7 % are found (checked by turning it off).
    assert_found_everywhere("1 % stuck white", |scene| Scene {
        stuck_pixels: 0.01,
        ..scene
    });
}

#[test]
fn a_tracked_approach_at_5_klux_through_stuck_pixels_is_found_on_every_frame() {
    // Without the repair the first frame is lost.
    tracked_approach((45, 5.0, 6), |scene| Scene {
        stuck_pixels: 0.01,
        ..scene
    });
}

#[test]
fn an_empty_site_through_any_camera_is_never_a_chair() {
    let (_, renderer, mut vision) = nominal();
    for response in [
        ResponseCurve::Linear,
        ResponseCurve::Gamma(0.4),
        ResponseCurve::Srgb,
    ] {
        for (seed, lux) in [(1, 0.2), (2, 1.0), (3, 5.0), (4, 20.0), (5, 95.0)] {
            for (defocus_sigma_px, stuck_pixels) in [(0.0, 0.0), (1.5, 0.0), (0.0, 0.01)] {
                let scene = Scene {
                    response,
                    defocus_sigma_px,
                    stuck_pixels,
                    ..Scene::empty(lux, seed)
                };
                let outcome = vision
                    .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
                    .unwrap();
                assert!(
                    outcome.is_err(),
                    "{response:?}, {defocus_sigma_px} px, {stuck_pixels} stuck, {lux} kLux: {outcome:?}"
                );
            }
        }
    }
}

#[test]
fn four_dockings_searching_at_0_2_klux_never_act_on_a_wrong_pose() {
    // The case of the issue: `atrs simulate --trials 4 --seed 5 --lux 0.2`, with the camera's
    // fixed exposure (the issue's; with the exposure loop these dockings dock); and the loop
    // at 0.1 kLux, where it searches as long with 16x gain amplifying the noise.
    for (lux, exposure) in [(0.2, None), (0.1, Some(ExposureConfig::default()))] {
        let mut kit = SimulationKit::new(&Calibration::nominal().unwrap());
        kit.engine.exposure = exposure;
        let study = SimulationStudy::new(&kit.calib, 4, 5, &[lux], SiteLinks::Simulated);
        let tally = run_simulation(&kit, &study, Shard::WHOLE, &|| {});
        let summary = serde_json::to_value(study.summary(&tally, 0.0)).unwrap();
        assert_eq!(summary["false_poses"], 0, "{summary}");
        assert!(summary["locate_steps"].as_u64().unwrap() > 100, "{summary}");
    }
}

/// A calibration is never exact: the frames come from the true camera, the vision works with
/// the technician's estimate of it (focal length 0.3 % long, principal point a pixel off each
/// way, the first distortion term 3 % strong: a good calibration's residuals). The chair is
/// still found on every frame, and the pose moves only as far as that error moves the
/// geometry (about 1 cm a pixel at the handoff; 19.8 mm at worst here, inside the dock's 4 cm).
#[test]
fn a_calibration_a_little_off_still_finds_the_chair_where_its_geometry_puts_it() {
    let (calib, renderer, _) = nominal();
    let mut estimate = calib.clone();
    estimate.camera.fx *= 1.003;
    estimate.camera.fy *= 1.003;
    estimate.camera.cx += 1.0;
    estimate.camera.cy -= 1.0;
    estimate.camera.dist[0] *= 1.03;
    let mut vision = atrs::vision::Vision::new(&estimate);
    let (mut found, mut worst_m, mut worst_rad) = (0, 0.0f64, 0.0f64);
    for lux in DAYLIGHT_KLUX {
        for (index, (pose, _)) in random_handoff_poses(&calib.site, POSES, 37)
            .into_iter()
            .enumerate()
        {
            let frame = renderer
                .render(&Scene::chair_at(pose, lux, 700 + index as u64))
                .unwrap();
            let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
            if let Some((metres, radians)) = common::pose_error(&outcome, pose) {
                found += 1;
                worst_m = worst_m.max(metres);
                worst_rad = worst_rad.max(radians);
            }
        }
    }
    eprintln!(
        "found {found} of {}, worst {:.1} mm / {:.2} deg",
        POSES * DAYLIGHT_KLUX.len(),
        1e3 * worst_m,
        worst_rad.to_degrees()
    );
    assert_eq!(found, POSES * DAYLIGHT_KLUX.len());
    assert!(worst_m < 0.025 && worst_rad < 0.5f64.to_radians());
}
