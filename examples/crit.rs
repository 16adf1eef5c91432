use navfield::{critical::critical_points, navigation::NavigationFunction, world::World};
fn main() {
    for f in ["config/worlds/case1.yaml", "config/worlds/case2.yaml"] {
        let w = World::from_file(std::path::Path::new(f)).unwrap();
        let nf = NavigationFunction::new(&w, nalgebra::Point2::origin()).unwrap();
        let t = std::time::Instant::now();
        let r = critical_points(&w, &nf, 0.0);
        println!("{f} {:?}", t.elapsed());
        println!("{}", serde_json::to_string_pretty(&r).unwrap());
    }
}
