//! The fiducial template (PAPER_NOTES, "Fiducial matching"): rendered from the printed ring
//! design of `site.json` at a virtual camera's scale with area sampling, or built as the
//! composite of aligned real crops (the paper's way, used by the technician's screen).

use crate::calib::Ring;

/// Sub-samples per template pixel side for area sampling (8 x 8 = 64 per pixel).
const AREA_SAMPLES_PER_SIDE: usize = 8;
/// The template extends this factor beyond the outermost ring, so that its edge is included.
const TEMPLATE_MARGIN_FACTOR: f64 = 1.1;
/// Taps per axis sampling the footprint kernel.
const KERNEL_TAPS_PER_AXIS: usize = 6;
/// Taps per axis sampling a defocused kernel (over +-3 sigma).
const DEFOCUS_TAPS_PER_AXIS: usize = 9;
/// Variance of the quadratic B-spline (box convolved with tent: 1/12 + 1/6), square pixels.
const B_SPLINE_VARIANCE_PX2: f64 = 0.25;
/// Gray of the armrest surface around the printed fiducial (a matte black pad).
pub const SURROUND_GRAY: f64 = 0.0;
/// Gray levels of the 8-bit images the template is matched against.
const FULL_SCALE_DN: f64 = 255.0;
/// Below this standard deviation (gray levels) a crop carries no pattern to learn from.
const MIN_CROP_SIGMA_DN: f64 = 1e-3;

/// Errors from building a template.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TemplateError {
    /// A composite needs at least one crop.
    #[error("no crops given for the composite template")]
    NoCrops,
    /// Crops must be square with an odd side so that the fiducial centre is a pixel centre.
    #[error("crop {index} has {len} values, expected {expected} ({side}x{side})")]
    CropSize {
        index: usize,
        len: usize,
        expected: usize,
        side: usize,
    },
    /// A flat crop cannot be normalised.
    #[error("crop {index} is flat (no contrast)")]
    FlatCrop { index: usize },
    /// The side must be odd and at least 3.
    #[error("template side {side} must be odd and at least 3")]
    BadSide { side: usize },
}

/// An odd, square template with its statistics precomputed for NID.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    side_px: usize,
    /// Row-major values in gray levels.
    values: Vec<f32>,
    /// `T - muT`, the form the fast correlation uses.
    zero_mean: Vec<f32>,
    mean: f64,
    sigma: f64,
}

impl Template {
    /// Renders the ring design at `metres_per_px`: each pixel is the mean of 8 x 8 sub-samples of
    /// "gray of the innermost ring containing the point" (rings drawn outermost first).
    pub fn from_rings(rings: &[Ring], metres_per_px: f64) -> Self {
        Self::from_rings_seen_through(rings, metres_per_px, [[0.0; 2]; 2], 0.0)
    }

    /// The ring design as the real camera delivers it to the virtual view: the design convolved
    /// with the real pixel's footprint on the fiducial plane (`footprint[k]` is the world (x, y)
    /// displacement of one real pixel step along image axis k) and the warp's bilinear kernel;
    /// together a quadratic B-spline of 3 px support per axis. A zero footprint gives the ideal
    /// design. Far from the camera a fiducial spans only a few real pixels, and this keeps the
    /// template close to what is actually seen there. `defocus_sigma_px` adds a defocused lens's
    /// Gaussian spread (real pixels); the B-spline and the Gaussian are then sampled together as
    /// one Gaussian of their summed variance, `sigma^2 = 1/4 + defocus^2` (the B-spline's 1/4).
    pub fn from_rings_seen_through(
        rings: &[Ring],
        metres_per_px: f64,
        footprint: [[f64; 2]; 2],
        defocus_sigma_px: f64,
    ) -> Self {
        let outer_radius_m = rings.iter().map(|r| r.radius_m).fold(0.0, f64::max);
        // The epsilon keeps an exact multiple (0.055 m at 5 mm) from rounding up a whole pixel.
        let half = (outer_radius_m * TEMPLATE_MARGIN_FACTOR / metres_per_px - 1e-9).ceil() as usize;
        let side = 2 * half + 1;
        let step = metres_per_px / AREA_SAMPLES_PER_SIDE as f64;
        let kernel = footprint_kernel(footprint, defocus_sigma_px);
        let mut values = Vec::with_capacity(side * side);
        for row in 0..side {
            for col in 0..side {
                let mut sum = 0.0;
                for sub_row in 0..AREA_SAMPLES_PER_SIDE {
                    for sub_col in 0..AREA_SAMPLES_PER_SIDE {
                        let x = (row as f64 - half as f64 - 0.5) * metres_per_px
                            + (sub_row as f64 + 0.5) * step;
                        let y = (col as f64 - half as f64 - 0.5) * metres_per_px
                            + (sub_col as f64 + 0.5) * step;
                        sum += kernel
                            .iter()
                            .map(|(dx, dy, w)| w * ring_gray_at(rings, (x + dx).hypot(y + dy)))
                            .sum::<f64>();
                    }
                }
                let mean_gray = sum / (AREA_SAMPLES_PER_SIDE * AREA_SAMPLES_PER_SIDE) as f64;
                values.push((mean_gray * FULL_SCALE_DN) as f32);
            }
        }
        Self::from_values(side, values)
    }

