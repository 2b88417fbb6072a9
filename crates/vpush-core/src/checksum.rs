//! CRC-32 (IEEE) of byte streams: what a shard or a checkpoint generation records of its bytes, so a torn,
//! mixed or edited file is refused instead of read.

/// The CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// A running CRC-32 over bytes fed in pieces.
#[derive(Clone, Default)]
pub struct Crc32(crc32fast::Hasher);

impl Crc32 {
    /// A checksum of nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The checksum of everything added.
    pub fn value(&self) -> u32 {
        self.0.clone().finalize()
    }
}

/// The CRC-32 of a whole file, streamed.
pub fn crc32_of_file(path: &std::path::Path) -> Result<u32, crate::CoreError> {
    use std::io::Read;
    let mut file = std::fs::File::open(path).map_err(|e| crate::CoreError::io(path, e))?;
    let mut crc = Crc32::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let n = file
            .read(&mut buffer)
            .map_err(|e| crate::CoreError::io(path, e))?;
        if n == 0 {
            return Ok(crc.value());
        }
        crc.update(&buffer[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The CRC-32/ISO-HDLC check value of "123456789".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        let mut running = Crc32::new();
        running.update(b"1234");
        running.update(b"56789");
        assert_eq!(running.value(), 0xCBF4_3926);
    }
}
