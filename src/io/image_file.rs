//! Camera frames from image files (PNG, JPEG, 8-bit gray or colour), read with limits: the
//! file's size before it is read (a device such as /dev/zero, or a huge file, is refused rather
//! than read on), and the decoder's image size and allocation (a small file that claims to be
//! a gigapixel image is refused before its pixels are allocated).

use crate::calib::{limits, read_limited};
use image::{GrayImage, ImageReader, Limits};
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// An image file larger than this is not a camera frame, bytes.
pub const MAX_IMAGE_FILE_BYTES: u64 = 64 << 20;
/// The decoder may allocate at most this much for one image, bytes.
const MAX_DECODE_ALLOCATION_BYTES: u64 = 256 << 20;

/// Errors of reading a frame from a file.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// The file could not be read (missing, permissions, too large).
    #[error("cannot read image {}: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The bytes are not an image this build decodes, or break its limits.
    #[error("cannot read image {}: {cause}", path.display())]
    Decode {
        path: PathBuf,
        cause: image::ImageError,
    },
    /// The image is not the calibrated camera's size.
    #[error("{} is {width}x{height}, the calibration says {expected_width}x{expected_height}", path.display())]
    Size {
        path: PathBuf,
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
}

/// Decodes PNG or JPEG bytes into 8-bit gray, refusing images larger than any camera the
/// calibration allows before their pixels are allocated.
pub fn decode_gray(bytes: &[u8]) -> Result<GrayImage, image::ImageError> {
    let mut reader = ImageReader::new(Cursor::new(bytes)).with_guessed_format()?;
    let mut decode_limits = Limits::default();
    decode_limits.max_image_width = Some(*limits::IMAGE_SIDE_PX.end());
    decode_limits.max_image_height = Some(*limits::IMAGE_SIDE_PX.end());
    decode_limits.max_alloc = Some(MAX_DECODE_ALLOCATION_BYTES);
    reader.limits(decode_limits);
    Ok(reader.decode()?.to_luma8())
}

/// Reads the frame in `path` as 8-bit gray and checks its size against the calibration's.
pub fn read_gray(path: &Path, width: u32, height: u32) -> Result<GrayImage, ImageFileError> {
    let bytes = read_limited(path, MAX_IMAGE_FILE_BYTES).map_err(|cause| ImageFileError::Read {
        path: path.to_path_buf(),
        cause,
    })?;
    let frame = decode_gray(&bytes).map_err(|cause| ImageFileError::Decode {
        path: path.to_path_buf(),
        cause,
    })?;
    if frame.dimensions() != (width, height) {
        return Err(ImageFileError::Size {
            path: path.to_path_buf(),
            width: frame.width(),
            height: frame.height(),
            expected_width: width,
            expected_height: height,
        });
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_that_never_ends_is_refused_not_read_on() {
        let error = read_gray(Path::new("/dev/zero"), 1024, 768).unwrap_err();
        assert!(matches!(error, ImageFileError::Read { .. }), "{error}");
        assert!(error.to_string().contains("larger than"), "{error}");
    }

    #[test]
    fn an_image_claiming_a_huge_size_is_refused_before_decoding() {
        // A valid PNG header for a 100000 x 100000 gray image, and no pixels.
        let mut png = Vec::new();
        let encoder = image::codecs::png::PngEncoder::new(&mut png);
        let tiny = GrayImage::new(1, 1);
        image::ImageEncoder::write_image(
            encoder,
            tiny.as_raw(),
            1,
            1,
            image::ExtendedColorType::L8,
        )
        .unwrap();
        // Patch the IHDR width and height (bytes 16..24) and its CRC (over type and data,
        // bytes 12..29): a well-formed header for a 10-gigapixel image.
        png[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&100_000u32.to_be_bytes());
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let error = decode_gray(&png).unwrap_err();
        assert!(matches!(error, image::ImageError::Limits(_)), "{error}");
    }

    #[test]
    fn garbage_is_an_error() {
        assert!(decode_gray(b"not an image").is_err());
        assert!(decode_gray(&[]).is_err());
    }
}
