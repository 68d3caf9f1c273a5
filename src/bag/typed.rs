//! Typed CDR encoders for the message types falltool writes at rate (the wearable's IMU), so a
//! recording need not build a dynamic [`super::Value`] tree per message. Each writes the bytes
//! [`super::Encoder`] writes for the same message (tested against it).

/// A `sensor_msgs/msg/Imu` message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu<'a> {
    pub stamp_ns: i64,
    pub frame_id: &'a str,
    /// x, y, z, w.
    pub orientation: [f64; 4],
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: [f64; 3],
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: [f64; 3],
    pub linear_acceleration_covariance: [f64; 9],
}

/// XCDR1 little-endian, as rclcpp writes it: alignment counts from the byte after the
/// 4-byte encapsulation header.
struct Cdr<'b> {
    buf: &'b mut Vec<u8>,
}

impl Cdr<'_> {
    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64s(&mut self, values: &[f64]) {
        self.align(8);
        for v in values {
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
}

impl Imu<'_> {
    /// Serializes the message into `buf` (cleared first). `None` when the stamp's seconds do
    /// not fit `builtin_interfaces/Time` or the frame id holds a NUL.
    pub fn encode_into(&self, buf: &mut Vec<u8>) -> Option<()> {
        if self.frame_id.as_bytes().contains(&0) {
            return None;
        }
        let sec = i32::try_from(self.stamp_ns.div_euclid(1_000_000_000)).ok()?;
        let nanosec = self.stamp_ns.rem_euclid(1_000_000_000) as u32;
        buf.clear();
        buf.extend_from_slice(&[0, 1, 0, 0]);
        let mut w = Cdr { buf };
        w.i32(sec);
        w.u32(nanosec);
        w.string(self.frame_id);
        w.f64s(&self.orientation);
        w.f64s(&self.orientation_covariance);
        w.f64s(&self.angular_velocity);
        w.f64s(&self.angular_velocity_covariance);
        w.f64s(&self.linear_acceleration);
        w.f64s(&self.linear_acceleration_covariance);
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::msgdef::builtin_registry;
    use crate::bag::{Decoder, Encoder};

    #[test]
    fn imu_bytes_are_the_generic_encoders() {
        let enc = Encoder::new(builtin_registry(), "sensor_msgs/msg/Imu").unwrap();
        let dec = Decoder::new(builtin_registry(), "sensor_msgs/msg/Imu").unwrap();
        let mut buf = Vec::new();
        // Frame ids of every length modulo 8 shift the alignment of what follows.
        for (k, frame) in [
            "", "a", "ab", "imu", "imu_", "imu_l", "imu_li", "imu_lin", "imu_link",
        ]
        .iter()
        .enumerate()
        {
            let x = k as f64 * 0.37 - 1.0;
            let imu = Imu {
                stamp_ns: 1_767_225_600_000_000_000 + k as i64 * 5_000_123,
                frame_id: frame,
                orientation: [0.0, 0.0, x.sin(), x.cos()],
                orientation_covariance: std::array::from_fn(|i| if i == 0 { -1.0 } else { 0.0 }),
                angular_velocity: [x, -x, 2.0 * x],
                angular_velocity_covariance: std::array::from_fn(|i| i as f64 * x),
                linear_acceleration: [9.8 * x, 0.1, -9.8],
                linear_acceleration_covariance: [x; 9],
            };
            imu.encode_into(&mut buf).unwrap();
            let value = dec.decode(&buf).unwrap();
            assert_eq!(enc.encode(&value).unwrap(), buf, "frame id {frame:?}");
            let stamp = crate::bag::cdr::FieldPath::compile(&dec, "header.stamp").unwrap();
            assert_eq!(
                crate::bag::cdr::stamp_ns(stamp.get_one(&value).unwrap()),
                Some(imu.stamp_ns)
            );
        }
        let bad = Imu {
            frame_id: "a\0b",
            ..Imu {
                stamp_ns: 0,
                frame_id: "",
                orientation: [0.0; 4],
                orientation_covariance: [0.0; 9],
                angular_velocity: [0.0; 3],
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration: [0.0; 3],
                linear_acceleration_covariance: [0.0; 9],
            }
        };
        assert_eq!(bad.encode_into(&mut buf), None);
    }
}
