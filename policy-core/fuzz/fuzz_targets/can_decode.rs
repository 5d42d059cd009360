//! Any id and payload: `can::Frame::decode` returns, and a frame it accepts encodes back to the
//! same id and the same 8 bytes (the decoder refuses reserved bits and out-of-range fields, so
//! nothing it accepts is lossy).
#![no_main]

use libfuzzer_sys::fuzz_target;
use policy_core::can::Frame;

fuzz_target!(|data: &[u8]| {
    let Some((id, payload)) = data.split_first_chunk::<2>() else {
        return;
    };
    let id = u16::from_le_bytes(*id) & 0x7FF;
    if let Ok(frame) = Frame::decode(id, payload) {
        assert_eq!(frame.id(), id);
        assert_eq!(&frame.encode()[..], payload);
    }
});
