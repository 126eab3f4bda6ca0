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

#[cfg(test)]
mod tests {
    use super::StableHash;

    #[test]
    fn raw_bytes_give_the_published_fnv1a_64_vectors() {
        // Test vectors of the FNV reference (isthe.com/chongo/tech/comp/fnv): "" and "a".
        assert_eq!(StableHash::default().hex(), "cbf29ce484222325");
        let mut h = StableHash::default();
        h.bytes(b"a");
        assert_eq!(h.hex(), "af63dc4c8601ec8c");
    }

    #[test]
    fn fields_are_length_prefixed() {
        let of = |parts: &[&[u8]]| {
            let mut h = StableHash::default();
            parts.iter().for_each(|p| h.field(p));
            h.hex()
        };
        assert_ne!(of(&[b"ab", b"c"]), of(&[b"a", b"bc"]));
    }
}
