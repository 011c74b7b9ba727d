//! The observation image: 8-bit RGB, row-major, and its conversions (network input, PNG).

use std::path::Path;

use crate::render::RenderError;
use crate::util::write_atomic;

/// An 8-bit RGB image. `data` is row-major HWC: the pixel in column `x`, row `y` (row 0 at the
/// top) is `data[3·(y·width + x) .. 3·(y·width + x) + 3]` = `[r, g, b]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3·width·height` bytes, RGB, row-major.
    pub data: Vec<u8>,
}

/// `LUT[v] = v / 255` for every byte value, computed once at compile time, so the conversion to
/// the network's input is a table look-up with the exact quotient.
pub(crate) const UNIT: [f32; 256] = {
    let mut t = [0.0f32; 256];
    let mut v = 0;
    while v < 256 {
        t[v] = v as f32 / 255.0;
        v += 1;
    }
    t
};

/// Mirrors every row of the planes in `chw` left-right in place: column `x` of each row
/// swaps with column `width − 1 − x`. `chw` holds whole rows of `width` values (any number of
/// channels and rows, e.g. a `3 × H × W` observation).
///
/// # Panics
/// If `width` is 0 or does not divide `chw.len()`.
pub fn mirror_rows(chw: &mut [f32], width: usize) {
    assert!(
        width > 0 && chw.len().is_multiple_of(width),
        "mirror_rows: {} values are not rows of {width}",
        chw.len()
    );
    for row in chw.chunks_exact_mut(width) {
        row.reverse();
    }
}

/// Translates every `height × width` plane of `chw` by `dx` columns and `dy` rows (positive:
/// right and down) into `out`, repeating the edge pixels where the shift uncovers the image:
/// `out[c][y][x] = chw[c][clamp(y − dy)][clamp(x − dx)]`, each coordinate clamped to the plane.
/// An exact copy of values, so the result does not depend on how it is computed. This is the
/// random shift of DrQ (Kostrikov, Yarats & Fergus, ICLR 2021), who pad by 4 repeated pixels
/// and crop back, which is the same map for |dx|, |dy| ≤ 4.
///
/// # Panics
/// If `width` or `height` is 0, `width · height` does not divide `chw.len()`, or `out` is not
/// as long as `chw`.
pub fn shift_planes(chw: &[f32], width: usize, height: usize, dx: i32, dy: i32, out: &mut [f32]) {
    let plane = width * height;
    assert!(
        plane > 0 && chw.len().is_multiple_of(plane) && out.len() == chw.len(),
        "shift_planes: {} values are not planes of {width} × {height}, or out has {}",
        chw.len(),
        out.len()
    );
    // Output columns before x0 repeat source column 0, those from x1 on the last one, and
    // x0..x1 read source columns x0 − dx .. x1 − dx (none when |dx| ≥ width).
    let x0 = (dx.max(0) as usize).min(width);
    let x1 = width - (dx.min(0).unsigned_abs() as usize).min(width);
    for (src, dst) in chw.chunks_exact(plane).zip(out.chunks_exact_mut(plane)) {
        for (y, row) in dst.chunks_exact_mut(width).enumerate() {
            let sy = (y as i64 - i64::from(dy)).clamp(0, height as i64 - 1) as usize;
            let s = &src[sy * width..(sy + 1) * width];
            if x0 < x1 {
                let lo = (x0 as i64 - i64::from(dx)) as usize;
                row[x0..x1].copy_from_slice(&s[lo..lo + (x1 - x0)]);
            }
            row[..x0].fill(s[0]);
            row[x1..].fill(s[width - 1]);
        }
    }
}

