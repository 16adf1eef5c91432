//! Properties on random free poses of the Case 2 world.

use nalgebra::{Point2, Vector3};
use navfield::control::{feedback, ControlParams, Saturation};
use navfield::escape::EscapeParams;
use navfield::navigation::NavigationFunction;
use navfield::simulate::{simulate, Mode, Scenario, SimOptions};
use navfield::world::World;
use navfield::State;
use proptest::prelude::*;
use std::sync::OnceLock;

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| World::from_yaml(include_str!("../config/worlds/case2.yaml")).unwrap())
}

fn scenario() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| {
        Scenario::new(
            world().clone(),
            State::new(0.3, -1.0, 0.7),
            ControlParams::default(),
            EscapeParams::default(),
        )
        .unwrap()
    })
}

/// Poses in free space, at least 1 mm from any surface.
fn free_pose() -> impl Strategy<Value = State> {
    (-4.9..4.9f64, -4.9..4.9f64, -3.1..3.1f64)
        .prop_map(|(x, y, th)| State::new(x, y, th))
        .prop_filter("in free space", |z| {
            world().clearance(&Point2::new(z.x, z.y)) > 1e-3
        })
}

/// Fourth-order central differences of the plain f64 evaluation.
fn fd_gradient(nf: &NavigationFunction, q: &Vector3<f64>, h: f64) -> Vector3<f64> {
    Vector3::from_fn(|k, _| {
        let at = |s: f64| {
            let mut p = *q;
            p[k] += s * h;
            nf.v(&p)
        };
        (at(-2.0) - 8.0 * at(-1.0) + 8.0 * at(1.0) - at(2.0)) / (12.0 * h)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn gradient_and_hessian_match_finite_differences(z in free_pose()) {
        let nf = &scenario().nf;
        let q = Vector3::new(z.x, z.y, z.z);
        let (v, g, p) = nf.v_hessian(&q);
        let (v2, g2) = nf.v_gradient(&q);
        prop_assert_eq!(v, v2);
        prop_assert!((g - g2).norm() <= 1e-12 * (1.0 + g.norm()));
        let fd = fd_gradient(nf, &q, 1e-5);
        prop_assert!((fd - g).norm() <= 1e-6 * (1.0 + g.norm()), "grad {g} fd {fd}");
        prop_assert!((p - p.transpose()).norm() <= 1e-9 * (1.0 + p.norm()));
        for k in 0..3 {
            let h = 1e-6;
            let mut a = q;
            let mut b = q;
            a[k] += h;
            b[k] -= h;
            let col = (nf.v_gradient(&a).1 - nf.v_gradient(&b).1) / (2.0 * h);
            prop_assert!((col - p.column(k)).norm() <= 1e-4 * (1.0 + p.norm()), "k={} {} vs {}", k, col, p.column(k));
        }
    }

    #[test]
    fn u_obeys_its_bound(z in free_pose(), th_ref in -3.0..3.0f64) {
        let nf = &scenario().nf;
        let mut c = ControlParams::default();
        let fb = feedback(&c, nf, &z, th_ref);
        prop_assert!(fb.u.norm() < c.k_l, "eq 51: {}", fb.u.norm());
        c.saturation = Saturation::Normalized;
        let fb = feedback(&c, nf, &z, th_ref);
        prop_assert!(fb.u.norm() <= c.k1 * (1.0 + 1e-12), "eq 59: {}", fb.u.norm());
        // The law descends V: V̇ = ∇Vᵀ B u = -α k ‖Bᵀ∇V‖² <= 0 (eqs 15, 55).
        let (s, co) = z.z.sin_cos();
        let vdot = fb.grad.x * co * fb.u.x + fb.grad.y * s * fb.u.x + fb.grad.z * fb.u.y;
        prop_assert!(vdot <= 1e-15, "V̇ = {}", vdot);
    }

    #[test]
    fn v_tilde_decreases_along_short_runs(z in free_pose()) {
        let opts = SimOptions { mode: Mode::Adaptive(Default::default()), t_max: 0.5, ..SimOptions::default() };
        let (r, _) = simulate(scenario(), &z, &opts);
        prop_assert_eq!(r.v_tilde_increases, 0, "{:?}", r);
        prop_assert!(!r.collided);
    }
}
