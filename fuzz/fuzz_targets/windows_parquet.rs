#![no_main]

libfuzzer_sys::fuzz_target!(
    |data: &[u8]| falltool::fuzzing::target("windows_parquet").unwrap()(data)
);