impl Image {
    /// A black `width × height` image.
    pub fn new(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            data: vec![0; 3 * width * height],
        }
    }

    /// The `[r, g, b]` of the pixel in column `x`, row `y`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}×{}",
            self.width,
            self.height
        );
        let k = 3 * (y * self.width + x);
        [self.data[k], self.data[k + 1], self.data[k + 2]]
    }

    /// Writes the network's input: channels-first (CHW: all red values, then green, then blue,
    /// each plane row-major), each byte `v` as `v / 255` in `[0, 1]`. Allocates nothing.
    ///
    /// # Panics
    /// If `out.len() != 3·width·height`.
    pub fn write_chw_f32(&self, out: &mut [f32]) {
        let n = self.width * self.height;
        assert_eq!(
            out.len(),
            3 * n,
            "CHW buffer for a {}×{} image",
            self.width,
            self.height
        );
        let (r, rest) = out.split_at_mut(n);
        let (g, b) = rest.split_at_mut(n);
        for (k, px) in self.data.chunks_exact(3).enumerate() {
            r[k] = UNIT[px[0] as usize];
            g[k] = UNIT[px[1] as usize];
            b[k] = UNIT[px[2] as usize];
        }
    }

    /// The image as a PNG file (8-bit RGB, no metadata).
    ///
    /// # Panics
    /// If the image is empty or `data` does not hold `3·width·height` bytes (the fields are
    /// public; [`Image::new`] and the renderer keep them consistent).
    pub fn encode_png(&self) -> Vec<u8> {
        assert!(
            self.width > 0 && self.height > 0 && self.data.len() == 3 * self.width * self.height,
            "encode_png: {}×{} image with {} bytes",
            self.width,
            self.height,
            self.data.len()
        );
        let mut bytes = Vec::new();
        let result = (|| {
            let (w, h) = (
                u32::try_from(self.width).ok(),
                u32::try_from(self.height).ok(),
            );
            let (Some(w), Some(h)) = (w, h) else {
                return Err(png::EncodingError::LimitsExceeded);
            };
            let mut enc = png::Encoder::new(&mut bytes, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header()?;
            writer.write_image_data(&self.data)?;
            writer.finish()
        })();
        // Writing into memory with consistent sizes cannot fail but for sizes beyond PNG's
        // limits (2³¹ − 1 pixels a side).
        if let Err(e) = result {
            panic!("encode_png: {}×{} image: {e}", self.width, self.height);
        }
        bytes
    }

    /// Encodes the image as PNG and writes it atomically to `path` (see
    /// [`crate::util::write_atomic`]).
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        let path = path.as_ref();
        let bytes = self.encode_png();
        write_atomic(path, &bytes).map_err(|source| RenderError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Decodes an 8-bit RGB PNG (as written by [`Image::encode_png`]).
    pub fn decode_png(bytes: &[u8]) -> Result<Image, RenderError> {
        let bad = |why: String| RenderError::Png(why);
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().map_err(|e| bad(e.to_string()))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| bad("image too large".into()))?;
        let mut data = vec![0; size];
        let info = reader
            .next_frame(&mut data)
            .map_err(|e| bad(e.to_string()))?;
        if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Eight {
            return Err(bad(format!(
                "expected 8-bit RGB, found {:?} {:?}",
                info.color_type, info.bit_depth
            )));
        }
        data.truncate(info.buffer_size());
        Ok(Image {
            width: info.width as usize,
            height: info.height as usize,
            data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chw_is_channels_first_and_scaled() {
        let mut img = Image::new(2, 1);
        img.data = vec![0, 51, 255, 10, 20, 30];
        let mut out = [0.0; 6];
        img.write_chw_f32(&mut out);
        assert_eq!(
            out,
            [
                0.0,
                10.0 / 255.0,
                51.0 / 255.0,
                20.0 / 255.0,
                1.0,
                30.0 / 255.0
            ]
        );
    }

    #[test]
    fn png_round_trips() {
        let mut img = Image::new(3, 2);
        for (k, v) in img.data.iter_mut().enumerate() {
            *v = (k * 13) as u8;
        }
        assert_eq!(Image::decode_png(&img.encode_png()).unwrap(), img);
    }
}
