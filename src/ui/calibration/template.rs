//! The calibration screen's composite template (the paper's way): Add this frame locates the
//! chair in the engine's newest frame and keeps crops of its fiducials; after frames from
//! across the day's light, Build template averages the sharpest, keeps it beside camera.json
//! and hands the calibration, with it, to the engine. `atrs template build` does the same from
//! files.

use super::super::theme::BIG_BUTTON;
use super::CalibrationScreen;
use crate::calib::Calibration;
use crate::vision::Vision;
use crate::vision::composite::CompositeBuilder;
use egui::{Button, RichText, Ui};
use std::sync::Arc;
use std::time::SystemTime;

/// Crops (two a frame) a composite needs before it can be built.
const MIN_CROPS: usize = 6;

/// The crops collected this session and the design vision that locates them.
#[derive(Default)]
pub(super) struct TemplateCollection {
    builder: CompositeBuilder,
    /// The vision of the calibration in use (by id), matching the printed design.
    vision: Option<(u32, Vision)>,
}

impl CalibrationScreen {
    pub(super) fn template_controls(
        &mut self,
        ui: &mut Ui,
        frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        ui.heading("Composite template");
        ui.label(match self.current.template.as_deref() {
            Some(t) => format!(
                "In use: composite {:08x} ({} crops, built {} UTC)",
                t.id(),
                t.crops,
                t.built_at
            ),
            None => "In use: the printed design".to_owned(),
        });
        let collection = &self.template;
        ui.label(format!(
            "Collected: {} crops ({} frames without a chair). Add frames as the light changes \
             through the day.",
            collection.builder.crops(),
            collection.builder.frames_missed
        ));
        let mut to_use = None;
        ui.horizontal_top(|ui| {
            let add = ui.add_enabled(
                frame.is_some(),
                Button::new("Add this frame").min_size(BIG_BUTTON),
            );
            if let (true, Some(frame)) = (add.clicked(), frame) {
                self.add_template_frame(frame);
            }
            let enough = self.template.builder.crops() >= MIN_CROPS;
            let build = ui.add_enabled(enough, Button::new("Build template").min_size(BIG_BUTTON));
            if build.clicked() {
                to_use = self.build_template();
            }
        });
        if self.template.builder.crops() < MIN_CROPS {
            ui.label(RichText::new(format!("Collect at least {MIN_CROPS} crops first")).small());
        }
        to_use
    }

    fn add_template_frame(&mut self, frame: &image::GrayImage) {
        let id = self.current.camera.id();
        if self
            .template
            .vision
            .as_ref()
            .is_none_or(|(made_for, _)| *made_for != id)
        {
            let design = Calibration {
                template: None,
                ..self.current.clone()
            };
            self.template.vision = Some((id, Vision::new(&design)));
        }
        let Some((_, vision)) = self.template.vision.as_mut() else {
            return;
        };
        self.message = Some(match self.template.builder.add_frame(vision, frame) {
            Ok(true) => format!(
                "Added the fiducials of this frame ({} crops)",
                self.template.builder.crops()
            ),
            Ok(false) => "No chair found in this frame: nothing added".to_owned(),
            Err(error) => format!("Frame not used: {error}"),
        });
    }

    fn build_template(&mut self) -> Option<Calibration> {
        let dir = self.dir.clone()?;
        let (_, vision) = self.template.vision.as_ref()?;
        let views = vision.views();
        let now = SystemTime::now();
        let built = self
            .template
            .builder
            .build(
                views.fine_grid().metres_per_px,
                views.coarse_grid().metres_per_px,
                now,
            )
            .map_err(|e| e.to_string())
            .and_then(|t| t.save(&dir, now).map(|()| t).map_err(|e| e.to_string()));
        match built {
            Ok(template) => {
                self.message = Some(format!(
                    "Built template {:08x} from the sharpest {} crops; the vision now matches it",
                    template.id(),
                    template.crops
                ));
                self.current.template = Some(Arc::new(template));
                Some(self.current.clone())
            }
            Err(error) => {
                self.message = Some(format!("No template: {error}"));
                None
            }
        }
    }
}
