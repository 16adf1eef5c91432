//! The sampled loop's recovery from a stall: turn in place, drive straight, turn in place.
//!
//! Where no held arc of the law lowers Ṽ (a narrow valley of V_n, or near the set H of
//! Sect. 2.2, where the continuous law turns faster than any sample follows), the watchdog of
//! [`SampledController`](crate::control::sampled::SampledController) plans a [`Manoeuvre`]
//! instead: three pieces, each a unicycle arc that a held command performs exactly at any rate,
//! chosen so that Ṽ at the end is below Ṽ at the start (and below a nearby saddle's value).
//! Such a manoeuvre exists wherever ∇Ṽ ≠ 0: turning to the direction of −∇_r Ṽ, driving a short
//! way and turning back lowers Ṽ to first order; at a saddle, driving along its unstable axis
//! lowers it to second order. Its duration is bounded: the first turn is at most π/2 (the
//! robot drives forwards or backwards, whichever needs less turning), the last at most
//! [`LAST_TURN`], the drive at most [`SampledParams::manoeuvre_reach`], at the speed bound k_L
//! of eq 51 or the base's speed limits ([`Limits::top_speed`]), whichever is lower.
//!
//! Each sample steers towards the piece's target from the pose it is given (odometry), so a
//! manoeuvre tolerates small errors; Ṽ may rise during it, only its end is planned lower.

use crate::control::limits::Limits;
use crate::control::sampled::SampledParams;
use crate::model::navigation_function::NavigationFunction;
use crate::model::world::World;
use crate::State;
use nalgebra::{Point2, Vector2, Vector3};
use std::f64::consts::PI;

/// Directions of the straight piece searched, evenly around the circle.
pub const DIRECTIONS: usize = 72;
/// Lengths of the straight piece searched: the reach halved this many times.
pub const LENGTHS: usize = 12;
/// Spacing of the points at which the straight piece is checked for clearance, m.
pub const CLEARANCE_STEP: f64 = 0.01;
/// Largest last turn, rad: to the goal heading from within one turn of it.
pub const LAST_TURN: f64 = 2.0 * PI;
/// A piece is done when what remains of it is below this (rad or m).
const DONE: f64 = 1e-9;

/// One piece of a manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// Turn in place to this (continuous) heading.
    Turn(f64),
    /// Drive straight, at the heading of the previous turn, to this position.
    Drive(Point2<f64>),
}

/// A planned stall recovery: its pieces, in order, and Ṽ planned at its end.
#[derive(Debug, Clone, PartialEq)]
pub struct Manoeuvre {
    /// The pieces not yet done, first first.
    pub pieces: Vec<Piece>,
    /// Ṽ where the manoeuvre started.
    pub v_start: f64,
    /// Ṽ planned at its end.
    pub v_end: f64,
    /// How long it takes at the top speeds, s (each sample's rounding and the acceleration
    /// ramps aside).
    pub duration: f64,
    /// Time spent on it so far, s.
    pub elapsed: f64,
    /// The sign of what remained of the current piece when it began.
    piece_sign: Option<f64>,
}

/// A manoeuvre is given up after this many times its planned duration (plus a second): with
/// noisy odometry or a base that lags, a piece may take longer, but never without bound.
pub const OVERTIME: f64 = 2.0;

/// Ṽ at position `r` and continuous heading `theta`, for goal heading `goal_heading` (eq 40).
pub fn v_tilde(nf: &NavigationFunction, r: &Point2<f64>, theta: f64, goal_heading: f64) -> f64 {
    nf.v(&Vector3::new(r.x, r.y, theta - goal_heading))
}

/// How far the robot can drive from `r` along `dir` (up to `reach`) staying in the free space,
/// checked every [`CLEARANCE_STEP`].
fn free_reach(world: &World, r: &Point2<f64>, dir: &Vector2<f64>, reach: f64) -> f64 {
    let n = (reach / CLEARANCE_STEP).ceil() as usize;
    (1..=n)
        .map(|k| (k as f64 * CLEARANCE_STEP).min(reach))
        .take_while(|d| world.is_free(&(r + dir * *d)))
        .last()
        .unwrap_or(0.0)
}

