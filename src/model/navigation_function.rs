//! The navigation function V_n (eqs 36-39) and the potential V with the heading term (eqs 40-41).

use crate::model::obstacle::{abs_pow, root, StarObstacle};
use crate::model::world::{NavigationParams, World, WorldError};
use crate::Scalar;
use nalgebra::{Matrix2, Matrix3, Point2, SVector, Vector2, Vector3, U2, U3};
use num_dual::{gradient, hessian, Derivative, DualVec};

/// Worlds with at most this many obstacles (boundary included) keep O_i(r) on the stack.
const STACK_OBSTACLES: usize = 8;

/// V for one goal position. Arguments are `q = (x, y, e)`: world position and heading error.
#[derive(Debug, Clone)]
pub struct NavigationFunction {
    obstacles: Vec<StarObstacle>,
    params: NavigationParams,
    goal: Point2<f64>,
}

impl NavigationFunction {
    /// Builds V for `goal`, refusing a goal that is not free or lies in a model disk.
    pub fn new(world: &World, goal: Point2<f64>) -> Result<Self, WorldError> {
        Self::with_params(world, goal, world.nav)
    }

    /// As [`new`](Self::new), with other navigation-function parameters.
    pub fn with_params(
        world: &World,
        goal: Point2<f64>,
        params: NavigationParams,
    ) -> Result<Self, WorldError> {
        world.check_pose("goal", &Vector3::new(goal.x, goal.y, 0.0))?;
        for o in &world.obstacles {
            // r̂(goal) = goal, so the goal must be free in the model sphere world too.
            if o.model_value(goal.x, goal.y) <= 0.0 {
                return Err(WorldError::invalid(
                    "goal",
                    [goal.x, goal.y],
                    format!(
                        "lies in the model disk of {} (disk_center {:?}, disk_radius {}); move the disk or the goal",
                        o.name,
                        [o.disk_center.x, o.disk_center.y],
                        o.disk_radius
                    ),
                ));
            }
        }
        Ok(NavigationFunction {
            obstacles: world.obstacles.clone(),
            params,
            goal,
        })
    }

    /// The goal position, m: the minimum of V_n, where V_n = 0.
    pub fn goal(&self) -> Point2<f64> {
        self.goal
    }

    /// κ, λ_s and k_w in use (κ as raised for this goal, if it was).
    pub fn params(&self) -> &NavigationParams {
        &self.params
    }

    /// O_0 (the boundary) then O_1..O_M, inflated, as V uses them.
    pub fn obstacles(&self) -> &[StarObstacle] {
        &self.obstacles
    }

    /// The model point r̂ (eq 37) with s_i of eq 38, in world coordinates, and Π_i O_i(r).
    #[inline]
    fn model_point<D: Scalar>(&self, x: D, y: D) -> (D, D) {
        let rx = x - self.goal.x;
        let ry = y - self.goal.y;
        let d2 = rx * rx + ry * ry;
        // O_i(r), each once: on the stack for small worlds.
        let mut stack = [D::zero(); STACK_OBSTACLES];
        let mut heap = Vec::new();
        let values = if self.obstacles.len() <= STACK_OBSTACLES {
            &mut stack[..self.obstacles.len()]
        } else {
            heap.resize(self.obstacles.len(), D::zero());
            &mut heap[..]
        };
        let mut prod = D::one();
        for (v, o) in values.iter_mut().zip(&self.obstacles) {
            *v = o.value(x, y);
            prod *= *v;
        }
        // eq 38 times O_i/O_i: s_i = |r|² Π_j O_j / (|r|² Π_j O_j + λ_s O_i²), the same where O_i ≠ 0.
        let num = d2 * prod;
        let (mut sum_s, mut ax, mut ay) = (D::zero(), D::zero(), D::zero());
        for (&oi, o) in values.iter().zip(&self.obstacles) {
            let s = num / (num + oi * oi * self.params.lambda_s);
            let (tx, ty) = o.to_disk(x, y, oi);
            sum_s += s;
            ax += s * tx;
            ay += s * ty;
        }
        let keep = D::one() - sum_s;
        (keep * x + ax, keep * y + ay)
    }

    /// V(x, y, e) of eq 40 (V_n of eq 36 when e = 0), generic over dual numbers.
    #[inline]
    pub fn eval<D: Scalar>(&self, x: D, y: D, e: D) -> D {
        self.eval_lifted(x, y, e, |h| h)
    }

