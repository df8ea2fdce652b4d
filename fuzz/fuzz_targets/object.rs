#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| relic::fuzz::object(data));
