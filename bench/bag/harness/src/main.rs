//! Benchmark harness: `decode BAG REPEAT` (messages/s through falltool's reader and dynamic CDR
//! decoder), `write N mcap|mcap-lz4|mcap-none|sqlite3 OUT` (N sensor_msgs/Imu messages encoded to CDR and written
//! to a rosbag2 folder) and `dtw N WINDOW|full distance|path` (falltool's DTW on two seeded
//! series).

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
        Some("write") => {
            let n: usize = args[2].parse()?;
            let (storage, compression) = match args[3].as_str() {
                "mcap" => (bag::Storage::Mcap, bag::ChunkCompression::Zstd),
                "mcap-lz4" => (bag::Storage::Mcap, bag::ChunkCompression::Lz4),
                "mcap-none" => (bag::Storage::Mcap, bag::ChunkCompression::None),
                "sqlite3" => (bag::Storage::Sqlite3, bag::ChunkCompression::None),
                s => anyhow::bail!("storage {s}: mcap, mcap-lz4, mcap-none or sqlite3"),
            };
            let out = std::path::Path::new(&args[4]);
            let registry = bag::msgdef::builtin_registry();
            let encoder = bag::Encoder::new(registry.clone(), "sensor_msgs/msg/Imu")?;
            let decoder = bag::Decoder::new(registry.clone(), "sensor_msgs/msg/Imu")?;
            let start = Instant::now();
            let mut w = bag::BagWriter::create(out, storage, compression, registry)?;
            let topic = w.add_topic(bag::TopicSpec {
                name: "/imu".into(),
                type_name: "sensor_msgs/msg/Imu".into(),
                latched: false,
            })?;
            // The typed encoder falltool's recordings use for the IMU (bag::typed), checked
            // against the generic one (`Encoder`) on the first message.
            let mut buf = Vec::new();
            for i in 0..n {
                let t_ns = 1_700_000_000_000_000_000 + i as i64 * 5_000_000;
                let k = (i % 100) as f64 * 0.01;
                let imu = bag::typed::Imu {
                    stamp_ns: t_ns,
                    frame_id: "imu_link",
                    orientation: [0.0, 0.0, 0.0, 1.0],
                    orientation_covariance: [0.0; 9],
                    angular_velocity: [k, -k, 9.81 + k],
                    angular_velocity_covariance: [0.0; 9],
                    linear_acceleration: [-k, k, 9.81 - k],
                    linear_acceleration_covariance: [0.0; 9],
                };
                imu.encode_into(&mut buf)
                    .ok_or_else(|| anyhow::anyhow!("message {i} cannot be encoded"))?;
                if i == 0 {
                    let generic = encoder.encode(&decoder.decode(&buf)?)?;
                    anyhow::ensure!(generic == buf, "the typed IMU encoder differs");
                }
                w.write(topic, t_ns, &buf)?;
            }
            w.finish()?;
            let s = start.elapsed().as_secs_f64();
            println!(
                "{{\"tool\": \"falltool\", \"write\": \"{}\", \"messages\": {n}, \"seconds\": {s:.4}, \"messages_per_s\": {:.0}}}",
                args[3],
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
        _ => anyhow::bail!(
            "usage: decode BAG [REPEAT] | write N mcap|sqlite3 OUT | dtw N WINDOW|full distance|path"
        ),
    }
    Ok(())
}
