//! Every decoder that reads bytes from the network or a file: the transport framing, the
//! codec's envelope peek, and the decoding (with consistency checks) of every message type.
//! None may panic or allocate what a header merely claims; errors are fine.
#![no_main]

use core3d_api::{
    codec, EmbeddedMasks, Frame, FramedSegments, MaskSet, ObjectMap, Query, QueryAnswer,
    Segments3D,
};
use core3d_wire as wire;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let _ = wire::decode_credit(bytes);
    let payload = match wire::decode_frame(bytes) {
        Ok(wire::Frame::Data { payload, .. }) => payload,
        _ => bytes,
    };
    let _ = codec::peek(payload);
    let _ = codec::decode::<Frame>(payload);
    let _ = codec::decode::<MaskSet>(payload);
    let _ = codec::decode::<EmbeddedMasks>(payload);
    let _ = codec::decode::<Segments3D>(payload);
    let _ = codec::decode::<FramedSegments>(payload);
    let _ = codec::decode::<ObjectMap>(payload);
    let _ = codec::decode::<Query>(payload);
    let _ = codec::decode::<QueryAnswer>(payload);
});
