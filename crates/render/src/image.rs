//! RGBA images: PNG and animated GIF encoding, labels in the built-in font, and contact
//! sheets that tile several views into one picture.

use crate::font;
use crate::scene::Colour;
use crate::{RenderError, RenderResult};

/// An 8-bit sRGB RGBA image, rows top to bottom.
#[derive(Clone, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl std::fmt::Debug for Image {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Image({}x{})", self.width, self.height)
    }
}

impl Image {
    /// An image filled with one colour.
    pub fn filled(width: u32, height: u32, colour: Colour) -> Image {
        let [r, g, b] = colour.0;
        let rgba = [r, g, b, 255].repeat(width as usize * height as usize);
        Image { width, height, rgba }
    }

    fn index(&self, x: u32, y: u32) -> usize {
        (y as usize * self.width as usize + x as usize) * 4
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = self.index(x, y);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    /// The RGB of the pixel, ignoring alpha.
    pub fn rgb(&self, x: u32, y: u32) -> [u8; 3] {
        let [r, g, b, _] = self.pixel(x, y);
        [r, g, b]
    }

    pub fn set_pixel(&mut self, x: u32, y: u32, colour: Colour) {
        if x < self.width && y < self.height {
            let i = self.index(x, y);
            self.rgba[i..i + 3].copy_from_slice(&colour.0);
            self.rgba[i + 3] = 255;
        }
    }

    pub fn fill_rect(&mut self, x: u32, y: u32, w: u32, h: u32, colour: Colour) {
        for yy in y..(y + h).min(self.height) {
            for xx in x..(x + w).min(self.width) {
                self.set_pixel(xx, yy, colour);
            }
        }
    }

    /// Copy `other` in with its top-left corner at (x, y), clipped to this image.
    pub fn blit(&mut self, other: &Image, x: u32, y: u32) {
        for yy in 0..other.height.min(self.height.saturating_sub(y)) {
            let w = other.width.min(self.width.saturating_sub(x)) as usize * 4;
            let src = other.index(0, yy);
            let dst = self.index(x, y + yy);
            self.rgba[dst..dst + w].copy_from_slice(&other.rgba[src..src + w]);
        }
    }

    /// Draw `text` in the built-in font, each font pixel `scale` pixels square; returns the
    /// width drawn.
    pub fn draw_text(&mut self, x: u32, y: u32, text: &str, scale: u32, colour: Colour) -> u32 {
        let mut cx = x;
        for c in text.chars() {
            for (row, bits) in font::glyph(c).iter().enumerate() {
                for col in 0..5u32 {
                    if bits & (0x10 >> col) != 0 {
                        let px = cx + col * scale;
                        let py = y + row as u32 * scale;
                        self.fill_rect(px, py, scale, scale, colour);
                    }
                }
            }
            cx += font::ADVANCE * scale;
        }
        cx - x
    }

    /// The pixel width `text` takes at `scale`.
    pub fn text_width(text: &str, scale: u32) -> u32 {
        text.chars().count() as u32 * font::ADVANCE * scale
    }

    /// PNG bytes (RGBA, 8 bits a channel); the same image always gives the same bytes.
    pub fn to_png(&self) -> RenderResult<Vec<u8>> {
        use image::ImageEncoder;
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&self.rgba, self.width, self.height, image::ExtendedColorType::Rgba8)
            .map_err(|e| RenderError::Encode { format: "png", reason: e.to_string() })?;
        Ok(out)
    }

    /// Read a PNG back (for tests and tools that check what was written).
    pub fn from_png(bytes: &[u8]) -> RenderResult<Image> {
        let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
            .map_err(|e| RenderError::Encode { format: "png", reason: e.to_string() })?
            .to_rgba8();
        Ok(Image { width: img.width(), height: img.height(), rgba: img.into_raw() })
    }
}

/// An animated GIF of `frames` (all the same size), each shown for `delay_ms`, looping.
pub fn encode_gif(frames: &[Image], delay_ms: u32) -> RenderResult<Vec<u8>> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let err = |e: image::ImageError| RenderError::Encode { format: "gif", reason: e.to_string() };
    let Some(first) = frames.first() else {
        return Err(RenderError::Encode { format: "gif", reason: "no frames".into() });
    };
    let mut out = Vec::new();
    {
        // Speed 10 of 30: NeuQuant palettes good enough for flat-shaded pictures, fast.
        let mut enc = GifEncoder::new_with_speed(&mut out, 10);
        enc.set_repeat(Repeat::Infinite).map_err(err)?;
        for f in frames {
            if (f.width, f.height) != (first.width, first.height) {
                return Err(RenderError::Encode {
                    format: "gif",
                    reason: "frames differ in size".into(),
                });
            }
            let buf = image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone()).ok_or(
                RenderError::Encode {
                    format: "gif",
                    reason: "frame buffer has the wrong size".into(),
                },
            )?;
            let delay = image::Delay::from_numer_denom_ms(delay_ms, 1);
            enc.encode_frame(image::Frame::from_parts(buf, 0, 0, delay)).map_err(err)?;
        }
    }
    Ok(out)
}

