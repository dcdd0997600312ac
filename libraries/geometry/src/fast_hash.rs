//! A multiplicative hasher for integer keys (voxel and cell keys). SipHash, the standard
//! default, guards against adversarial keys at several times the cost; keys here come from
//! coordinates, and a hash map lookup per pixel made it a measurable share of back-projection.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

#[derive(Clone, Copy, Debug, Default)]
pub struct IntHasher(u64);

const MULTIPLIER: u64 = 0x9E37_79B9_7F4A_7C15;

impl Hasher for IntHasher {
    fn finish(&self) -> u64 {
        // A multiply leaves its low bits depending on the key's low bits only (one axis of a
        // packed voxel key); hashbrown takes buckets from the low bits and tags from the high
        // ones, so every bit must depend on every key bit: MurmurHash3's 64-bit finaliser.
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 33;
        h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
        h ^ (h >> 33)
    }

    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (self.0.rotate_left(5) ^ value).wrapping_mul(MULTIPLIER);
    }

    fn write_u32(&mut self, value: u32) {
        self.write_u64(value as u64);
    }

    fn write_usize(&mut self, value: usize) {
        self.write_u64(value as u64);
    }
}

/// A `HashMap` keyed by integers, hashed with [`IntHasher`].
pub type IntMap<K, V> = HashMap<K, V, BuildHasherDefault<IntHasher>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_keys_hash_apart() {
        let hash = |v: u64| {
            let mut h = IntHasher::default();
            h.write_u64(v);
            h.finish()
        };
        assert_ne!(hash(1), hash(2));
        assert_ne!(hash(1) & 0xff, hash(2) & 0xff);
        // Keys differing only in their high bits (the x of a packed voxel key) still differ
        // in the low bits that pick a bucket.
        let low: std::collections::HashSet<u64> =
            (0..64u64).map(|x| hash(x << 42) & 0xfff).collect();
        assert!(low.len() > 56, "{}", low.len());
        let mut map: IntMap<u64, u32> = IntMap::default();
        for key in 0..1000u64 {
            map.insert(key << 21, key as u32);
        }
        assert_eq!(map.len(), 1000);
        assert_eq!(map[&(7 << 21)], 7);
    }
}
