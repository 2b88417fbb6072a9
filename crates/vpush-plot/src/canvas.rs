//! A small RGB canvas for map pictures: rectangles, colour ramps and 8 x 8 bitmap text for legends.

use image::{Rgb, RgbImage};

use crate::PlotError;

/// An RGB colour.
pub type Colour = [u8; 3];

/// An RGB image being drawn on.
pub struct Canvas {
    image: RgbImage,
}

impl Canvas {
    /// A canvas filled with one colour.
    pub fn new(width: u32, height: u32, background: Colour) -> Self {
        Self {
            image: RgbImage::from_pixel(width.max(1), height.max(1), Rgb(background)),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.image.width()
    }

    /// Sets one pixel; outside the canvas nothing happens.
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, colour: Colour) {
        if x >= 0 && y >= 0 && (x as u32) < self.image.width() && (y as u32) < self.image.height() {
            self.image.put_pixel(x as u32, y as u32, Rgb(colour));
        }
    }

    /// Fills an axis-aligned rectangle.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Colour) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx, yy, colour);
            }
        }
    }

    /// Draws a one-pixel rectangle outline.
    pub fn outline_rect(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Colour) {
        for xx in x..x + w {
            self.put(xx, y, colour);
            self.put(xx, y + h - 1, colour);
        }
        for yy in y..y + h {
            self.put(x, yy, colour);
            self.put(x + w - 1, yy, colour);
        }
    }

    /// Draws ASCII text with its top-left corner at `(x, y)`, each glyph 8 x 8 pixels times `scale`.
    /// Returns the x just past the text.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, colour: Colour) -> i64 {
        let mut cursor = x;
        for ch in text.chars() {
            let code = ch as usize;
            let glyph = if code < 128 {
                font8x8::legacy::BASIC_LEGACY[code]
            } else {
                [0; 8]
            };
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.fill_rect(
                            cursor + col * scale,
                            y + row as i64 * scale,
                            scale,
                            scale,
                            colour,
                        );
                    }
                }
            }
            cursor += 8 * scale;
        }
        cursor
    }

    /// A legend entry: a swatch and its name. Returns the x just past it.
    pub fn swatch(&mut self, x: i64, y: i64, colour: Colour, name: &str) -> i64 {
        self.fill_rect(x, y, 16, 16, colour);
        self.outline_rect(x, y, 16, 16, [0, 0, 0]);
        self.text(x + 22, y + 4, name, 1, [0, 0, 0]) + 18
    }

    /// A horizontal colour bar from `ramp(0)` to `ramp(1)` with tick labels under it.
    pub fn colour_bar(
        &mut self,
        x: i64,
        y: i64,
        w: i64,
        ramp: impl Fn(f32) -> Colour,
        ticks: &[(f32, String)],
    ) {
        for i in 0..w {
            let c = ramp(i as f32 / (w - 1).max(1) as f32);
            self.fill_rect(x + i, y, 1, 14, c);
        }
        self.outline_rect(x, y, w, 14, [0, 0, 0]);
        for (at, label) in ticks {
            let tx = x + (at.clamp(0.0, 1.0) * (w - 1) as f32) as i64;
            self.fill_rect(tx, y + 14, 1, 4, [0, 0, 0]);
            let half = 4 * label.len() as i64;
            self.text(tx - half, y + 20, label, 1, [0, 0, 0]);
        }
    }

    /// Encodes the canvas as PNG.
    pub fn save_png(&self, path: &std::path::Path) -> Result<(), PlotError> {
        Ok(vpush_map::export::write_png_atomically(&self.image, path)?)
    }

    /// The image drawn so far.
    pub fn into_image(self) -> RgbImage {
        self.image
    }
}

/// Linear interpolation through colour stops placed evenly on [0, 1].
pub fn ramp(stops: &[Colour], t: f32) -> Colour {
    if stops.is_empty() {
        return [0, 0, 0];
    }
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let scaled = t * (stops.len() - 1) as f32;
    let i = (scaled.floor() as usize).min(stops.len() - 1);
    let j = (i + 1).min(stops.len() - 1);
    let f = scaled - i as f32;
    let mix = |a: u8, b: u8| (f32::from(a) + (f32::from(b) - f32::from(a)) * f).round() as u8;
    [
        mix(stops[i][0], stops[j][0]),
        mix(stops[i][1], stops[j][1]),
        mix(stops[i][2], stops[j][2]),
    ]
}

/// Viridis-like stops (dark blue to yellow), for heights.
pub const VIRIDIS: [Colour; 5] = [
    [68, 1, 84],
    [59, 82, 139],
    [33, 145, 140],
    [94, 201, 98],
    [253, 231, 37],
];

/// Turbo-like stops (blue, cyan, green, yellow, red), for depth.
pub const TURBO: [Colour; 6] = [
    [48, 18, 59],
    [40, 140, 230],
    [30, 220, 150],
    [170, 240, 50],
    [250, 160, 30],
    [160, 20, 10],
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_hits_its_end_stops_and_survives_nan() {
        assert_eq!(ramp(&VIRIDIS, 0.0), VIRIDIS[0]);
        assert_eq!(ramp(&VIRIDIS, 1.0), VIRIDIS[4]);
        assert_eq!(ramp(&VIRIDIS, f32::NAN), VIRIDIS[0]);
    }

    #[test]
    fn text_draws_pixels_inside_the_canvas_only() {
        let mut canvas = Canvas::new(20, 10, [255, 255, 255]);
        let end = canvas.text(-4, -4, "AB", 1, [0, 0, 0]);
        assert_eq!(end, 12);
        let image = canvas.into_image();
        assert!(image.pixels().any(|p| p.0 == [0, 0, 0]));
    }
}
