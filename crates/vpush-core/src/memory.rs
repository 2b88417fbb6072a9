//! Estimates of large allocations, checked before they are attempted.
//!
//! An allocation that fails aborts the process (Rust's global allocator does not return errors), so a camera
//! of 16384 x 16384 pixels or a network layer of a billion units read from a manifest must be refused while
//! it is still a number. The limit is fixed rather than read from the machine, so that a configuration is
//! accepted or refused the same way everywhere.

use crate::CoreError;

/// The largest single buffer vpush will try to allocate: 4 GiB.
pub const MAX_ALLOCATION_BYTES: u64 = 4 << 30;

/// `count` elements of `element_bytes` each, for `what`: an error giving the estimate when the product
/// overflows or exceeds [`MAX_ALLOCATION_BYTES`]; the size in bytes otherwise.
pub fn check_allocation(what: &str, count: u64, element_bytes: u64) -> Result<u64, CoreError> {
    match count.checked_mul(element_bytes) {
        Some(bytes) if bytes <= MAX_ALLOCATION_BYTES => Ok(bytes),
        estimate => Err(CoreError::TooLarge(format!(
            "{what} would need {} ({count} x {element_bytes} bytes), more than the {} limit of one buffer",
            estimate.map_or_else(|| "more than 2^64 bytes".to_string(), human_bytes),
            human_bytes(MAX_ALLOCATION_BYTES)
        ))),
    }
}

/// `n` copies of `value` in memory that is written now, page by page.
///
/// `vec![0; n]` asks the allocator for zeroed memory, which Linux maps to its shared zero page: each page of it
/// is then made real by a fault on its first write, inside whatever loop writes it first (a map's first views,
/// at about a microsecond a page). A buffer that is kept to be written again and again (a map's layers, a
/// frame's working memory, an image drawn into every frame) is better written once where it is made.
pub fn filled<T: Clone>(value: T, n: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    // Seen by the optimiser as read, so that the allocation and the fill below are not merged into a request
    // for zeroed memory.
    std::hint::black_box(v.as_mut_ptr());
    v.resize(n, value);
    v
}

/// `bytes` as B, kB, MB, GB or TB (powers of 1024).
pub fn human_bytes(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < units.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", units[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The resident memory of this process in bytes (Linux's `/proc/self/statm`).
    #[cfg(target_os = "linux")]
    fn resident_bytes() -> u64 {
        let statm = std::fs::read_to_string("/proc/self/statm").expect("statm");
        let pages: u64 = statm
            .split_whitespace()
            .nth(1)
            .expect("resident")
            .parse()
            .expect("a number");
        pages * 4096
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn filled_memory_is_resident_where_zeroed_memory_is_not() {
        let n = 64 << 20;
        let before = resident_bytes();
        let zeroed = vec![0u8; n];
        let after_zeroed = resident_bytes();
        let filled = filled(0u8, n);
        let after_filled = resident_bytes();
        assert!(
            after_zeroed - before < (n / 4) as u64,
            "zeroed memory was resident"
        );
        assert!(
            after_filled - after_zeroed >= (n / 2) as u64,
            "filled memory was not resident"
        );
        assert!(filled.iter().all(|&b| b == 0) && filled.len() == n);
        drop(zeroed);
    }

    #[test]
    fn a_huge_camera_is_refused_with_its_estimate() {
        let message = check_allocation("a 32768 x 32768 depth image", 32768 * 32768, 8)
            .expect_err("too large")
            .to_string();
        assert!(message.contains("4.0 GiB limit"), "{message}");
        assert!(message.contains("depth image"), "{message}");
        assert!(check_allocation("x", u64::MAX, 2).is_err());
        assert_eq!(check_allocation("x", 640 * 480, 4).ok(), Some(1_228_800));
    }
}
