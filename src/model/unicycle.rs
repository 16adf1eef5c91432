//! The unicycle (eq 31): vector field and the exact arc under a held command.

use crate::State;
use nalgebra::Vector2;

/// The yaw of the rotation `w + x i + y j + z k` (about z, in the z-y-x Euler convention), in
/// `[-π, π]`: right for quaternions of any length (both atan2 arguments scale with |q|²); NaN
/// in a component gives NaN, the zero quaternion 0.
pub fn quaternion_yaw(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(w * w + x * x - y * y - z * z)
}

/// ż = B(z) u (eq 31).
#[inline]
pub fn velocity(z: &State, u: &Vector2<f64>) -> State {
    let (s, c) = z.z.sin_cos();
    State::new(u.x * c, u.x * s, u.y)
}

/// The state after holding `u` for `dt` from `z`: a circular arc (a segment when u2 = 0), exact.
#[inline]
pub fn arc(z: &State, u: &Vector2<f64>, dt: f64) -> State {
    let dth = u.y * dt;
    // sin(a)/a and (1 - cos a)/a, by series where a is small.
    let (sinc, cosc) = if dth.abs() < 1e-4 {
        let a2 = dth * dth;
        (
            1.0 - a2 / 6.0 + a2 * a2 / 120.0,
            dth / 2.0 - dth * a2 / 24.0,
        )
    } else {
        (dth.sin() / dth, (1.0 - dth.cos()) / dth)
    };
    let (s, c) = z.z.sin_cos();
    let d = u.x * dt;
    State::new(
        z.x + d * (sinc * c - cosc * s),
        z.y + d * (sinc * s + cosc * c),
        z.z + dth,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_matches_a_fine_euler_integration() {
        for (u, th0) in [
            ((0.7, 1.3), 0.4),
            ((-0.5, 1e-6), -2.0),
            ((0.3, 0.0), 1.0),
            ((0.0, -2.0), 0.0),
        ] {
            let u = Vector2::new(u.0, u.1);
            let z0 = State::new(1.0, -2.0, th0);
            let exact = arc(&z0, &u, 0.8);
            let n = 200_000;
            let mut z = z0;
            for _ in 0..n {
                // midpoint rule
                let mid = z + velocity(&z, &u) * (0.4 / n as f64);
                z += velocity(&mid, &u) * (0.8 / n as f64);
            }
            assert!((exact - z).norm() < 1e-9, "{u:?}: {}", (exact - z).norm());
        }
    }

    #[test]
    fn reversed_command_retraces_the_arc() {
        let z0 = State::new(0.3, 0.2, 0.9);
        let u = Vector2::new(0.8, -1.7);
        let back = arc(&arc(&z0, &u, 0.02), &(-u), 0.02);
        assert!((back - z0).norm() < 1e-15);
    }
}