impl Manoeuvre {
    /// The manoeuvre from `z` whose end has the least Ṽ, if that is below `bound` (Ṽ at `z`, or a
    /// nearby saddle's value if lower); `None` if no searched manoeuvre gets there. Its
    /// duration is at the top speeds `speed` (v, ω) ([`Limits::top_speed`]); its drive ends
    /// at least `margin` m inside the free space along it (room for a base that lags to stop).
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        nf: &NavigationFunction,
        world: &World,
        params: &SampledParams,
        speed: [f64; 2],
        margin: f64,
        z: &State,
        goal_heading: f64,
        bound: f64,
    ) -> Option<Manoeuvre> {
        let r = Point2::new(z.x, z.y);
        let v_start = v_tilde(nf, &r, z.z, goal_heading);
        let mut best: Option<(f64, [Piece; 3], f64)> = None;
        for k in 0..DIRECTIONS {
            let phi = 2.0 * PI * k as f64 / DIRECTIONS as f64;
            let dir = Vector2::new(phi.cos(), phi.sin());
            // Forwards at heading phi or backwards at phi + π: whichever turns less.
            let turn = crate::control::wrap_angle(phi - z.z);
            let turn = if turn.abs() > PI / 2.0 {
                turn - PI * turn.signum()
            } else {
                turn
            };
            let heading = z.z + turn;
            let reach = free_reach(world, &r, &dir, params.manoeuvre_reach + margin);
            for j in 0..LENGTHS {
                let d = params.manoeuvre_reach * 0.5f64.powi(j as i32);
                if d + margin > reach + 1e-12 {
                    continue;
                }
                let end = r + dir * d;
                // End at the drive's heading, back at the start's, or at the goal heading.
                for last in [heading, z.z, goal_heading] {
                    if (last - heading).abs() > LAST_TURN + 1e-12 {
                        continue;
                    }
                    let v = v_tilde(nf, &end, last, goal_heading);
                    if v < bound && best.is_none_or(|(b, _, _)| v < b) {
                        let pieces = [Piece::Turn(heading), Piece::Drive(end), Piece::Turn(last)];
                        let turning = turn.abs() + (last - heading).abs();
                        best = Some((v, pieces, turning / speed[1] + d / speed[0]));
                    }
                }
            }
        }
        best.map(|(v_end, pieces, duration)| Manoeuvre {
            pieces: pieces.to_vec(),
            v_start,
            v_end,
            duration,
            elapsed: 0.0,
            piece_sign: None,
        })
    }

    /// The command to hold for `h` s from `z`, or `None` when the manoeuvre is done (or has
    /// taken [`OVERTIME`] times its duration plus a second). Each axis
    /// moves at most at its top speed `speed` (v, ω), and where `limits` has an acceleration
    /// limit, changes from `last` by at most that per second and slows down in time to stop at
    /// the piece's end.
    pub fn command(
        &mut self,
        z: &State,
        h: f64,
        last: &Vector2<f64>,
        speed: [f64; 2],
        limits: &Limits,
    ) -> Option<Vector2<f64>> {
        // The speed on axis `i` towards what remains of a piece, without overshooting it. With
        // an acceleration limit a: at most a·h faster than the last sample, and at most the speed
        // v from which slowing by a·h per sample stops within `rem` (a·h²·m(m+1)/2 = rem for
        // v = m·a·h).
        let top_w = speed[1];
        let speed = |i: usize, rem: f64| {
            let (a, mut cap) = (limits.accel()[i], speed[i]);
            if a > 0.0 {
                let ah = a * h;
                let brake = ah * ((0.25 + 2.0 * rem.abs() / (ah * h)).sqrt() - 0.5);
                cap = cap.min(brake).min(last[i].abs() + ah);
            }
            rem.signum() * (rem.abs() / h).min(cap)
        };
        if self.elapsed > OVERTIME * self.duration + 1.0 {
            return None;
        }
        self.elapsed += h;
        // A piece is done when what remains of it is below DONE, or has changed sign since it
        // began (passed: with noisy odometry it is never exactly zero).
        while let Some(&piece) = self.pieces.first() {
            let (axis, rem) = match piece {
                Piece::Turn(theta) => (1, theta - z.z),
                Piece::Drive(p) => (
                    0,
                    (p - Point2::new(z.x, z.y)).dot(&Vector2::new(z.z.cos(), z.z.sin())),
                ),
            };
            let sign = *self.piece_sign.get_or_insert(rem.signum());
            if rem.abs() > DONE && rem.signum() == sign {
                let mut u = Vector2::zeros();
                u[axis] = speed(axis, rem);
                if let Piece::Drive(p) = piece {
                    u.y = steer(z, &p, u.x, top_w, last.y, limits.accel()[1] * h);
                }
                return Some(u);
            }
            self.pieces.remove(0);
            self.piece_sign = None;
        }
        None
    }
}

