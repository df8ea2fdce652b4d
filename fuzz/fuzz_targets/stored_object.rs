#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| relic::fuzz::stored_object(data));
