//! Figures as PNG (plotters, with an embedded font so that no system fonts are needed): the
//! shared frame every figure is drawn in, for the Monte Carlo study and the template's Fig. 5.

pub mod diagnosis;
pub mod template_margin;

use plotters::prelude::*;
use std::path::Path;

/// Figure size, pixels.
pub const FIGURE_PX: (u32, u32) = (900, 600);
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// Colours that colour-blind readers tell apart (Okabe-Ito); series differ by marker too.
pub const BLUE: RGBColor = RGBColor(0, 114, 178);
pub const ORANGE: RGBColor = RGBColor(213, 94, 0);

/// Errors while drawing or saving a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be registered.
    #[error("the embedded font is invalid")]
    Font,
    /// Plotters failed to draw.
    #[error("drawing {figure}: {message}")]
    Draw {
        figure: &'static str,
        message: String,
    },
    /// The PNG could not be written.
    #[error("writing {}: {cause}", path.display())]
    Save {
        path: std::path::PathBuf,
        cause: image::ImageError,
    },
    /// The output folder could not be created.
    #[error("creating {}: {cause}", path.display())]
    Folder {
        path: std::path::PathBuf,
        cause: std::io::Error,
    },
}

/// Registers the embedded font and makes the output folder.
pub fn prepare(dir: &Path) -> Result<(), PlotError> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| PlotError::Font)?;
    std::fs::create_dir_all(dir).map_err(|cause| PlotError::Folder {
        path: dir.to_path_buf(),
        cause,
    })
}

pub type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
pub type DrawResult = Result<(), Box<dyn std::error::Error + 'static>>;

/// Draws one figure with `draw` and writes it as `dir/name`.
pub fn figure(
    dir: &Path,
    name: &'static str,
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<(), PlotError> {
    let mut pixels = vec![0u8; (FIGURE_PX.0 * FIGURE_PX.1 * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, FIGURE_PX).into_drawing_area();
        let drawn = area
            .fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| draw(&area).map_err(|e| e.to_string()))
            .and_then(|_| area.present().map_err(|e| e.to_string()));
        drawn.map_err(|message| PlotError::Draw {
            figure: name,
            message,
        })?;
    }
    let path = dir.join(name);
    let image =
        image::RgbImage::from_raw(FIGURE_PX.0, FIGURE_PX.1, pixels).ok_or(PlotError::Draw {
            figure: name,
            message: "buffer size".into(),
        })?;
    image
        .save(&path)
        .map_err(|cause| PlotError::Save { path, cause })
}
