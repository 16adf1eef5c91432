//! Frames and transforms without ROS: [`TfBuffer`] holds tf2's tree of coordinate frames (each
//! frame has at most one parent; static transforms and time-stamped ones) and looks up the
//! transform between any two connected frames by chaining through the tree.
//!
//! Each edge keeps its latest transform only: a lookup gives the latest transform of the chain,
//! stamped with the oldest of its time-stamped edges (tf2's "latest common time"), and the
//! caller judges its age. Frame names are taken without a leading `/`, as tf2 does.

use crate::State;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::collections::HashMap;

/// A rigid transform: the pose of a child frame in its parent.
pub type Transform = Isometry3<f64>;

/// Why a transform cannot be set or found; `Display` is the sentence users read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TfError {
    /// A frame no transform names.
    #[error("frame '{frame}' is unknown (no transform names it)")]
    UnknownFrame {
        /// The frame.
        frame: String,
    },
    /// The two frames are in different trees.
    #[error("frames '{target_frame}' and '{source_frame}' are not connected (their trees' roots are '{target_root}' and '{source_root}')")]
    NotConnected {
        /// The frame looked up in.
        target_frame: String,
        /// The frame looked up.
        source_frame: String,
        /// The root of `target`'s tree.
        target_root: String,
        /// The root of `source`'s tree.
        source_root: String,
    },
    /// The latest transform is older than allowed.
    #[error("the transform '{target_frame}' -> '{source_frame}' is {age:.3} s old (transform_tolerance {tolerance} s)")]
    TooOld {
        /// The frame looked up in.
        target_frame: String,
        /// The frame looked up.
        source_frame: String,
        /// Its age, s.
        age: f64,
        /// The tolerance, s.
        tolerance: f64,
    },
    /// A transform that cannot be taken: a frame its own parent, a loop in the tree, an empty
    /// frame name, or a value that is not finite or not a rotation.
    #[error("transform '{parent}' -> '{child}' refused: {reason}")]
    Invalid {
        /// Its parent frame.
        parent: String,
        /// Its child frame.
        child: String,
        /// Why.
        reason: String,
    },
}

#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    transform: Transform,
    /// None for a static transform.
    stamp: Option<f64>,
}

/// tf2's tree of frames, latest transform per edge.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    /// Keyed by child frame.
    edges: HashMap<String, Edge>,
}

fn frame(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// A transform from a translation and a quaternion `[x, y, z, w]` (of any length, as tf2
/// normalises): `None` if a value is not finite or the quaternion is too short.
pub fn transform(translation: [f64; 3], rotation: [f64; 4]) -> Option<Transform> {
    let [x, y, z, w] = rotation;
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let ok = translation.iter().chain(&rotation).all(|v| v.is_finite()) && q.norm() > 1e-6;
    ok.then(|| {
        let [tx, ty, tz] = translation;
        Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::from_quaternion(q),
        )
    })
}

/// The planar pose (x, y, yaw) of a transform: its translation's x, y and its rotation's yaw.
pub fn planar(t: &Transform) -> State {
    let q = t.rotation.quaternion();
    let yaw = crate::model::unicycle::quaternion_yaw(q.i, q.j, q.k, q.w);
    State::new(t.translation.x, t.translation.y, yaw)
}

/// The transform of a planar pose (x, y, yaw).
pub fn from_planar(z: &State) -> Transform {
    Isometry3::new(
        nalgebra::Vector3::new(z.x, z.y, 0.0),
        nalgebra::Vector3::new(0.0, 0.0, z.z),
    )
}