    /// [`eval`](Self::eval) with r̂ computed in `P` and lifted into `D`: r̂ does not depend
    /// on e, so its derivatives need not carry one.
    #[inline]
    fn eval_lifted<P: Scalar, D: Scalar>(&self, x: P, y: P, e: D, lift: impl Fn(P) -> D) -> D {
        let (hx, hy) = self.model_point(x, y);
        let (hx, hy) = (lift(hx), lift(hy));
        let dx = hx - self.goal.x;
        let dy = hy - self.goal.y;
        let n2 = dx * dx + dy * dy;
        let mut prod_hat = D::one();
        for o in &self.obstacles {
            prod_hat *= o.model_value(hx, hy);
        }
        let k_w = self.params.k_w;
        let w = (n2 + k_w).recip() * k_w;
        let a = n2 + w * e * e;
        let kappa = self.params.kappa;
        a / root(abs_pow(a, kappa) + prod_hat, kappa)
    }

    /// V_n(r) (eq 36).
    pub fn vn(&self, r: &Point2<f64>) -> f64 {
        self.eval(r.x, r.y, 0.0)
    }

    /// V_n, its gradient and Hessian, exact.
    pub fn vn_hessian(&self, r: &Point2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        hessian(
            |v: SVector<_, 2>| self.eval(v[0], v[1], v[0] * 0.0),
            &Vector2::new(r.x, r.y),
        )
    }

    /// V_n and its gradient, exact.
    pub fn vn_gradient(&self, r: &Point2<f64>) -> (f64, Vector2<f64>) {
        gradient(
            |v: SVector<_, 2>| self.eval(v[0], v[1], v[0] * 0.0),
            &Vector2::new(r.x, r.y),
        )
    }

    /// V(q), q = (x, y, e).
    pub fn v(&self, q: &Vector3<f64>) -> f64 {
        self.eval(q.x, q.y, q.z)
    }

    /// V(q) and ∇V, exact.
    #[inline(never)]
    pub fn v_gradient(&self, q: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let seed = |re: f64, d: Vector2<f64>| DualVec::<f64, U2>::new(re, Derivative::some(d));
        let e = DualVec::<f64, U3>::new(q.z, Derivative::some(Vector3::z()));
        let lift = |h: DualVec<f64, U2>| {
            let d = h.eps.0.map(|d| Vector3::new(d[0], d[1], 0.0));
            DualVec::new(h.re, Derivative::new(d))
        };
        let v = self.eval_lifted(seed(q.x, Vector2::x()), seed(q.y, Vector2::y()), e, lift);
        (v.re, v.eps.0.unwrap_or_else(Vector3::zeros))
    }

    /// V(q), ∇V and the Hessian P (Sect. 2.2), exact.
    pub fn v_hessian(&self, q: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        hessian(|v: SVector<_, 3>| self.eval(v[0], v[1], v[2]), q)
    }

    /// Whether the star-to-sphere map is valid at `r`: min_i Ô_i(r̂) and det ∂r̂/∂r.
    pub fn model_validity(&self, r: &Point2<f64>) -> (f64, f64) {
        let jac = num_dual::jacobian(
            |v: SVector<_, 2>| {
                let (hx, hy) = self.model_point(v[0], v[1]);
                SVector::from([hx, hy])
            },
            &Vector2::new(r.x, r.y),
        );
        let (rh, j): (Vector2<f64>, Matrix2<f64>) = jac;
        let min_o = self
            .obstacles
            .iter()
            .map(|o| o.model_value(rh.x, rh.y))
            .fold(f64::INFINITY, f64::min);
        (min_o, j.determinant())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case1() -> World {
        World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap()
    }

    #[test]
    fn vn_is_zero_at_the_goal_and_below_one_in_free_space() {
        let w = case1();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        assert_eq!(nf.vn(&Point2::origin()), 0.0);
        for p in [[-3.85, 0.0], [2.0, 2.0], [-1.5, 1.3], [4.0, -4.0]] {
            let v = nf.vn(&Point2::new(p[0], p[1]));
            assert!(v > 0.0 && v < 1.0, "{p:?}: {v}");
        }
    }

    #[test]
    fn gradient_matches_central_differences() {
        // An independent check of the dual-number gradient: finite differences of the f64 path.
        let w = case1();
        let nf = NavigationFunction::new(&w, Point2::new(0.5, -1.0)).unwrap();
        let q = Vector3::new(-3.0, 1.2, 0.4);
        let (_, g) = nf.v_gradient(&q);
        let h = 1e-6;
        for k in 0..3 {
            let mut a = q;
            let mut b = q;
            a[k] += h;
            b[k] -= h;
            let fd = (nf.v(&a) - nf.v(&b)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-7 * (1.0 + g[k].abs()),
                "k={k}: {fd} vs {}",
                g[k]
            );
        }
    }
}