    /// The composite of aligned crops (each `side x side`, fiducial centred): every crop is
    /// z-normalised (so that differing light levels weigh alike) and the results averaged.
    pub fn from_aligned_crops(side: usize, crops: &[Vec<f32>]) -> Result<Self, TemplateError> {
        if side < 3 || side.is_multiple_of(2) {
            return Err(TemplateError::BadSide { side });
        }
        if crops.is_empty() {
            return Err(TemplateError::NoCrops);
        }
        let expected = side * side;
        let mut sum = vec![0.0f64; expected];
        for (index, crop) in crops.iter().enumerate() {
            if crop.len() != expected {
                return Err(TemplateError::CropSize {
                    index,
                    len: crop.len(),
                    expected,
                    side,
                });
            }
            let (mean, sigma) = mean_and_sigma(crop);
            if sigma < MIN_CROP_SIGMA_DN {
                return Err(TemplateError::FlatCrop { index });
            }
            for (acc, value) in sum.iter_mut().zip(crop) {
                *acc += (f64::from(*value) - mean) / sigma;
            }
        }
        // Back to a gray-level-like range; NID is invariant to this gain and offset.
        let values = sum
            .iter()
            .map(|s| (FULL_SCALE_DN * 0.5 + 40.0 * s / crops.len() as f64) as f32)
            .collect();
        Ok(Self::from_values(side, values))
    }

    /// A template of given gray values (a composite read back from its file), checked.
    pub fn from_gray(side: usize, values: Vec<f32>) -> Result<Self, TemplateError> {
        if side < 3 || side.is_multiple_of(2) {
            return Err(TemplateError::BadSide { side });
        }
        if values.len() != side * side {
            return Err(TemplateError::CropSize {
                index: 0,
                len: values.len(),
                expected: side * side,
                side,
            });
        }
        if mean_and_sigma(&values).1 < MIN_CROP_SIGMA_DN {
            return Err(TemplateError::FlatCrop { index: 0 });
        }
        Ok(Self::from_values(side, values))
    }

    fn from_values(side_px: usize, values: Vec<f32>) -> Self {
        let (mean, sigma) = mean_and_sigma(&values);
        let zero_mean = values
            .iter()
            .map(|v| (f64::from(*v) - mean) as f32)
            .collect();
        Self {
            side_px,
            values,
            zero_mean,
            mean,
            sigma,
        }
    }

    /// Side length m = n of the square template.
    pub fn side_px(&self) -> usize {
        self.side_px
    }

    /// Half the side: the offset from a block's top-left corner to its centre pixel.
    pub fn half_px(&self) -> usize {
        self.side_px / 2
    }

    /// Number of pixels m n.
    pub fn area_px(&self) -> usize {
        self.side_px * self.side_px
    }

    pub fn values(&self) -> &[f32] {
        &self.values
    }

    pub fn zero_mean(&self) -> &[f32] {
        &self.zero_mean
    }

    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Population standard deviation sigmaT.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
}

/// World offsets and weights sampling the separable quadratic B-spline (pixel box convolved with
/// the bilinear tent), or with defocus the Gaussian of the summed variance, mapped through the
/// footprint; one unit-weight tap for a zero footprint.
fn footprint_kernel(footprint: [[f64; 2]; 2], defocus_sigma_px: f64) -> Vec<(f64, f64, f64)> {
    if footprint.iter().flatten().all(|v| *v == 0.0) {
        return vec![(0.0, 0.0, 1.0)];
    }
    let taps: Vec<(f64, f64)> = if defocus_sigma_px > 0.0 {
        let sigma = (B_SPLINE_VARIANCE_PX2 + defocus_sigma_px.powi(2)).sqrt();
        (0..DEFOCUS_TAPS_PER_AXIS)
            .map(|i| {
                let a = sigma * (-3.0 + 6.0 * (i as f64 + 0.5) / DEFOCUS_TAPS_PER_AXIS as f64);
                (a, (-0.5 * (a / sigma).powi(2)).exp())
            })
            .collect()
    } else {
        (0..KERNEL_TAPS_PER_AXIS)
            .map(|i| {
                let a = -1.5 + 3.0 * (i as f64 + 0.5) / KERNEL_TAPS_PER_AXIS as f64;
                let weight = if a.abs() <= 0.5 {
                    0.75 - a * a
                } else {
                    0.5 * (1.5 - a.abs()).powi(2)
                };
                (a, weight)
            })
            .collect()
    };
    let total: f64 = taps.iter().map(|(_, w)| w).sum::<f64>().powi(2);
    let [along_u, along_v] = footprint;
    taps.iter()
        .flat_map(|(a, wa)| {
            taps.iter().map(move |(b, wb)| {
                (
                    a * along_u[0] + b * along_v[0],
                    a * along_u[1] + b * along_v[1],
                    wa * wb / total,
                )
            })
        })
        .collect()
}