impl TfBuffer {
    /// Takes the transform `parent` -> `child` (the pose of `child` in `parent`), stamped
    /// `stamp` s, or static (`stamp` None). A time-stamped transform older than the one held is
    /// ignored; a child that gets a new parent is moved (tf2 allows one parent per frame).
    pub fn set(
        &mut self,
        parent: &str,
        child: &str,
        stamp: Option<f64>,
        t: Transform,
    ) -> Result<(), TfError> {
        let (parent, child) = (frame(parent), frame(child));
        let invalid = |reason: &str| TfError::Invalid {
            parent: parent.into(),
            child: child.into(),
            reason: reason.into(),
        };
        if parent.is_empty() || child.is_empty() {
            return Err(invalid("empty frame name"));
        }
        if parent == child {
            return Err(invalid("a frame cannot be its own parent"));
        }
        if stamp.is_some_and(|s| !s.is_finite()) {
            return Err(invalid("stamp not finite"));
        }
        if self.ancestors(parent).any(|a| a == child) {
            return Err(invalid(&format!(
                "'{child}' is an ancestor of '{parent}': the tree would have a loop"
            )));
        }
        if let (Some(old), Some(new)) = (self.edges.get(child), stamp) {
            if old.parent == parent && old.stamp.is_some_and(|s| s > new) {
                return Ok(());
            }
        }
        self.edges.insert(
            child.into(),
            Edge {
                parent: parent.into(),
                transform: t,
                stamp,
            },
        );
        Ok(())
    }