/// Height of a tile's label strip at scale 2.
const LABEL_STRIP: u32 = 26;
const LABEL_SCALE: u32 = 2;
const INK: Colour = Colour([40, 44, 52]);
const SHEET: Colour = Colour([255, 255, 255]);

/// Tile labelled images in `columns` columns, each under a strip with its label; `notes`
/// (lines of text, with optional colour swatches) fill the first free cell, or a strip at
/// the bottom when the grid is full.
pub fn contact_sheet(tiles: &[(String, Image)], columns: u32, notes: &[Note]) -> Image {
    let columns = columns.max(1);
    let (tw, th) = tiles.iter().fold((1, 1), |(w, h), (_, t)| (t.width.max(w), t.height.max(h)));
    let mut rows = (tiles.len() as u32).div_ceil(columns).max(1);
    let free_cell = (tiles.len() as u32) < rows * columns;
    if !free_cell && !notes.is_empty() {
        rows += 1;
    }
    let gap = 4;
    let cell_h = th + LABEL_STRIP;
    let width = columns * tw + (columns + 1) * gap;
    let height = rows * cell_h + (rows + 1) * gap;
    let mut sheet = Image::filled(width, height, SHEET);
    let origin = |k: u32| (gap + (k % columns) * (tw + gap), gap + (k / columns) * (cell_h + gap));
    for (k, (label, img)) in tiles.iter().enumerate() {
        let (x, y) = origin(k as u32);
        sheet.draw_text(x + 6, y + 6, label, LABEL_SCALE, INK);
        sheet.blit(img, x, y + LABEL_STRIP);
    }
    let (nx, mut ny) = origin(tiles.len() as u32);
    ny += 6;
    for note in notes {
        let mut x = nx + 6;
        if let Some(c) = note.swatch {
            sheet.fill_rect(x, ny, 14, 14, INK);
            sheet.fill_rect(x + 1, ny + 1, 12, 12, c);
            x += 22;
        }
        sheet.draw_text(x, ny, &note.text, LABEL_SCALE, INK);
        ny += font::HEIGHT * LABEL_SCALE + 10;
    }
    sheet
}

/// A line of text on a contact sheet, with an optional colour swatch before it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Note {
    pub text: String,
    pub swatch: Option<Colour>,
}

impl Note {
    pub fn text(text: impl Into<String>) -> Note {
        Note { text: text.into(), swatch: None }
    }

    pub fn swatch(colour: Colour, text: impl Into<String>) -> Note {
        Note { text: text.into(), swatch: Some(colour) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips_exactly() {
        let mut img = Image::filled(7, 5, Colour([1, 2, 3]));
        img.set_pixel(6, 4, Colour([250, 0, 9]));
        let back = Image::from_png(&img.to_png().unwrap()).unwrap();
        assert_eq!(back, img);
    }

    #[test]
    fn text_inks_the_glyph_pixels_only() {
        let mut img = Image::filled(20, 10, Colour([255, 255, 255]));
        let w = img.draw_text(1, 1, "L", 1, Colour([0, 0, 0]));
        assert_eq!(w, 6);
        // The L: a left column and a bottom row.
        assert_eq!(img.rgb(1, 1), [0, 0, 0]);
        assert_eq!(img.rgb(1, 7), [0, 0, 0]);
        assert_eq!(img.rgb(5, 7), [0, 0, 0]);
        assert_eq!(img.rgb(5, 1), [255, 255, 255]);
    }

    #[test]
    fn contact_sheets_place_each_tile_under_its_label() {
        let tiles: Vec<(String, Image)> = (0..5)
            .map(|k| (format!("v{k}"), Image::filled(10, 8, Colour([k * 40, 0, 0]))))
            .collect();
        let sheet = contact_sheet(&tiles, 3, &[Note::text("hello")]);
        assert_eq!(sheet.width, 3 * 10 + 4 * 4);
        assert_eq!(sheet.height, 2 * (8 + LABEL_STRIP) + 3 * 4);
        // Tile 4 is in row 1, column 1.
        let (x, y) = (4 + 14 + 5, 4 + (8 + LABEL_STRIP + 4) + LABEL_STRIP + 4);
        assert_eq!(sheet.rgb(x, y), [160, 0, 0]);
    }

    #[test]
    fn gifs_hold_every_frame() {
        let frames: Vec<Image> =
            (0..3).map(|k| Image::filled(8, 8, Colour([k * 100, 50, 50]))).collect();
        let bytes = encode_gif(&frames, 100).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        use image::AnimationDecoder;
        let dec = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes)).unwrap();
        assert_eq!(dec.into_frames().count(), 3);
        assert!(encode_gif(&[], 100).is_err());
    }
}
