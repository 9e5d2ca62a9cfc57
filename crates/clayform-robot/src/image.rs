//! `sensor_msgs/Image` payloads to clayform's images: colour as 8-bit sRGB, depth as 16-bit
//! millimetres (RealSense's `16UC1`, or metres in `32FC1` as depth_image_proc writes).

use clayform_geom::io::png::{DepthImage, RgbImage};

use crate::{Result, RobotError};

/// The fields of a `sensor_msgs/Image` this module reads.
#[derive(Clone, Copy, Debug)]
pub struct RawImage<'a> {
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `rgba8`, `bgra8`, `16UC1`, `mono16` or `32FC1`.
    pub encoding: &'a str,
    /// Whether multi-byte values are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

impl RawImage<'_> {
    /// Rows of `bytes_per_pixel · width` bytes, checked against `step` and the data length.
    fn rows(&self, what: &str, bytes_per_pixel: usize) -> Result<Vec<&[u8]>> {
        let (w, h, step) = (
            self.width as usize,
            self.height as usize,
            self.step as usize,
        );
        if w == 0 || h == 0 {
            return Err(RobotError::Camera(format!("{what}: empty image ({w}×{h})")));
        }
        if step < w * bytes_per_pixel || self.data.len() < step * (h - 1) + w * bytes_per_pixel {
            return Err(RobotError::Camera(format!(
                "{what}: {} bytes with step {step} cannot hold {w}×{h} {} pixels",
                self.data.len(),
                self.encoding
            )));
        }
        Ok((0..h)
            .map(|r| &self.data[r * step..r * step + w * bytes_per_pixel])
            .collect())
    }
}

/// The colour image of `raw`; `what` names it in errors.
pub fn rgb(raw: &RawImage<'_>, what: &str) -> Result<RgbImage> {
    let (channels, order): (usize, [usize; 3]) = match raw.encoding {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        other => {
            return Err(RobotError::Camera(format!(
                "{what}: colour encoding `{other}` (expected rgb8, bgr8, rgba8 or bgra8)"
            )));
        }
    };
    let mut data = Vec::with_capacity(raw.width as usize * raw.height as usize * 3);
    for row in raw.rows(what, channels)? {
        for px in row.chunks_exact(channels) {
            data.extend(order.iter().map(|&c| px[c]));
        }
    }
    Ok(RgbImage {
        width: raw.width,
        height: raw.height,
        data,
    })
}

/// The depth image of `raw` in millimetres (0 = no return); `what` names it in errors.
pub fn depth(raw: &RawImage<'_>, what: &str) -> Result<DepthImage> {
    let mut data = Vec::with_capacity(raw.width as usize * raw.height as usize);
    match raw.encoding {
        "16UC1" | "mono16" => {
            for row in raw.rows(what, 2)? {
                data.extend(row.chunks_exact(2).map(|b| {
                    let b = [b[0], b[1]];
                    if raw.is_bigendian {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    }
                }));
            }
        }
        "32FC1" => {
            for row in raw.rows(what, 4)? {
                data.extend(row.chunks_exact(4).map(|b| {
                    let b = [b[0], b[1], b[2], b[3]];
                    let m = if raw.is_bigendian {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    // NaN and non-positive depths are "no return", as in RealSense's 0.
                    if m.is_finite() && m > 0.0 {
                        (m as f64 * 1000.0).round().min(u16::MAX as f64) as u16
                    } else {
                        0
                    }
                }));
            }
        }
        other => {
            return Err(RobotError::Camera(format!(
                "{what}: depth encoding `{other}` (expected 16UC1 millimetres or 32FC1 metres)"
            )));
        }
    }
    Ok(DepthImage {
        width: raw.width,
        height: raw.height,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw<'a>(encoding: &'a str, w: u32, h: u32, step: u32, data: &'a [u8]) -> RawImage<'a> {
        RawImage {
            height: h,
            width: w,
            encoding,
            is_bigendian: false,
            step,
            data,
        }
    }

    #[test]
    fn colour_orders_and_row_padding() {
        // 2×2 bgr8 with two bytes of padding per row.
        let data = [3, 2, 1, 6, 5, 4, 0, 0, 9, 8, 7, 12, 11, 10, 0, 0];
        let img = rgb(&raw("bgr8", 2, 2, 8, &data), "cam").unwrap();
        assert_eq!(img.data, (1..=12).collect::<Vec<u8>>());
        let rgba = [1, 2, 3, 255, 4, 5, 6, 255];
        let img = rgb(&raw("rgba8", 2, 1, 8, &rgba), "cam").unwrap();
        assert_eq!(img.data, vec![1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn depth_in_millimetres() {
        let mm: Vec<u8> = [0u16, 250, 1234]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(
            depth(&raw("16UC1", 3, 1, 6, &mm), "d").unwrap().data,
            vec![0, 250, 1234]
        );
        let mut be = raw("16UC1", 3, 1, 6, &[0, 0, 0, 250, 4, 210]);
        be.is_bigendian = true;
        assert_eq!(depth(&be, "d").unwrap().data, vec![0, 250, 1234]);
        let m: Vec<u8> = [f32::NAN, 0.25, 1.2344, -1.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(
            depth(&raw("32FC1", 4, 1, 16, &m), "d").unwrap().data,
            vec![0, 250, 1234, 0]
        );
    }

    #[test]
    fn bad_images_are_named() {
        let e = rgb(&raw("rgb8", 4, 4, 12, &[0; 20]), "camera `top`").unwrap_err();
        assert!(e.to_string().starts_with("camera `top`: 20 bytes"), "{e}");
        let e = rgb(&raw("yuv422", 1, 1, 2, &[0; 2]), "c").unwrap_err();
        assert!(e.to_string().contains("`yuv422`"), "{e}");
        let e = depth(&raw("8UC1", 1, 1, 1, &[0]), "c").unwrap_err();
        assert!(e.to_string().contains("16UC1"), "{e}");
        let e = depth(&raw("16UC1", 0, 1, 0, &[]), "c").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
    }
}
