#![no_main]

libfuzzer_sys::fuzz_target!(
    |data: &[u8]| falltool::fuzzing::target("detector_model").unwrap()(data)
);
