//! The map as a network input: the evaluation region's occupancy probability (never-observed cells at 0.5),
//! box-filtered to a fixed small image.
//!
//! Training reads maps from `vpush-maps/1` files and inference reads them from a live map; both go through the
//! same [`MapSnapshot`] quantisation and the same filter, so the network never sees two preprocessings (the
//! reference code's differed).

use vpush_formats::MapSnapshot;
use vpush_map::OccupancyHeightMap;

/// Rows of the network input (map y).
pub const INPUT_ROWS: usize = 48;
/// Columns of the network input (map x). 96 x 48 pixels over the 0.78 x 0.39 m board: 8.1 mm squares.
pub const INPUT_COLS: usize = 96;
/// Values per input.
pub const INPUT_LEN: usize = INPUT_ROWS * INPUT_COLS;

/// The input of a snapshot of `rows x cols` cells; `out` gets [`INPUT_LEN`] values in [0, 1].
pub fn input_from_snapshot(snapshot: &MapSnapshot, rows: usize, cols: usize, out: &mut [f32]) {
    input_from_occupancy(&snapshot.occupancy, rows, cols, out);
}

/// The input of a `rows x cols` occupancy layer as stored in a snapshot ([`MapSnapshot::occupancy`]).
///
/// Each pixel is the mean probability of the cells it covers. The probabilities are summed as the integers
/// they are quantised to (`byte - 1` out of 254, 127 for a never-observed cell), so the sum is exact, does not
/// depend on the order of the cells, and the whole filter runs as byte adds (0.3 -> 0.1 ms per map).
pub fn input_from_occupancy(occupancy: &[u8], rows: usize, cols: usize, out: &mut [f32]) {
    const UNOBSERVED: u32 = 127;
    let level = |v: u8| {
        if v == 0 {
            UNOBSERVED
        } else {
            u32::from(v - 1)
        }
    };
    // The cells `span(k, cells, pixels)` that pixel k of `pixels` covers along an axis of `cells`.
    let span = |k: usize, cells: usize, pixels: usize| {
        let scale = cells as f32 / pixels as f32;
        let first = (k as f32 * scale) as usize;
        let end = (((k + 1) as f32 * scale) as usize).clamp(first + 1, cells.max(first + 1));
        first..end
    };
    let col_spans: Vec<_> = (0..INPUT_COLS).map(|c| span(c, cols, INPUT_COLS)).collect();
    let mut column_sums = vec![0u32; cols.max(col_spans.last().map_or(0, |s| s.end))];
    for (r, out_row) in out.chunks_mut(INPUT_COLS).take(INPUT_ROWS).enumerate() {
        let row_span = span(r, rows, INPUT_ROWS);
        let cell_rows = row_span.len() as u32;
        column_sums.fill(0);
        for row in row_span {
            match occupancy.get(row * cols..(row + 1) * cols) {
                Some(cells) => {
                    for (sum, &v) in column_sums.iter_mut().zip(cells) {
                        *sum += level(v);
                    }
                }
                None => column_sums.iter_mut().for_each(|s| *s += UNOBSERVED),
            }
        }
        // Columns past the layer (a pixel narrower than a cell at the edge) read as never observed.
        for sum in column_sums.iter_mut().skip(cols) {
            *sum = UNOBSERVED * cell_rows;
        }
        for (value, cells) in out_row.iter_mut().zip(&col_spans) {
            let sum: u32 = column_sums[cells.clone()].iter().sum();
            let n = cell_rows * cells.len() as u32;
            *value = sum as f32 / (254 * n) as f32;
        }
    }
}

/// The input of a live map's evaluation region: the same quantisation and filter as a stored snapshot.
pub fn input_from_map(map: &OccupancyHeightMap) -> Vec<f32> {
    let region = map.evaluation_region();
    let occupancy = MapSnapshot::occupancy_of_region(map);
    let mut out = vec![0.5; INPUT_LEN];
    input_from_occupancy(
        &occupancy,
        region.row_end - region.row_begin,
        region.col_end - region.col_begin,
        &mut out,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_map_is_all_unknown_and_an_observed_block_shows_in_its_pixels() {
        let map = OccupancyHeightMap::new(vpush_map::MapConfig::default()).expect("map");
        assert!(input_from_map(&map).iter().all(|v| *v == 0.5));
        // A 4 x 4 snapshot into 48 x 96: the top-left cell observed occupied.
        let mut snapshot = MapSnapshot::of_region(&map, 0, 0);
        snapshot.occupancy = vec![0; 16];
        snapshot.occupancy[0] = 255;
        let mut out = vec![0.0; INPUT_LEN];
        input_from_snapshot(&snapshot, 4, 4, &mut out);
        assert_eq!(out[0], 1.0);
        assert_eq!(out[INPUT_LEN - 1], 0.5);
    }

    #[test]
    fn the_integer_box_filter_is_the_mean_probability_of_the_covered_cells() {
        // The evaluation region's size (195 x 390 cells: pixels cover 4 or 5 cells a side) and a smaller one.
        for (rows, cols) in [(195, 390), (50, 101)] {
            let occupancy: Vec<u8> = (0..rows * cols).map(|i| ((i * 7919) % 256) as u8).collect();
            let mut out = vec![0.0; INPUT_LEN];
            input_from_occupancy(&occupancy, rows, cols, &mut out);
            let (sr, sc) = (
                rows as f64 / INPUT_ROWS as f64,
                cols as f64 / INPUT_COLS as f64,
            );
            for r in 0..INPUT_ROWS {
                for c in 0..INPUT_COLS {
                    let (r0, r1) = ((r as f64 * sr) as usize, ((r + 1) as f64 * sr) as usize);
                    let (c0, c1) = ((c as f64 * sc) as usize, ((c + 1) as f64 * sc) as usize);
                    let (mut sum, mut n) = (0.0f64, 0.0f64);
                    for row in r0..r1.max(r0 + 1) {
                        for col in c0..c1.max(c0 + 1) {
                            let v = occupancy[row * cols + col];
                            sum += if v == 0 {
                                0.5
                            } else {
                                f64::from(v - 1) / 254.0
                            };
                            n += 1.0;
                        }
                    }
                    let got = f64::from(out[r * INPUT_COLS + c]);
                    assert!(
                        (got - sum / n).abs() < 1e-6,
                        "pixel {r},{c}: {got} vs {}",
                        sum / n
                    );
                }
            }
        }
    }
}
