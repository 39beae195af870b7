//! Hashes the dataset's choices are drawn from: stable across runs, machines and mounts.

/// FNV-1a of a name (64 bits): stable across runs, machines and versions, so that a clip's
/// split, shard and `eval --jitter` noise depend on its name alone.
pub fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// splitmix64's finalizer (Steele, Lea and Flood 2014): 64 well-mixed bits from any 64.
pub(crate) fn splitmix64_finish(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