/// The turn rate that steers a drive at speed `v` from `z` towards its end `p` (pure pursuit:
/// ω = v·2 sin α / L, α the bearing of `p` from the direction of travel, L its distance), at
/// most `top` and within `dw` of `last`: where the heading came out of the first turn a little
/// off (a base that lags overshoots it; odometry errs), the drive still ends at `p` instead of
/// drifting sideways. Zero where the heading is right (to 1e-6 rad), as for the paper's robot.
fn steer(z: &State, p: &Point2<f64>, v: f64, top: f64, last: f64, dw: f64) -> f64 {
    let to = p - Point2::new(z.x, z.y);
    let l = to.norm();
    if l < CLEARANCE_STEP || v == 0.0 {
        return 0.0;
    }
    // Backwards, the direction of travel is the heading reversed.
    let travel = if v > 0.0 { z.z } else { z.z + PI };
    let alpha = crate::control::wrap_angle(to.y.atan2(to.x) - travel);
    if alpha.abs() < 1e-6 {
        return 0.0;
    }
    let w = (v.abs() * 2.0 * alpha.sin() / l).clamp(-top, top);
    if dw > 0.0 {
        w.clamp(last - dw, last + dw)
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::unicycle::arc;

    fn case2() -> (World, NavigationFunction) {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let g = w.goal.unwrap();
        let nf = NavigationFunction::new(&w, Point2::new(g.x, g.y)).unwrap();
        (w, nf)
    }

    #[test]
    fn a_manoeuvre_ends_where_it_was_planned_with_v_lower_at_any_rate() {
        let (w, nf) = case2();
        let params = SampledParams::default();
        // Heading across the gradient (on H, roughly), and one along it.
        for z in [State::new(3.5, 3.5, 0.8), State::new(-3.0, 2.0, -2.0)] {
            let bound = v_tilde(&nf, &Point2::new(z.x, z.y), z.z, 0.0);
            let m = Manoeuvre::plan(&nf, &w, &params, [1.0; 2], 0.0, &z, 0.0, bound)
                .expect("a manoeuvre");
            assert!(m.v_end < m.v_start, "{m:?}");
            for rate in [20.0, 50.0, 7.0] {
                let (mut m, mut q, h) = (m.clone(), z, 1.0 / rate);
                let mut samples = 0;
                while let Some(u) = m.command(&q, h, &Vector2::zeros(), [1.0; 2], &Limits::NONE) {
                    assert!(u.x.abs() <= 1.0 && u.y.abs() <= 1.0, "{u:?}");
                    assert!(w.is_free(&Point2::new(q.x, q.y)));
                    q = arc(&q, &u, h);
                    samples += 1;
                    assert!(samples < 1000, "never ends");
                }
                let v = v_tilde(&nf, &Point2::new(q.x, q.y), q.z, 0.0);
                assert!((v - m.v_end).abs() < 1e-9, "{rate} Hz: {v} vs {}", m.v_end);
                // Bounded: π/2 + LAST_TURN of turning and the reach, at 1 rad/s and 1 m/s.
                let bound_s = PI / 2.0 + LAST_TURN + params.manoeuvre_reach;
                assert!(m.duration <= bound_s, "{m:?}");
                // Each piece rounds up to whole samples.
                let took = samples as f64 * h;
                assert!(
                    took >= m.duration - 1e-9 && took <= m.duration + 3.0 * h,
                    "{took}"
                );
            }
        }
    }

    #[test]
    fn no_manoeuvre_beats_a_bound_below_every_reachable_value() {
        let (w, nf) = case2();
        let z = State::new(3.5, 3.5, 0.8);
        let m = Manoeuvre::plan(
            &nf,
            &w,
            &SampledParams::default(),
            [1.0; 2],
            0.0,
            &z,
            0.0,
            -1.0,
        );
        assert_eq!(m, None);
    }
}
