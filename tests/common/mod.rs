//! What the integration tests share.

use navfield::world::World;

/// A world of `config/worlds`, by file name.
pub fn world(name: &str) -> World {
    World::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/worlds")
            .join(name),
    )
    .unwrap()
}
