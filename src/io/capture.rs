//! The device-independent half of camera capture: choosing a pixel format and size from what a
//! V4L2 device offers, and turning its buffers (GREY / Y8, YUYV, MJPEG) into 8-bit gray frames.
//! The device half (opening, streaming, exposure and gain controls) sits behind the `v4l`
//! cargo feature, which needs libclang at build time.

use image::GrayImage;

/// Pixel formats the vision can use, most preferred first (no conversion, cheap conversion,
/// JPEG decoding).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum PixelFormat {
    Grey,
    Yuyv,
    Mjpeg,
}

impl PixelFormat {
    /// From a V4L2 four-character code.
    pub fn from_fourcc(code: &[u8; 4]) -> Option<Self> {
        match code {
            b"GREY" | b"Y800" => Some(Self::Grey),
            b"YUYV" => Some(Self::Yuyv),
            b"MJPG" => Some(Self::Mjpeg),
            _ => None,
        }
    }
}

/// One mode a device offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaptureMode {
    pub format: PixelFormat,
    pub width: u32,
    pub height: u32,
}

/// Errors of frame conversion.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The device offers no usable format.
    #[error("the camera offers none of GREY, YUYV or MJPEG")]
    NoUsableFormat,
    /// A buffer is shorter than its format and size need.
    #[error(
        "a {format:?} buffer of {got} bytes is too short for {width}x{height} ({needed} needed)"
    )]
    ShortBuffer {
        format: PixelFormat,
        width: u32,
        height: u32,
        got: usize,
        needed: usize,
    },
    /// An MJPEG frame did not decode.
    #[error("an MJPEG frame did not decode: {0}")]
    Jpeg(image::ImageError),
}

/// The mode nearest the calibrated size (exact size first, then the smallest area difference),
/// preferring formats in [`PixelFormat`] order at equal size.
pub fn choose_mode(
    offered: &[CaptureMode],
    width: u32,
    height: u32,
) -> Result<CaptureMode, CaptureError> {
    let wanted_area = i64::from(width) * i64::from(height);
    offered
        .iter()
        .min_by_key(|mode| {
            let area = i64::from(mode.width) * i64::from(mode.height);
            let exact = mode.width == width && mode.height == height;
            (!exact, (area - wanted_area).abs(), mode.format)
        })
        .copied()
        .ok_or(CaptureError::NoUsableFormat)
}

/// A gray frame from a captured buffer.
pub fn to_gray(buffer: &[u8], mode: CaptureMode) -> Result<GrayImage, CaptureError> {
    let pixels = mode.width as usize * mode.height as usize;
    let short = |needed: usize| CaptureError::ShortBuffer {
        format: mode.format,
        width: mode.width,
        height: mode.height,
        got: buffer.len(),
        needed,
    };
    let gray = match mode.format {
        PixelFormat::Grey => buffer.get(..pixels).ok_or_else(|| short(pixels))?.to_vec(),
        // YUYV: Y0 U Y1 V for every two pixels; luminance is every other byte.
        PixelFormat::Yuyv => buffer
            .get(..2 * pixels)
            .ok_or_else(|| short(2 * pixels))?
            .iter()
            .step_by(2)
            .copied()
            .collect(),
        PixelFormat::Mjpeg => {
            return Ok(
                image::load_from_memory_with_format(buffer, image::ImageFormat::Jpeg)
                    .map_err(CaptureError::Jpeg)?
                    .to_luma8(),
            );
        }
    };
    GrayImage::from_raw(mode.width, mode.height, gray).ok_or_else(|| short(pixels))
}

#[cfg(test)]
mod tests {
    use super::*;

    const fn mode(format: PixelFormat, width: u32, height: u32) -> CaptureMode {
        CaptureMode {
            format,
            width,
            height,
        }
    }

    #[test]
    fn the_exact_size_wins_and_grey_is_preferred_there() {
        let offered = [
            mode(PixelFormat::Mjpeg, 1024, 768),
            mode(PixelFormat::Yuyv, 1280, 720),
            mode(PixelFormat::Yuyv, 1024, 768),
        ];
        assert_eq!(
            choose_mode(&offered, 1024, 768).unwrap(),
            mode(PixelFormat::Yuyv, 1024, 768)
        );
        let with_grey = [offered[0], offered[2], mode(PixelFormat::Grey, 1024, 768)];
        assert_eq!(
            choose_mode(&with_grey, 1024, 768).unwrap().format,
            PixelFormat::Grey
        );
    }

    #[test]
    fn without_the_exact_size_the_nearest_area_is_chosen() {
        let offered = [
            mode(PixelFormat::Yuyv, 640, 480),
            mode(PixelFormat::Yuyv, 1280, 960),
        ];
        assert_eq!(choose_mode(&offered, 1024, 768).unwrap(), offered[1]);
        assert!(matches!(
            choose_mode(&[], 1024, 768),
            Err(CaptureError::NoUsableFormat)
        ));
    }

    #[test]
    fn yuyv_keeps_the_luminance_bytes() {
        let buffer = [10, 128, 20, 128, 30, 128, 40, 128];
        let gray = to_gray(&buffer, mode(PixelFormat::Yuyv, 4, 1)).unwrap();
        assert_eq!(gray.as_raw(), &vec![10, 20, 30, 40]);
    }

    #[test]
    fn short_buffers_are_an_error_not_a_panic() {
        let error = to_gray(&[0; 10], mode(PixelFormat::Grey, 4, 4)).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("10 bytes is too short for 4x4 (16 needed)")
        );
        assert!(to_gray(&[0; 10], mode(PixelFormat::Yuyv, 4, 2)).is_err());
        assert!(to_gray(b"not a jpeg", mode(PixelFormat::Mjpeg, 4, 2)).is_err());
    }

    #[test]
    fn mjpeg_frames_decode_to_gray() {
        let frame = GrayImage::from_fn(16, 8, |u, _| image::Luma([(u * 16) as u8]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&frame)
            .unwrap();
        let gray = to_gray(&jpeg, mode(PixelFormat::Mjpeg, 16, 8)).unwrap();
        assert_eq!(gray.dimensions(), (16, 8));
        assert!((i32::from(gray.get_pixel(15, 4)[0]) - 240).abs() < 8);
    }

    #[test]
    fn fourcc_codes_map_to_formats() {
        assert_eq!(PixelFormat::from_fourcc(b"YUYV"), Some(PixelFormat::Yuyv));
        assert_eq!(PixelFormat::from_fourcc(b"RGB3"), None);
    }
}
