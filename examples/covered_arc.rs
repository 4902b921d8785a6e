//! Measures why a half-covered fiducial is not located in a *still*: with nothing but the
//! whole partner to go on, the covered print may lie anywhere on the arc the chair's heading
//! allows, and along that arc the masked templates ([`MatchViews::match_covered`]) score cover
//! corners and plain texture about as high as the true print.
//!
//! For each scene (5 poses x 3 illuminances x cover fractions 0.3/0.4/0.5 x 4 sides x linear
//! and sRGB responses) the covered match is tried at guesses along the arc (+-0.87 rad about
//! the true bearing, radially +-2 cm) and two numbers are printed: the best score of a match
//! within 1 cm of the true print and the best of one more than 3 cm from it. Their gap is the
//! margin a still-frame rule would have to trust; the tracker does not need it (it knows the
//! heading, so it looks at one place on the arc).
//!
//! `cargo run --release --example covered_arc`
// A measurement tool: it prints its table and stops on a broken set-up.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::print_stdout,
    clippy::print_stderr
)]

use atrs::calib::Calibration;
use atrs::geometry::Pose;
use atrs::sim::render::{CoverSide, Occluder, Renderer, ResponseCurve, Scene};
use atrs::vision::search::{CoarseScan, MatchViews, SearchScratch, ViewConfig, WorldRect};

/// Arc steps either side of the true bearing, each 8 mm along the arc.
const ARC_STEPS: i32 = 65;
const ARC_STEP_M: f64 = 0.008;
/// Radial offsets tried at each step.
const RADIAL_OFFSETS_M: [f64; 5] = [-0.02, -0.01, 0.0, 0.01, 0.02];
/// A match this close to the true print is the true one; this far, a false one.
const TRUE_WITHIN_M: f64 = 0.01;
const FALSE_BEYOND_M: f64 = 0.03;

/// Best covered scores along the arc: (true zncc, its visible share), (false zncc, its
/// visible share, its distance from the true print in metres).
type ArcScores = ((f64, f64), (f64, f64, f64));

fn main() {
    let calib = Calibration::nominal().unwrap();
    let renderer = Renderer::new(&calib);
    let views = MatchViews::new(&calib, ViewConfig::default());
    let poses = [
        Pose::new(-1.8, 0.0, 0.0),
        Pose::new(-1.5, 0.3, 0.3),
        Pose::new(-1.2, 0.1, 0.1),
        Pose::new(-2.1, -0.3, -0.3),
        Pose::new(-0.8, 0.0, 0.0),
    ];
    let sides = [
        CoverSide::Front,
        CoverSide::Back,
        CoverSide::Left,
        CoverSide::Right,
    ];
    for pose in poses {
        for lux in [5.0, 20.0, 95.0] {
            for fraction in [0.3, 0.4, 0.5] {
                for side in sides {
                    for response in [ResponseCurve::Linear, ResponseCurve::Srgb] {
                        let scene = Scene {
                            occluder: Some(Occluder::flat(0, fraction, side)),
                            response,
                            ..Scene::chair_at(pose, lux, 7)
                        };
                        let ((true_zncc, true_visible), (false_zncc, false_visible, off_m)) =
                            arc_scores(&calib, &renderer, &views, &scene, pose);
                        println!(
                            "{:.1},{:.1},{:.1} lux {lux} f {fraction} {side:?} {response:?}: \
                             true {true_zncc:.3} (vis {true_visible:.2}) false {false_zncc:.3} \
                             (vis {false_visible:.2}, {:.0} mm) gap {:.3}",
                            pose.x_m,
                            pose.y_m,
                            pose.theta_rad,
                            off_m * 1000.0,
                            true_zncc - false_zncc
                        );
                    }
                }
            }
        }
    }
}

/// The best true and false covered matches along the arc about the whole (right) fiducial.
fn arc_scores(
    calib: &Calibration,
    renderer: &Renderer,
    views: &MatchViews,
    scene: &Scene,
    pose: Pose,
) -> ArcScores {
    let frame = renderer.render(scene).unwrap();
    let [left_chair_m, right_chair_m] = calib.site.fiducials_chair_m;
    let whole_m = pose.world_from_chair(right_chair_m);
    let covered_m = pose.world_from_chair(left_chair_m);
    let mut scratch = SearchScratch::default();
    let mut scan = CoarseScan::default();
    views.coarse_scan(
        &frame,
        WorldRect::around(covered_m, 0.4),
        &mut scratch,
        &mut scan,
    );
    let typical_contrast_dn = scan.typical_contrast_dn;
    let spacing_m = distance_m(whole_m, covered_m);
    let bearing_rad = (covered_m[1] - whole_m[1]).atan2(covered_m[0] - whole_m[0]);
    let (mut best_true, mut best_false) = ((-1.0, 0.0), (-1.0, 0.0, 0.0));
    for step in -ARC_STEPS..=ARC_STEPS {
        let angle_rad = bearing_rad + f64::from(step) * ARC_STEP_M / spacing_m;
        for radial_m in RADIAL_OFFSETS_M {
            let reach_m = spacing_m + radial_m;
            let guess_m = [
                whole_m[0] + reach_m * angle_rad.cos(),
                whole_m[1] + reach_m * angle_rad.sin(),
            ];
            let Some(matched) =
                views.match_covered(&frame, guess_m, typical_contrast_dn, &mut scratch)
            else {
                continue;
            };
            let off_m = distance_m(matched.world_xy_m, covered_m);
            if off_m < TRUE_WITHIN_M && matched.zncc > best_true.0 {
                best_true = (matched.zncc, matched.visible_fraction);
            }
            if off_m > FALSE_BEYOND_M && matched.zncc > best_false.0 {
                best_false = (matched.zncc, matched.visible_fraction, off_m);
            }
        }
    }
    (best_true, best_false)
}

fn distance_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
