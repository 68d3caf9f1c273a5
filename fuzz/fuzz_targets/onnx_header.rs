#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| falltool::fuzzing::target("onnx_header").unwrap()(data));
