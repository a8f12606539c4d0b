//! The marker set of a character (ALGORITHM.md §2): one marker at every joint at or
//! below the body root, one at every end site with a non-zero offset, and one at the
//! midpoint of every bone longer than 0.05 h. Defined once per character.

use crate::skeleton::{Skeleton, WorldTransform};
use glam::DVec3;

/// Bones shorter than this many h get no midpoint marker.
pub const MIN_MIDPOINT_BONE_H: f64 = 0.05;

/// Where on the skeleton a marker sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerKind {
    /// At a joint.
    Joint,
    /// At an end site (the tip of a limb, the head, a tail).
    EndSite,
    /// The tip of a limb whose body chain stops short of what reaches the ground (a
    /// paw on an IK control, a foot that is only skin): a point below the leaf joint
    /// (`controls::tip_markers`).
    Tip,
    /// Midpoint of the bone from the marker's joint to `child`.
    Midpoint {
        /// The bone's child joint.
        child: usize,
    },
}

/// One marker: a point fixed in a joint's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// `JOINT`, `JOINT.end` or `PARENT~CHILD`.
    pub name: String,
    /// The joint whose frame carries the marker.
    pub joint: usize,
    /// The point in the joint's frame (file units).
    pub point_in_joint: DVec3,
    /// What the marker sits at.
    pub kind: MarkerKind,
}

/// The markers of one character, in a fixed order (the rows of its marker matrices).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MarkerSet {
    /// The markers: joints, then end sites, then bone midpoints, then limb tips (those
    /// `Character::new` adds from its example).
    pub markers: Vec<Marker>,
}

impl MarkerSet {
    /// The marker set of `skeleton` below `body_root`, with body scale `h` (file units)
    /// deciding which bones are long enough for a midpoint.
    pub fn new(skeleton: &Skeleton, body_root: usize, h: f64) -> MarkerSet {
        let mut markers = Vec::new();
        for (j, joint) in skeleton.joints.iter().enumerate() {
            if !skeleton.is_descendant(j, body_root) {
                continue;
            }
            if joint.end_site {
                if joint.offset.length() > 1e-9 {
                    markers.push(Marker {
                        name: joint.name.clone(),
                        joint: j,
                        point_in_joint: DVec3::ZERO,
                        kind: MarkerKind::EndSite,
                    });
                }
            } else {
                markers.push(Marker {
                    name: joint.name.clone(),
                    joint: j,
                    point_in_joint: DVec3::ZERO,
                    kind: MarkerKind::Joint,
                });
            }
        }
        for (c, child) in skeleton.joints.iter().enumerate() {
            let Some(p) = child.parent else { continue };
            if !skeleton.is_descendant(p, body_root) {
                continue;
            }
            let scale = skeleton.joints[p].scale;
            if child.offset.length() * scale > MIN_MIDPOINT_BONE_H * h {
                markers.push(Marker {
                    name: format!("{}~{}", skeleton.joints[p].name, child.name),
                    joint: p,
                    point_in_joint: child.offset * 0.5,
                    kind: MarkerKind::Midpoint { child: c },
                });
            }
        }
        MarkerSet { markers }
    }

    /// Markers in the set.
    pub fn len(&self) -> usize {
        self.markers.len()
    }

    /// Whether the set has no marker.
    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// The index of the marker named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m.name == name)
    }

    /// World position of every marker, given the joints' world transforms.
    pub fn positions(&self, world: &[WorldTransform]) -> Vec<DVec3> {
        self.markers
            .iter()
            .map(|m| world[m.joint].transform_point(m.point_in_joint))
            .collect()
    }

    /// The joint that gives a marker its body-part label: the joint itself, the end
    /// site's parent, or a bone's child.
    pub fn label_joint(&self, skeleton: &Skeleton, marker: usize) -> usize {
        let m = &self.markers[marker];
        match m.kind {
            MarkerKind::Joint | MarkerKind::Tip => m.joint,
            MarkerKind::EndSite => skeleton.joints[m.joint].parent.unwrap_or(m.joint),
            MarkerKind::Midpoint { child } => child,
        }
    }
}
