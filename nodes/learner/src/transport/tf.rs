//! The part of a tf2 buffer the route needs: the newest transform of each frame from its
//! parent, as heard on `/tf` and `/tf_static`, and where one frame sits in another up the
//! tree (map → odom, or map → … → odom through intermediate frames).

use std::collections::HashMap;

use pernav_msgs::tf2_msgs::TFMessage;

use crate::env::Frame;

/// The longest chain of frames looked up (a tree deeper than this is a loop).
const MAX_DEPTH: usize = 64;

#[derive(Clone, Debug, Default)]
pub struct TfTree {
    /// child → (parent, child's frame in the parent).
    parent: HashMap<String, (String, Frame)>,
}

impl TfTree {
    /// Takes the message's transforms that are planar-usable; returns how many were not
    /// (non-finite, unnamed frames, a frame its own parent).
    pub fn insert(&mut self, message: &TFMessage) -> usize {
        let mut refused = 0;
        for t in &message.transforms {
            let tr = t.transform.translation;
            let q = t.transform.rotation;
            let frame = Frame {
                x: tr.x,
                y: tr.y,
                yaw: q.yaw(),
            };
            let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
            let parent = t.header.frame_id.trim_start_matches('/');
            let child = t.child_frame_id.trim_start_matches('/');
            if !(frame.is_finite() && norm.is_finite() && norm > 0.0)
                || parent.is_empty()
                || child.is_empty()
                || parent == child
            {
                refused += 1;
                continue;
            }
            self.parent
                .insert(child.to_owned(), (parent.to_owned(), frame));
        }
        refused
    }

    /// Whether anything has been heard at all.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// `target_from_source`: where `source` sits in `target`, when `target` is `source` or
    /// one of its ancestors.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Frame> {
        let (target, source) = (
            target.trim_start_matches('/'),
            source.trim_start_matches('/'),
        );
        let mut frame = Frame::IDENTITY;
        let mut at = source;
        for _ in 0..MAX_DEPTH {
            if at == target {
                return Some(frame);
            }
            let (parent, step) = self.parent.get(at)?;
            // parent_from_source = parent_from_at ∘ at_from_source
            frame = step.then_after(&frame);
            at = parent;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::{
        geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3},
        std_msgs::Header,
    };

    fn tf(parent: &str, child: &str, x: f64, y: f64, yaw: f64) -> TransformStamped {
        TransformStamped {
            header: Header::new(Default::default(), parent),
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x, y, z: 0.0 },
                rotation: Quaternion::from_yaw(yaw),
            },
        }
    }

    #[test]
    fn chains_compose_up_to_the_target() {
        let mut tree = TfTree::default();
        let refused = tree.insert(&TFMessage {
            transforms: vec![
                tf("map", "world", 1.0, 0.0, 0.5),
                tf("world", "odom", 0.0, 2.0, -0.2),
                tf("odom", "base_footprint", 0.3, 0.0, 0.0),
                tf("odom", "odom", 0.0, 0.0, 0.0),
                tf("", "x", 0.0, 0.0, 0.0),
                tf("a", "b", f64::NAN, 0.0, 0.0),
            ],
        });
        assert_eq!(refused, 3);
        let map_odom = tree.lookup("map", "odom").unwrap();
        let by_hand = Frame {
            x: 1.0,
            y: 0.0,
            yaw: 0.5,
        }
        .then_after(&Frame {
            x: 0.0,
            y: 2.0,
            yaw: -0.2,
        });
        assert_eq!(map_odom, by_hand);
        assert_eq!(tree.lookup("/odom", "odom"), Some(Frame::IDENTITY));
        assert!(tree.lookup("odom", "map").is_none(), "only up the tree");
        assert!(tree.lookup("elsewhere", "odom").is_none());
        // A newer transform replaces the older one.
        tree.insert(&TFMessage {
            transforms: vec![tf("world", "odom", 0.0, 0.0, 0.0)],
        });
        assert_eq!(
            tree.lookup("map", "odom").unwrap(),
            Frame {
                x: 1.0,
                y: 0.0,
                yaw: 0.5
            }
        );
    }

    #[test]
    fn a_loop_is_not_followed_forever() {
        let mut tree = TfTree::default();
        tree.insert(&TFMessage {
            transforms: vec![tf("a", "b", 0.0, 0.0, 0.0), tf("b", "a", 0.0, 0.0, 0.0)],
        });
        assert!(tree.lookup("map", "a").is_none());
    }
}