/// Gray of the innermost ring that contains radius `r`, or the surround.
fn ring_gray_at(rings: &[Ring], radius_m: f64) -> f64 {
    rings
        .iter()
        .take_while(|ring| radius_m <= ring.radius_m)
        .last()
        .map_or(SURROUND_GRAY, |ring| ring.gray)
}

/// Mean and population standard deviation.
pub(crate) fn mean_and_sigma(values: &[f32]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
    let variance = values
        .iter()
        .map(|v| (f64::from(*v) - mean).powi(2))
        .sum::<f64>()
        / n;
    (mean, variance.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal_rings() -> Vec<Ring> {
        vec![
            Ring {
                radius_m: 0.030,
                gray: 0.0,
            },
            Ring {
                radius_m: 0.021,
                gray: 0.6,
            },
            Ring {
                radius_m: 0.010,
                gray: 0.0,
            },
        ]
    }

    #[test]
    fn ring_template_has_the_design_at_its_scale() {
        let template = Template::from_rings(&nominal_rings(), 0.0025);
        assert_eq!(template.side_px(), 29);
        let at = |r: usize, c: usize| template.values()[r * 29 + c];
        assert_eq!(at(14, 14), 0.0, "black centre");
        // 15 mm from the centre, on the gray ring.
        assert!((at(14, 20) - 153.0).abs() < 0.5);
        assert_eq!(at(0, 0), 0.0, "surround");
    }

    #[test]
    fn ring_template_is_antialiased_at_ring_edges() {
        let template = Template::from_rings(&nominal_rings(), 0.0025);
        let partial = template
            .values()
            .iter()
            .filter(|v| **v > 0.5 && **v < 152.5)
            .count();
        assert!(partial > 20, "only {partial} partially covered pixels");
    }

    #[test]
    fn another_ring_design_gives_another_template() {
        let rings = [
            Ring {
                radius_m: 0.05,
                gray: 1.0,
            },
            Ring {
                radius_m: 0.02,
                gray: 0.0,
            },
        ];
        let template = Template::from_rings(&rings, 0.005);
        assert_eq!(template.side_px(), 2 * 11 + 1);
        assert_eq!(template.values()[0], 0.0);
        assert!((template.values()[11 * 23 + 11 + 6] - 255.0).abs() < 1e-3);
    }

    #[test]
    fn a_pixel_footprint_blurs_the_template_along_its_axes_only() {
        let sharp = Template::from_rings(&nominal_rings(), 0.0025);
        // Real pixels 12 mm long along world x, nothing along y.
        let seen = Template::from_rings_seen_through(
            &nominal_rings(),
            0.0025,
            [[0.0, 0.0], [0.012, 0.0]],
            0.0,
        );
        let at = |t: &Template, r: usize, c: usize| t.values()[r * 29 + c];
        // 15 mm from the centre along y (columns) the gray ring stays; along x (rows) it smears.
        assert!((at(&seen, 14, 20) - at(&sharp, 14, 20)).abs() < 25.0);
        assert!(at(&seen, 20, 14) < at(&sharp, 20, 14) - 40.0);
    }

    #[test]
    fn composite_of_gain_and_offset_copies_equals_the_normalised_original() {
        let base = Template::from_rings(&nominal_rings(), 0.005);
        let crops: Vec<Vec<f32>> = [(1.0, 0.0), (0.3, 20.0), (1.7, -5.0)]
            .iter()
            .map(|(gain, offset)| base.values().iter().map(|v| v * gain + offset).collect())
            .collect();
        let composite = Template::from_aligned_crops(base.side_px(), &crops).unwrap();
        for (a, b) in composite.zero_mean().iter().zip(base.zero_mean()) {
            let a = f64::from(*a) / composite.sigma();
            let b = f64::from(*b) / base.sigma();
            assert!((a - b).abs() < 1e-4);
        }
    }

    #[test]
    fn composite_rejects_wrong_sizes_and_flat_crops() {
        assert_eq!(
            Template::from_aligned_crops(5, &[]),
            Err(TemplateError::NoCrops)
        );
        assert_eq!(
            Template::from_aligned_crops(4, &[vec![0.0; 16]]),
            Err(TemplateError::BadSide { side: 4 })
        );
        assert!(matches!(
            Template::from_aligned_crops(3, &[vec![1.0; 8]]),
            Err(TemplateError::CropSize { index: 0, .. })
        ));
        assert_eq!(
            Template::from_aligned_crops(3, &[vec![7.0; 9]]),
            Err(TemplateError::FlatCrop { index: 0 })
        );
    }
}
