//! PNG images: 8-bit sRGB colour and 16-bit depth in millimetres (0 = no return), the encodings
//! RealSense tools write.

use std::path::Path;

use image::{ImageBuffer, ImageFormat, ImageReader, Luma, Rgb};

use super::write_atomically;
use crate::error::{GeomError, Result};

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width·height·3` bytes, row-major.
    pub data: Vec<u8>,
}

/// A 16-bit depth image in millimetres, row-major; 0 means no return.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width·height` depths (mm).
    pub data: Vec<u16>,
}

fn check_len(path: &Path, got: usize, w: u32, h: u32, per: usize) -> Result<()> {
    if got != w as usize * h as usize * per || w == 0 || h == 0 {
        return Err(GeomError::Invalid(format!(
            "{}: {got} values for a {w}×{h} image",
            path.display()
        )));
    }
    Ok(())
}

fn encode<P: image::Pixel<Subpixel = S> + image::PixelWithColorType, S>(
    path: &Path,
    img: ImageBuffer<P, Vec<S>>,
) -> Result<()>
where
    [S]: image::EncodableLayout,
{
    write_atomically(path, |w| {
        img.write_to(w, ImageFormat::Png)
            .map_err(std::io::Error::other)
    })
}

/// Writes an 8-bit RGB PNG.
pub fn write_rgb(path: &Path, img: &RgbImage) -> Result<()> {
    check_len(path, img.data.len(), img.width, img.height, 3)?;
    let buf: ImageBuffer<Rgb<u8>, Vec<u8>> =
        ImageBuffer::from_raw(img.width, img.height, img.data.clone()).expect("length checked");
    encode(path, buf)
}

/// Writes a 16-bit greyscale depth PNG (millimetres).
pub fn write_depth(path: &Path, img: &DepthImage) -> Result<()> {
    check_len(path, img.data.len(), img.width, img.height, 1)?;
    let buf: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(img.width, img.height, img.data.clone()).expect("length checked");
    encode(path, buf)
}

fn decode(path: &Path) -> Result<image::DynamicImage> {
    ImageReader::open(path)
        .map_err(|e| GeomError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| GeomError::io(path, e))?
        .decode()
        .map_err(|e| GeomError::format(path, format!("not a readable PNG ({e})")))
}

/// Reads an 8-bit RGB PNG (8-bit grey or RGBA are converted; 16-bit is refused).
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    let img = decode(path)?;
    use image::ColorType::*;
    match img.color() {
        Rgb8 | Rgba8 | L8 | La8 => {}
        other => {
            return Err(GeomError::format(
                path,
                format!("colour type {other:?}, expected 8-bit RGB"),
            ));
        }
    }
    let rgb = img.to_rgb8();
    Ok(RgbImage {
        width: rgb.width(),
        height: rgb.height(),
        data: rgb.into_raw(),
    })
}

/// Reads a 16-bit single-channel depth PNG (millimetres).
pub fn read_depth(path: &Path) -> Result<DepthImage> {
    let img = decode(path)?;
    match img {
        image::DynamicImage::ImageLuma16(buf) => Ok(DepthImage {
            width: buf.width(),
            height: buf.height(),
            data: buf.into_raw(),
        }),
        other => Err(GeomError::format(
            path,
            format!(
                "colour type {:?}, expected 16-bit greyscale depth",
                other.color()
            ),
        )),
    }
}
