//! Fuzz target: `atrs::inputs::campaign_json` must return, never panic or hang, whatever the bytes.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = atrs::inputs::campaign_json(data);
});
