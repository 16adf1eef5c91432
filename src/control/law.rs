//! The time-invariant control law (eqs 42-43) and its path-preserving saturations (eqs 51, 59).

use crate::model::navigation_function::NavigationFunction;
use crate::State;
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// How the magnitude of u is limited; none of them changes the path (the system is driftless).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Saturation {
    /// Eq 42 as it stands.
    None,
    /// Eq 51: ‖u‖ < k_L.
    Bounded,
    /// Eq 59: ‖u‖ = k1 tanh(‖z‖²/k2), z measured from the goal pose (position offset and
    /// heading error).
    Normalized,
}

/// Gains of the control law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    /// α of eq 42.
    pub alpha: f64,
    /// β of eq 10; the paper needs β > 4α for u → 0 at the goal.
    pub beta: f64,
    /// ε_g of eq 43.
    pub eps_g: f64,
    /// How ‖u‖ is limited: eq 42 as it stands, eq 51 or eq 59.
    pub saturation: Saturation,
    /// k_L of eq 51.
    pub k_l: f64,
    /// k1 of eq 59.
    pub k1: f64,
    /// k2 of eq 59.
    pub k2: f64,
}

impl Default for ControlParams {
    /// The paper's values (Sect. 3.4); k1, k2 are not given there.
    fn default() -> Self {
        ControlParams {
            alpha: 10.0,
            beta: 50.0,
            eps_g: 1e-6,
            saturation: Saturation::Bounded,
            k_l: 1.0,
            k1: 0.5,
            k2: 0.1,
        }
    }
}

/// One evaluation of the law at a state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Feedback {
    /// u = (u1, u2): forward speed (m/s) and turn rate (rad/s).
    pub u: Vector2<f64>,
    /// Ṽ at the state (eq 53).
    pub v: f64,
    /// ∇Ṽ with respect to z = (z1, z2, θ).
    pub grad: Vector3<f64>,
    /// g = ‖Bᵀ∇Ṽ‖ (eq 12).
    pub g: f64,
    /// β̂ (eq 10).
    pub beta_hat: f64,
}

/// u of eq 42 with h of eq 43, saturated per `params`, for heading reference `theta_ref`
/// (goal heading plus θ_d); `z.z` is the continuous heading.
pub fn feedback(
    params: &ControlParams,
    nf: &NavigationFunction,
    z: &State,
    theta_ref: f64,
) -> Feedback {
    let e = z.z - theta_ref;
    let (v, grad) = nf.v_gradient(&Vector3::new(z.x, z.y, e));
    let (s, c) = z.z.sin_cos();
    // Bᵀ∇V (eq 31) and (ad_b1 b2)ᵀ∇V (eq 32).
    let bt = Vector2::new(c * grad.x + s * grad.y, grad.z);
    let ad = s * grad.x - c * grad.y;
    let g = bt.norm();
    let h = g * g + params.eps_g * v * g.sqrt();
    // (1/h) Bᵀ∇V = 0 on the set H (Sect. 2.2).
    let beta_hat = if h > 0.0 { -params.beta * ad / h } else { 0.0 };
    // (αI + β̂J) Bᵀ∇V with J = [[0, 1], [-1, 0]].
    let m = Vector2::new(
        params.alpha * bt.x + beta_hat * bt.y,
        -beta_hat * bt.x + params.alpha * bt.y,
    );
    let u = match params.saturation {
        Saturation::None => -m,
        Saturation::Bounded => -m * (params.k_l / (1.0 + m.norm())),
        Saturation::Normalized => {
            let n = m.norm();
            if n > 0.0 {
                let dz2 = (z.x - nf.goal().x).powi(2) + (z.y - nf.goal().y).powi(2) + e * e;
                -m * (params.k1 * (dz2 / params.k2).tanh() / n)
            } else {
                Vector2::zeros()
            }
        }
    };
    Feedback {
        u,
        v,
        grad,
        g,
        beta_hat,
    }
}

/// Wraps an angle into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let w = a.rem_euclid(2.0 * pi);
    if w > pi {
        w - 2.0 * pi
    } else {
        w
    }
}

/// The goal heading taken continuously from `theta_now`: the heading error starts in (-π, π].
pub fn unwrap_goal_heading(theta_goal: f64, theta_now: f64) -> f64 {
    theta_now - wrap_angle(theta_now - theta_goal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_into_minus_pi_pi() {
        let pi = std::f64::consts::PI;
        assert_eq!(wrap_angle(pi), pi);
        assert_eq!(wrap_angle(-pi), pi);
        assert!((wrap_angle(3.0 * pi / 2.0) + pi / 2.0).abs() < 1e-12);
        assert!((unwrap_goal_heading(0.1, 6.2) - (0.1 + 2.0 * pi)).abs() < 1e-12);
    }
}
