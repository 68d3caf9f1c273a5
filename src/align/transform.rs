//! Rigid transforms (translation + unit quaternion x, y, z, w), composed as tf2 does:
//! (A ∘ B)(p) = A(B(p)), so map→base_link = (map→odom) ∘ (odom→base_link).

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub translation: [f64; 3],
    /// x, y, z, w.
    pub rotation: [f64; 4],
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let p = quat_mul(
        quat_mul(q, [v[0], v[1], v[2], 0.0]),
        [-q[0], -q[1], -q[2], q[3]],
    );
    [p[0], p[1], p[2]]
}

fn normalise(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    if n > 0.0 {
        q.map(|c| c / n)
    } else {
        [0.0, 0.0, 0.0, 1.0]
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
    };

    pub fn new(translation: [f64; 3], rotation: [f64; 4]) -> Self {
        Self {
            translation,
            rotation: normalise(rotation),
        }
    }

    pub fn from_xyz_yaw(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        Self {
            translation: [x, y, z],
            rotation: [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()],
        }
    }

    /// self ∘ other.
    pub fn compose(&self, other: &Transform) -> Transform {
        let t = rotate(self.rotation, other.translation);
        Transform {
            translation: [
                self.translation[0] + t[0],
                self.translation[1] + t[1],
                self.translation[2] + t[2],
            ],
            rotation: normalise(quat_mul(self.rotation, other.rotation)),
        }
    }

    pub fn inverse(&self) -> Transform {
        let qi = [
            -self.rotation[0],
            -self.rotation[1],
            -self.rotation[2],
            self.rotation[3],
        ];
        let t = rotate(qi, self.translation);
        Transform {
            translation: [-t[0], -t[1], -t[2]],
            rotation: qi,
        }
    }

    /// Heading about z (tf2's getYaw / atan2 form), in radians.
    pub fn yaw(&self) -> f64 {
        let [x, y, z, w] = self.rotation;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }

    /// tf2 interpolation: translation lerp, rotation slerp (shortest arc), `f` in [0, 1].
    pub fn interpolate(&self, other: &Transform, f: f64) -> Transform {
        let lerp = |a: f64, b: f64| a + (b - a) * f;
        Transform {
            translation: [
                lerp(self.translation[0], other.translation[0]),
                lerp(self.translation[1], other.translation[1]),
                lerp(self.translation[2], other.translation[2]),
            ],
            rotation: slerp(self.rotation, other.rotation, f),
        }
    }
}

/// Spherical linear interpolation along the shorter arc (as tf2::Quaternion::slerp).
pub fn slerp(a: [f64; 4], b: [f64; 4], f: f64) -> [f64; 4] {
    let mut dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let mut b = b;
    if dot < 0.0 {
        b = b.map(|c| -c);
        dot = -dot;
    }
    if dot > 0.9995 {
        // Nearly parallel: normalised lerp avoids dividing by sin θ ≈ 0.
        let q = [0, 1, 2, 3].map(|k| a[k] + (b[k] - a[k]) * f);
        return normalise(q);
    }
    let theta = dot.clamp(-1.0, 1.0).acos();
    let s = theta.sin();
    let wa = ((1.0 - f) * theta).sin() / s;
    let wb = (f * theta).sin() / s;
    normalise([0, 1, 2, 3].map(|k| wa * a[k] + wb * b[k]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn compose_rotates_the_child_translation() {
        // map→odom: 1 m along x, rotated 90°; odom→base: 1 m along odom x.
        let map_odom = Transform::from_xyz_yaw(1.0, 0.0, 0.0, FRAC_PI_2);
        let odom_base = Transform::from_xyz_yaw(1.0, 0.0, 0.0, 0.0);
        let p = map_odom.compose(&odom_base);
        assert!((p.translation[0] - 1.0).abs() < 1e-12);
        assert!((p.translation[1] - 1.0).abs() < 1e-12);
        assert!((p.yaw() - FRAC_PI_2).abs() < 1e-12);
        let back = map_odom.inverse().compose(&p);
        assert!((back.translation[0] - 1.0).abs() < 1e-12);
        assert!(back.translation[1].abs() < 1e-12);
    }

    #[test]
    fn slerp_takes_the_short_way() {
        let a = Transform::from_xyz_yaw(0.0, 0.0, 0.0, 3.0);
        let b = Transform::from_xyz_yaw(0.0, 0.0, 0.0, -3.0);
        let m = a.interpolate(&b, 0.5);
        assert!((m.yaw().abs() - std::f64::consts::PI).abs() < 1e-9);
    }
}
