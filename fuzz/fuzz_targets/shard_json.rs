//! Fuzz target: `atrs::inputs::shard_json` must return, never panic or hang, whatever the bytes.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = atrs::inputs::shard_json(data);
});
