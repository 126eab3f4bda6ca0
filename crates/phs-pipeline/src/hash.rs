//! The stable hash of the inputs a result depends on: the sweep's config hash
//! (`grid::config_hash`) and the tune's resume fingerprint (`tune::config_fingerprint`) are both 64-bit FNV-1a (the `fnv` crate), fixed by
//! its definition where the standard library's hasher may change between Rust releases. It is
//! not a cryptographic hash.

use std::hash::Hasher;

/// A 64-bit FNV-1a hash being fed.
#[derive(Default)]
pub struct StableHash(fnv::FnvHasher);

impl StableHash {
    /// Feeds one field, prefixed by its length (so `("ab", "c")` and `("a", "bc")` differ).
    pub fn field(&mut self, bytes: &[u8]) {
        self.0.write(&(bytes.len() as u64).to_le_bytes());
        self.0.write(bytes);
    }

    /// Feeds bytes as they are.
    pub fn bytes(&mut self, bytes: &[u8]) {
        self.0.write(bytes);
    }

    /// The hash as 16 lower-case hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0.finish())
    }
}
