//! The map as a network input: the evaluation region's occupancy probability (never-observed cells at 0.5),
//! box-filtered to a fixed small image.
//!
//! Training reads maps from `vpush-maps/1` files and inference reads them from a live map; both go through the
//! same [`MapSnapshot`] quantisation and the same filter, so the network never sees two preprocessings (the
//! reference code's differed).

use vpush_map::{MapSnapshot, OccupancyHeightMap};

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
pub fn input_from_occupancy(occupancy: &[u8], rows: usize, cols: usize, out: &mut [f32]) {
    // The probability of each stored byte, as `MapSnapshot::probability` gives it (never observed: 0.5).
    let mut of_byte = [0.5f32; 256];
    for (v, p) in of_byte.iter_mut().enumerate().skip(1) {
        *p = (v - 1) as f32 / 254.0;
    }
    let probability = |i: usize| occupancy.get(i).map_or(0.5, |&v| of_byte[usize::from(v)]);
    let cells = rows * cols;
    let (sr, sc) = (
        rows as f32 / INPUT_ROWS as f32,
        cols as f32 / INPUT_COLS as f32,
    );
    for (r, out_row) in out.chunks_mut(INPUT_COLS).take(INPUT_ROWS).enumerate() {
        let r0 = (r as f32 * sr) as usize;
        let r1 = (((r + 1) as f32 * sr) as usize).clamp(r0 + 1, rows.max(r0 + 1));
        for (c, value) in out_row.iter_mut().enumerate() {
            let c0 = (c as f32 * sc) as usize;
            let c1 = (((c + 1) as f32 * sc) as usize).clamp(c0 + 1, cols.max(c0 + 1));
            let (mut sum, mut n) = (0.0f32, 0usize);
            for row in r0..r1 {
                for col in c0..c1 {
                    let i = row * cols + col;
                    sum += if i < cells { probability(i) } else { 0.5 };
                    n += 1;
                }
            }
            *value = if n > 0 { sum / n as f32 } else { 0.5 };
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
}
