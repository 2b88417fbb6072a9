//! Map encoder inputs against their reconstructions, side by side.

use crate::Canvas;

/// Inputs (left) against their reconstructions (right), one pair per row; each map is `rows x cols` values in
/// [0, 1], row-major, rows growing into the shelf (drawn with the back at the top). Grey is 0.5 (unknown),
/// black free, white occupied.
pub fn reconstruction_picture(inputs: &[f32], outputs: &[f32], rows: usize, cols: usize) -> Canvas {
    let len = (rows * cols).max(1);
    let count = inputs.len().min(outputs.len()) / len;
    let (scale, gap) = (3i64, 6i64);
    let (w, h) = (cols as i64 * scale, rows as i64 * scale);
    let mut canvas = Canvas::new(
        (2 * w + 3 * gap) as u32,
        (count as i64 * (h + gap) + gap + 14) as u32,
        [255, 255, 255],
    );
    canvas.text(gap, 3, "input | reconstruction", 1, [0, 0, 0]);
    for k in 0..count {
        for (side, image) in [inputs, outputs].into_iter().enumerate() {
            let x0 = gap + side as i64 * (w + gap);
            let y0 = 14 + gap + k as i64 * (h + gap);
            for r in 0..rows {
                for c in 0..cols {
                    let v = (image[k * len + r * cols + c].clamp(0.0, 1.0) * 255.0) as u8;
                    let y = y0 + (rows - 1 - r) as i64 * scale;
                    canvas.fill_rect(x0 + c as i64 * scale, y, scale, scale, [v, v, v]);
                }
            }
        }
    }
    canvas
}
