#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| tinyrl_fuzz::fuzz_weights_file(data));
