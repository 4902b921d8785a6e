//! Fuzz target: `atrs::inputs::image_file` must return, never panic or hang, whatever the bytes.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = atrs::inputs::image_file(data);
});
