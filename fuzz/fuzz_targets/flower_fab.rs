#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| falltool::fuzzing::target("flower_fab").unwrap()(data));
