//! Worlds and poses shared by the benchmarks and `examples/workload.rs`.

use nalgebra::{Point2, Vector3};
use navfield::control::ControlParams;
use navfield::escape::EscapeParams;
use navfield::simulate::Scenario;
use navfield::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Obstacle counts of the scaling benchmarks.
#[allow(dead_code)]
pub const SCALING: [usize; 4] = [1, 3, 10, 30];

#[path = "../../tests/common/mod.rs"]
mod shared;
pub use shared::world;

pub fn scenario(w: World) -> Scenario {
    let g = w.goal.unwrap();
    Scenario::new(w, g, ControlParams::default(), EscapeParams::default()).unwrap()
}

/// `n` obstacles on a grid, alternating circles and rotated ellipses, in a rounded-square room;
/// the goal sits between the first four cells. λ_s grows with the count (1e8, then 1e30 from 10
/// obstacles: with 10 that gives the expected goal and 10 saddles); with 30 no λ_s tried keeps r̂
/// in the model world, so that world measures cost only.
pub fn grid_world(n: usize) -> World {
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let s = 1.6;
    let cx = |c: usize| (c as f64 - (cols - 1) as f64 / 2.0) * s;
    let cy = |r: usize| (r as f64 - (rows - 1) as f64 / 2.0) * s;
    let lambda_s = if n < 10 { 1e8 } else { 1e30 };
    let mut yaml = format!(
        "name: grid{n}\nnavigation: {{ kappa: 4.0, lambda_s: {lambda_s:e}, k_w: 0.1 }}\n\
         boundary: {{ shape: superellipse, center: [0.0, 0.0], semi_axes: [{:.3}, {:.3}], exponent: 4 }}\n\
         obstacles:\n",
        cx(cols - 1) + 1.5,
        cy(rows - 1) + 1.5
    );
    for k in 0..n {
        let (x, y) = (cx(k % cols), cy(k / cols));
        if k % 2 == 0 {
            yaml += &format!("  - {{ shape: circle, center: [{x:.3}, {y:.3}], radius: 0.3 }}\n");
        } else {
            yaml += &format!(
                "  - {{ shape: ellipse, center: [{x:.3}, {y:.3}], semi_axes: [0.4, 0.25], rotation: 0.6 }}\n"
            );
        }
    }
    yaml += &format!(
        "goal: [{:.3}, {:.3}, 0.0]\n",
        cx(0) + s / 2.0,
        cy(0) + s / 2.0
    );
    World::from_yaml(&yaml).unwrap()
}

/// `n` poses (x, y, heading error) uniform over the free space.
pub fn free_poses(w: &World, n: usize) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (lo, hi) = w.bounds();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = Point2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
        if w.is_free(&p) {
            out.push(Vector3::new(p.x, p.y, rng.random_range(-3.0..3.0)));
        }
    }
    out
}
