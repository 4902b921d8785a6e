//! The calibration screen's reference view for the drift check: what the calibration in use has,
//! and Take reference view, which keeps the engine's newest frame of the site (the lift platform
//! clear) beside camera.json and hands the calibration, with it, to the engine. Save offers it:
//! a new calibration has no reference until one is taken.

use super::super::theme::BIG_BUTTON;
use super::CalibrationScreen;
use crate::calib::Calibration;
use crate::drift::take_reference;
use egui::{Button, RichText, Ui};
use std::sync::Arc;
use std::time::SystemTime;

impl CalibrationScreen {
    /// The reference's state in words and the button that takes a new one from `frame`.
    pub(super) fn reference_controls(
        &mut self,
        ui: &mut Ui,
        frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        ui.label(self.reference_text());
        let refusal = match (&self.dir, frame) {
            (None, _) => Some("No calibration folder to keep a reference in"),
            (_, None) => Some("Waiting for a camera frame"),
            _ => None,
        };
        let take = ui.add_enabled(
            refusal.is_none(),
            Button::new("Take reference view").min_size(BIG_BUTTON),
        );
        if let Some(refusal) = refusal {
            ui.label(RichText::new(refusal).small());
        }
        match (take.clicked(), frame) {
            (true, Some(frame)) => self.take_reference(frame),
            _ => None,
        }
    }

    fn reference_text(&self) -> String {
        let id = self.current.camera.id();
        match self.current.drift_reference.as_deref() {
            None => "Reference view: none for this calibration. Take one with the lift platform \
                     clear: the drift check needs it."
                .into(),
            Some(reference) if reference.calibration_id != id => format!(
                "Reference view: of calibration {:08x}, not of this one. Take a new one.",
                reference.calibration_id
            ),
            Some(reference) => format!(
                "Reference view: taken {} UTC, {} patches of the lift platform",
                reference.taken_at,
                reference.patches.len()
            ),
        }
    }

    /// Keeps `frame` as the reference of the calibration in use; the calibration to use.
    fn take_reference(&mut self, frame: &image::GrayImage) -> Option<Calibration> {
        let dir = self.dir.clone()?;
        let now = SystemTime::now();
        let kept = take_reference(&self.current, frame, now)
            .map_err(|e| e.to_string())
            .and_then(|reference| {
                reference.save(&dir, now).map_err(|e| e.to_string())?;
                Ok(reference)
            });
        match kept {
            Ok(reference) => {
                self.message = Some(format!(
                    "Kept a reference view ({} patches) for calibration {:08x} in {}",
                    reference.patches.len(),
                    reference.calibration_id,
                    dir.display()
                ));
                self.current.drift_reference = Some(Arc::new(reference));
                Some(self.current.clone())
            }
            Err(error) => {
                self.message = Some(format!("No reference view: {error}"));
                None
            }
        }
    }
}
