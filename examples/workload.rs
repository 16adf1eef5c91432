//! A fixed amount of one benchmark's work, for instruction counts that repeat from run to run:
//! `valgrind --tool=callgrind target/release/examples/workload v_gradient 100000`.
//! Workloads: v_gradient, v_hessian, command (N evaluations over Case 2 poses), critical
//! (N critical-point searches, Case 2), simulate (N Case 1 adaptive runs), critical_grid<M>
//! (N searches in the M-obstacle grid world).

#[path = "../benches/common/mod.rs"]
mod common;

use common::{free_poses, grid_world, scenario, world};
use nalgebra::Point2;
use navfield::critical::critical_points;
use navfield::navigation::NavigationFunction;
use navfield::simulate::{simulate, SimOptions};
use navfield::State;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (name, n) = match args.as_slice() {
        [_, name, n] => (name.as_str(), n.parse::<usize>().expect("N: a count")),
        _ => {
            eprintln!("usage: workload NAME N");
            std::process::exit(2);
        }
    };
    let w = world(if name == "simulate" {
        "case1.yaml"
    } else {
        "case2.yaml"
    });
    let poses = free_poses(&w, 256);
    let mut acc = 0.0;
    if let Some(what) = name.strip_prefix("v_") {
        // V alone needs no critical points.
        let g = w.goal.unwrap();
        let nf = NavigationFunction::new(&w, Point2::new(g.x, g.y)).unwrap();
        for k in 0..n {
            acc += match what {
                "gradient" => nf.v_gradient(&poses[k % 256]).1.x,
                _ => nf.v_hessian(&poses[k % 256]).2.m11,
            };
        }
        println!("{}", black_box(acc));
        return;
    }
    let sc = scenario(w);
    match name {
        "command" => {
            let sup = sc.supervisor(sc.goal.z);
            for k in 0..n {
                let q = poses[k % 256];
                let z = State::new(q.x, q.y, q.z + sc.goal.z);
                acc += sup.command(&sc.control, &sc.nf, 0.0, &z).u.x;
            }
        }
        "simulate" => {
            for _ in 0..n {
                let (r, _) = simulate(&sc, &State::new(-3.85, 0.0, 0.0), &SimOptions::default());
                eprintln!("{}", serde_json::to_string(&r).unwrap());
            }
        }
        _ => {
            let w = match name.strip_prefix("critical_grid") {
                Some(m) => grid_world(m.parse().expect("critical_gridM: M obstacles")),
                None if name == "critical" => sc.world.clone(),
                None => {
                    eprintln!("unknown workload {name}");
                    std::process::exit(2);
                }
            };
            let g = w.goal.unwrap();
            for _ in 0..n {
                let nf = NavigationFunction::new(&w, Point2::new(g.x, g.y)).unwrap();
                let r = critical_points(&w, &nf, g.z);
                acc += r.points.len() as f64;
                eprintln!("{}", serde_json::to_string(&r).unwrap());
            }
        }
    }
    println!("{}", black_box(acc));
}
