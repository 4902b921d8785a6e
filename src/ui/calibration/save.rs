//! The calibration screen's Save and Revert: camera.json written after the checks (the site's
//! geometry; no worse fit than the calibration in use unless confirmed), the old file backed
//! up, and the calibration handed back for the engine.

use super::super::theme::BIG_BUTTON;
use super::{CalibrationScreen, Step};
use crate::calib::{Calibration, CameraCalib, camera_json, check_geometry, replace_with_backup};
use crate::calibrate::Intrinsics;
use egui::{Button, RichText, Ui};
use std::time::SystemTime;

impl CalibrationScreen {
    /// Save (with its warning for a worse calibration) and Revert.
    pub(super) fn save_controls(
        &mut self,
        ui: &mut Ui,
        newest_frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        let mut to_use = None;
        ui.label(format!(
            "In use: calibration {:08x}",
            self.current.camera.id()
        ));
        let solved = match self.step {
            Step::Intrinsics => self.session.solution().is_some(),
            Step::Pose => self.pose.solution().is_some(),
        };
        let refusal = match (&self.dir, solved, self.step) {
            (None, _, _) => Some("No calibration folder to save into"),
            (_, false, Step::Intrinsics) => Some("Calibrate first"),
            (_, false, Step::Pose) => Some("Solve first"),
            _ => None,
        };
        ui.horizontal_top(|ui| {
            let label = if self.confirm_worse {
                "Save anyway"
            } else {
                "Save"
            };
            let save = ui.add_enabled(refusal.is_none(), Button::new(label).min_size(BIG_BUTTON));
            if save.clicked() {
                to_use = match self.step {
                    Step::Intrinsics => self.save_intrinsics(),
                    Step::Pose => self.save_pose(),
                };
            }
            let revert = ui.add_enabled(
                self.backup.is_some(),
                Button::new("Revert").min_size(BIG_BUTTON),
            );
            if revert.clicked() {
                to_use = self.revert();
            }
        });
        if let Some(refusal) = refusal {
            ui.label(RichText::new(refusal).small());
        }
        // What Calibrate, Save, Revert or the reference last did, in both steps.
        if let Some(message) = &self.message {
            ui.label(message);
        }
        ui.separator();
        let with_reference = self.reference_controls(ui, newest_frame);
        to_use.or(with_reference)
    }

    /// The new intrinsics with the extrinsics kept, judged on the captured views.
    fn save_intrinsics(&mut self) -> Option<Calibration> {
        let solution = self.session.solution()?;
        let camera = &self.current.camera;
        let new_camera = solution.lens.with_pose(
            camera.camera_from_world_rotation,
            camera.camera_from_world_translation,
        );
        let old_rms = self.session.rms_with(&Intrinsics::of_camera(camera));
        let new_rms = self.session.rms_with(&solution.lens);
        self.write_checked(new_camera, old_rms.zip(new_rms))
    }

    /// The new pose with the intrinsics kept, judged on the marked landmarks.
    fn save_pose(&mut self) -> Option<Calibration> {
        let solution = self.pose.solution()?;
        let lens = Intrinsics::of_camera(&self.current.camera);
        let new_camera = lens.with_pose(solution.rotation, solution.translation);
        let old_rms = self.pose.rms_with(&self.current.camera);
        self.write_checked(new_camera, old_rms.map(|old| (old, solution.rms_px)))
    }

    /// Writes `new_camera` after the checks (the site's geometry; `fits`, the old and the new
    /// RMS on the same data, must not get worse unless confirmed); the calibration to use.
    fn write_checked(
        &mut self,
        new_camera: CameraCalib,
        fits: Option<(f64, f64)>,
    ) -> Option<Calibration> {
        let dir = self.dir.clone()?;
        let path = dir.join("camera.json");
        let new = match check_geometry(new_camera, self.current.site.clone(), &path) {
            // The composite lives in the virtual views, which a new camera model keeps; the
            // reference view was of the old camera and goes (Take reference view).
            Ok(new) => Calibration {
                template: self.current.template.clone(),
                ..new
            },
            Err(error) => {
                self.message = Some(format!("Not saved: {error}"));
                return None;
            }
        };
        if let (Some((old, new)), false) = (fits, self.confirm_worse)
            && new > old
        {
            self.message = Some(format!(
                "The new calibration fits these views worse than the one in use \
                 ({new:.3} px against {old:.3} px). Press Save anyway to keep it."
            ));
            self.confirm_worse = true;
            return None;
        }
        self.confirm_worse = false;
        match replace_with_backup(&path, camera_json(&new.camera), SystemTime::now()) {
            Ok(backup) => {
                self.backup = backup;
                self.message = Some(format!(
                    "Saved calibration {:08x} to {}. Now take a reference view (the lift \
                     platform clear): the drift check needs one for this calibration.",
                    new.camera.id(),
                    path.display()
                ));
                self.current = new.clone();
                Some(new)
            }
            Err(error) => {
                self.message = Some(format!("Not saved: {error}"));
                None
            }
        }
    }

    /// Puts the last backup back as camera.json; the calibration to use.
    fn revert(&mut self) -> Option<Calibration> {
        let (dir, backup) = (self.dir.clone()?, self.backup.take()?);
        let restored = std::fs::copy(&backup, dir.join("camera.json"))
            .map_err(|e| e.to_string())
            .and_then(|_| Calibration::load(&dir).map_err(|e| e.to_string()));
        match restored {
            Ok(calib) => {
                self.message = Some(format!(
                    "Restored calibration {:08x} from {}",
                    calib.camera.id(),
                    backup.display()
                ));
                self.current = calib.clone();
                Some(calib)
            }
            Err(error) => {
                self.message = Some(format!("Not restored: {error}"));
                None
            }
        }
    }
}
