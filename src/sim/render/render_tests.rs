//! Tests of the renderer: determinism, the fiducials, light, regions, shadows.
use super::*;

fn renderer() -> Renderer {
    Renderer::new(&Calibration::nominal().unwrap())
}

#[test]
fn same_scene_and_seed_render_the_same_frame() {
    let r = renderer();
    let scene = Scene::chair_at(Pose::new(-1.8, 0.1, 0.2), 30.0, 11);
    assert_eq!(r.render(&scene).unwrap(), r.render(&scene).unwrap());
    let other = Scene {
        seed: 12,
        ..scene.clone()
    };
    assert_ne!(r.render(&scene).unwrap(), r.render(&other).unwrap());
}

#[test]
fn a_cached_signal_exposed_with_a_seed_is_the_frame_rendered_with_that_seed() {
    let r = renderer();
    let scene = Scene {
        response: ResponseCurve::Srgb,
        ..Scene::chair_at(Pose::new(-1.7, -0.2, 0.1), 12.0, 31)
    };
    let signal = r.signal(&scene);
    assert_eq!(
        signal.exposed(31, ResponseCurve::Srgb),
        r.render(&scene).unwrap()
    );
    assert_ne!(
        signal.exposed(32, ResponseCurve::Srgb),
        r.render(&scene).unwrap()
    );
}

#[test]
fn fiducial_centres_render_dark_inside_a_gray_ring() {
    let r = renderer();
    let pose = Pose::new(-1.0, 0.0, 0.0);
    let frame = r.render(&Scene::chair_at(pose, 30.0, 1)).unwrap();
    let [x, y] = pose.world_from_chair([0.1, 0.3]);
    let sample = |dx: f64| {
        let [u, v] = r.camera().project(Vector3::new(x, y + dx, 0.75)).unwrap();
        f64::from(frame.get_pixel(u.round() as u32, v.round() as u32)[0])
    };
    assert!(sample(0.0) < 20.0, "centre {}", sample(0.0));
    assert!(sample(0.016) > 60.0, "gray ring {}", sample(0.016));
}

#[test]
fn brighter_light_gives_brighter_frames_and_saturates_whites() {
    let r = renderer();
    let mean = |lux: f64| {
        let frame = r.render(&Scene::empty(lux, 3)).unwrap();
        frame.as_raw().iter().map(|v| f64::from(*v)).sum::<f64>() / frame.as_raw().len() as f64
    };
    assert!(mean(90.0) > 2.0 * mean(20.0));
    let bright = r.render(&Scene::empty(95.0, 3)).unwrap();
    assert!(bright.as_raw().contains(&255));
}

#[test]
fn rendering_within_a_region_reproduces_that_region_of_the_full_frame_up_to_noise() {
    let r = renderer();
    let scene = Scene::chair_at(Pose::new(-1.7, 0.05, 0.1), 40.0, 8);
    let rect = r.footprint_of([-1.75, 0.25], [-1.45, 0.55], 0.75).unwrap();
    let full = r.render(&scene).unwrap();
    let partial = r.render_within(&scene, &[rect]).unwrap();
    let mut worst = 0i32;
    for v in rect.v0..rect.v1 {
        for u in rect.u0..rect.u1 {
            let (a, b) = (
                full.get_pixel(u as u32, v as u32)[0],
                partial.get_pixel(u as u32, v as u32)[0],
            );
            worst = worst.max((i32::from(a) - i32::from(b)).abs());
        }
    }
    // Different noise draws only: well within a few sigma of the sensor noise.
    assert!(worst <= 25, "worst difference {worst}");
    assert_eq!(
        partial.get_pixel(5, 5)[0],
        0,
        "outside the region stays black"
    );
}

#[test]
fn shadow_edge_darkens_the_shaded_side_only() {
    let r = renderer();
    let edge = ShadowEdge {
        normal_rad: 0.0,
        offset_m: -1.0,
        shade_fraction: 0.2,
        penumbra_m: 0.02,
    };
    let frame = Scene {
        shadow: Some(edge),
        ..Scene::empty(40.0, 5)
    };
    let lit = r.render(&Scene::empty(40.0, 5)).unwrap();
    let shaded = r.render(&frame).unwrap();
    let pixel_at = |x: f64| r.camera().project(Vector3::new(x, 0.7, 0.0)).unwrap();
    let [u, v] = pixel_at(-0.6);
    assert!(shaded.get_pixel(u as u32, v as u32)[0] < lit.get_pixel(u as u32, v as u32)[0] / 2);
    let [u, v] = pixel_at(-2.0);
    let diff = i32::from(shaded.get_pixel(u as u32, v as u32)[0])
        - i32::from(lit.get_pixel(u as u32, v as u32)[0]);
    assert!(diff.abs() < 12);
}

#[test]
fn a_window_footprint_holds_every_pixel_the_bilinear_warp_reads_inside_the_window() {
    let r = renderer();
    let (min, max, plane_z_m) = ([-2.1, -0.45], [-1.8, -0.15], 0.75);
    let rect = r.footprint_of(min, max, plane_z_m).unwrap();
    let steps = 60;
    for i in 0..=steps {
        for j in 0..=steps {
            let x = min[0] + (max[0] - min[0]) * f64::from(i) / f64::from(steps);
            let y = min[1] + (max[1] - min[1]) * f64::from(j) / f64::from(steps);
            let [u, v] = r.camera().project(Vector3::new(x, y, plane_z_m)).unwrap();
            let (u0, v0) = (u.floor() as usize, v.floor() as usize);
            assert!(
                u0 >= rect.u0 && u0 + 1 < rect.u1 && v0 >= rect.v0 && v0 + 1 < rect.v1,
                "({x}, {y}) reads pixels ({u0}, {v0})-({}, {}) outside {rect:?}",
                u0 + 1,
                v0 + 1
            );
        }
    }
    let area = (rect.u1 - rect.u0) * (rect.v1 - rect.v0);
    let corners = [
        [min[0], min[1]],
        [max[0], max[1]],
        [min[0], max[1]],
        [max[0], min[1]],
    ]
    .map(|[x, y]| r.camera().project(Vector3::new(x, y, plane_z_m)).unwrap());
    let span = |axis: usize| {
        let values = corners.map(|c| c[axis]);
        values.iter().cloned().fold(f64::MIN, f64::max)
            - values.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(
        (area as f64) < (span(0) + 8.0) * (span(1) + 8.0),
        "a tight footprint, not a padded one: {rect:?}"
    );
}
