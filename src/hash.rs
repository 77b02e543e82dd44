//! FNV-1a 64-bit: the stable hash of pack caches, run markers, calibration files and checkpoints
//! (the same on every platform and in every run, unlike the standard library's hasher).

/// An FNV-1a 64-bit hash being fed.
#[derive(Debug, Clone, Copy)]
pub struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf29ce484222325)
    }
}

impl Fnv {
    pub fn eat(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// The FNV-1a 64-bit hash of `bytes` as 16 hex digits.
pub fn fnv_hex(bytes: &[u8]) -> String {
    let mut h = Fnv::default();
    h.eat(bytes);
    h.hex()
}

#[cfg(test)]
mod tests {
    /// The published FNV-1a 64-bit test vectors (Fowler, Noll and Vo): "" and "a".
    #[test]
    fn known_vectors() {
        assert_eq!(super::fnv_hex(b""), "cbf29ce484222325");
        assert_eq!(super::fnv_hex(b"a"), "af63dc4c8601ec8c");
    }
}