    /// `f` and its ancestors, nearest first.
    fn ancestors<'a>(&'a self, f: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        let mut next = Some(f);
        // The tree has no loops (`set` refuses them), so this ends.
        std::iter::from_fn(move || {
            let cur = next?;
            next = self.edges.get(cur).map(|e| e.parent.as_str());
            Some(cur)
        })
    }

    /// Whether any transform names `f`.
    pub fn knows(&self, f: &str) -> bool {
        let f = frame(f);
        self.edges.contains_key(f) || self.edges.values().any(|e| e.parent == f)
    }

    /// The root of `f`'s tree.
    fn root(&self, f: &str) -> String {
        self.ancestors(f).last().unwrap_or(f).to_string()
    }

    /// The pose of `source` in `target` (the transform `target` -> `source`), and its stamp:
    /// the oldest time-stamped transform of the chain (None if all are static).
    pub fn lookup(&self, target: &str, source: &str) -> Result<(Transform, Option<f64>), TfError> {
        let (target, source) = (frame(target), frame(source));
        for f in [source, target] {
            if !self.knows(f) {
                return Err(TfError::UnknownFrame { frame: f.into() });
            }
        }
        if target == source {
            return Ok((Transform::identity(), None));
        }
        // Only the chains below the common ancestor count for the stamp: go up from each
        // side to the first frame both reach.
        let up: Vec<&str> = self.ancestors(source).collect();
        let common = self.ancestors(target).find(|a| up.contains(a));
        let Some(common) = common else {
            return Err(TfError::NotConnected {
                target_frame: target.into(),
                source_frame: source.into(),
                target_root: self.root(target),
                source_root: self.root(source),
            });
        };
        let below = |f: &str| {
            let (mut t, mut stamp) = (Transform::identity(), None::<f64>);
            for a in self.ancestors(f).take_while(|a| *a != common) {
                let e = &self.edges[a];
                t = e.transform * t;
                stamp = match (stamp, e.stamp) {
                    (Some(s), Some(n)) => Some(s.min(n)),
                    (s, n) => s.or(n),
                };
            }
            (t, stamp)
        };
        let ((ts, ss), (tt, st)) = (below(source), below(target));
        let stamp = match (ss, st) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Ok((tt.inverse() * ts, stamp))
    }

    /// [`lookup`](Self::lookup), refused when its stamp is more than `tolerance` s before `now`.
    pub fn lookup_fresh(
        &self,
        target: &str,
        source: &str,
        now: f64,
        tolerance: f64,
    ) -> Result<Transform, TfError> {
        let (t, stamp) = self.lookup(target, source)?;
        match stamp {
            Some(s) if now - s > tolerance => Err(TfError::TooOld {
                target_frame: frame(target).into(),
                source_frame: frame(source).into(),
                age: now - s,
                tolerance,
            }),
            _ => Ok(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: &State, b: &State) -> bool {
        (a - b).norm() < 1e-12
    }

    #[test]
    fn lookups_chain_through_the_tree_both_ways() {
        let mut tf = TfBuffer::default();
        // map -> odom: 1 m along x, turned a quarter; odom -> base_link: 2 m along odom's x.
        tf.set(
            "map",
            "odom",
            None,
            from_planar(&State::new(1.0, 0.0, FRAC_PI_2)),
        )
        .unwrap();
        tf.set(
            "/odom",
            "base_link",
            Some(10.0),
            from_planar(&State::new(2.0, 0.0, 0.0)),
        )
        .unwrap();
        tf.set(
            "base_link",
            "laser",
            None,
            from_planar(&State::new(0.1, 0.0, 0.0)),
        )
        .unwrap();
        let (t, stamp) = tf.lookup("map", "base_link").unwrap();
        assert!(
            close(&planar(&t), &State::new(1.0, 2.0, FRAC_PI_2)),
            "{:?}",
            planar(&t)
        );
        assert_eq!(stamp, Some(10.0));
        let (t, _) = tf.lookup("base_link", "map").unwrap();
        let back = planar(&(tf.lookup("map", "base_link").unwrap().0 * t));
        assert!(close(&back, &State::zeros()));
        // Across branches: laser in odom; static only: no stamp.
        let (t, _) = tf.lookup("odom", "laser").unwrap();
        assert!(close(&planar(&t), &State::new(2.1, 0.0, 0.0)));
        assert_eq!(tf.lookup("base_link", "laser").unwrap().1, None);
        assert_eq!(tf.lookup("map", "map").unwrap().1, None);
    }

    #[test]
    fn stale_unknown_and_unconnected_frames_are_errors_that_say_so() {
        let mut tf = TfBuffer::default();
        tf.set("odom", "base_link", Some(1.0), Transform::identity())
            .unwrap();
        tf.set("world", "other", None, Transform::identity())
            .unwrap();
        assert!(tf.lookup_fresh("odom", "base_link", 1.05, 0.1).is_ok());
        let e = tf.lookup_fresh("odom", "base_link", 1.5, 0.1).unwrap_err();
        assert!(
            matches!(e, TfError::TooOld { age, .. } if (age - 0.5).abs() < 1e-12),
            "{e}"
        );
        assert!(e.to_string().contains("0.500 s old"), "{e}");
        let e = tf.lookup("map", "base_link").unwrap_err();
        assert_eq!(
            e.to_string(),
            "frame 'map' is unknown (no transform names it)"
        );
        let e = tf.lookup("world", "base_link").unwrap_err();
        assert!(
            matches!(e, TfError::NotConnected { ref target_root, ref source_root, .. }
            if target_root == "world" && source_root == "odom"),
            "{e}"
        );
        // An older sample does not replace a newer one.
        tf.set(
            "odom",
            "base_link",
            Some(0.5),
            from_planar(&State::new(9.0, 0.0, 0.0)),
        )
        .unwrap();
        assert_eq!(tf.lookup("odom", "base_link").unwrap().1, Some(1.0));
    }

    #[test]
    fn bad_transforms_are_refused() {
        let mut tf = TfBuffer::default();
        tf.set("a", "b", None, Transform::identity()).unwrap();
        tf.set("b", "c", None, Transform::identity()).unwrap();
        let e = tf.set("c", "a", None, Transform::identity()).unwrap_err();
        assert!(e.to_string().contains("loop"), "{e}");
        assert!(tf.set("a", "a", None, Transform::identity()).is_err());
        assert!(tf.set("", "a", None, Transform::identity()).is_err());
        assert!(transform([0.0, f64::NAN, 0.0], [0.0, 0.0, 0.0, 1.0]).is_none());
        assert!(transform([0.0; 3], [0.0; 4]).is_none());
        let t = transform([1.0, 2.0, 0.0], [0.0, 0.0, 2.0, 0.0]).unwrap();
        assert!(close(
            &planar(&t),
            &State::new(1.0, 2.0, std::f64::consts::PI)
        ));
    }
}
