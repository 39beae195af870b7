//! Any bytes: the reader returns a value or an error, never panics; whatever it accepts
//! writes back to text that reads to the same value.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_io::Bvh;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(bvh) = Bvh::from_bytes(bytes) {
        let again = Bvh::parse(&bvh.to_text()).expect("written text must read back");
        assert_eq!(again, bvh);
    }
});
