//! Benchmark harness: `decode BAG REPEAT` (messages/s through falltool's reader and dynamic CDR
//! decoder) and `dtw N WINDOW|full distance|path` (falltool's DTW on two seeded series).

#[allow(dead_code)]
#[path = "../../../../src/align/mod.rs"]
mod align;
#[allow(dead_code, unused_imports)]
#[path = "../../../../src/bag/mod.rs"]
mod bag;
/// The one format module the bag reader writes through (bag-to-fingerprint's table).
#[allow(dead_code)]
#[path = "../../../../src/formats"]
mod formats {
    pub mod fingerprint;
}

use std::collections::BTreeMap;
use std::time::Instant;

fn series(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|i| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
            (i as f64 * 0.01).sin() + noise
        })
        .collect()
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("decode") => {
            let b = bag::Bag::open(std::path::Path::new(&args[2]))?;
            let repeat: usize = args.get(3).map_or(Ok(1), |s| s.parse())?;
            let mut decoders = BTreeMap::new();
            for t in &b.topics {
                decoders.insert(t.name.clone(), b.decoder(&t.name)?.0);
            }
            let names: Vec<&str> = b.topics.iter().map(|t| t.name.as_str()).collect();
            let start = Instant::now();
            let mut n = 0usize;
            let mut checksum = 0usize;
            for _ in 0..repeat {
                b.for_each_message::<bag::BagError>(&names, |m| {
                    let v = decoders[m.topic].decode(m.data)?;
                    if let bag::Value::Struct(f) = v {
                        checksum += f.len();
                    }
                    n += 1;
                    Ok(())
                })?;
            }
            let s = start.elapsed().as_secs_f64();
            println!(
                "{{\"tool\": \"falltool\", \"bag\": \"{}\", \"messages\": {n}, \"seconds\": {s:.4}, \"messages_per_s\": {:.0}, \"checksum\": {checksum}}}",
                args[2],
                n as f64 / s
            );
        }
        Some("dtw") => {
            let n: usize = args[2].parse()?;
            let window = match args[3].as_str() {
                "full" => None,
                w => Some(w.parse()?),
            };
            let (a, b) = (series(n, 1), series(n, 2));
            let start = Instant::now();
            let d = if args[4] == "path" {
                let r = align::dtw::warping_path(&a, &b, window, u64::MAX)?;
                println!("path length {}", r.path.len());
                r.distance
            } else {
                align::dtw::distance(&a, &b, window)?
            };
            println!(
                "{{\"tool\": \"falltool\", \"n\": {n}, \"window\": \"{}\", \"mode\": \"{}\", \"seconds\": {:.4}, \"distance\": {d}}}",
                args[3],
                args[4],
                start.elapsed().as_secs_f64()
            );
        }
        _ => anyhow::bail!("usage: decode BAG [REPEAT] | dtw N WINDOW|full distance|path"),
    }
    Ok(())
}
