//! The rotation gizmo: rings around the selected joint of B', one per rotation channel
//! of the joint (drawn with egui's painter; `transform-gizmo-egui` has no release for
//! egui 0.37). Dragging a ring turns that channel by the angle the pointer sweeps
//! around the joint on the screen, keyed as a pose constraint at the current frame
//! (paper §2.2); the constraint panel's sliders stay for exact values.
//!
//! A ring is drawn about the axis its channel turns the joint about at the current
//! pose: channel k of `R = Ref · R_a0(θ0) R_a1(θ1) R_a2(θ2)` turns about
//! `Ref · R_a0 … R_a(k−1) · e_ak` in the parent's frame (`channel_axes_world`). The
//! body root's angles are taken relative to its heading, so its rings stay in the
//! joint's own frame (exact for its last channel only).

use crate::render::OrbitCamera;
use crate::state::scene::{frame_at, Figure, Pick, PickKind};
use crate::state::{AppState, Command};
use eframe::egui::{self, Color32, Pos2};
use glam::{Vec2, Vec3};

/// Points per ring, and how near (points) the pointer must be to take a ring.
const RING_POINTS: usize = 64;
pub const GRAB_RADIUS: f32 = 7.0;
const RING_RADIUS_PX: f32 = 70.0;

/// One ring on the screen.
#[derive(Clone, Debug)]
pub struct Ring {
    pub channel: usize,
    /// The projected ring (screen points).
    pub points: Vec<Pos2>,
    /// +1 when the channel's axis points towards the viewer: then a counter-clockwise
    /// sweep on the screen is a positive angle.
    pub facing: f32,
}

/// The gizmo of this frame: the joint, its centre on the screen, its rings.
#[derive(Clone, Debug)]
pub struct Gizmo {
    pub joint: usize,
    pub joint_name: String,
    pub centre: Pos2,
    pub rings: Vec<Ring>,
}

/// A ring being dragged.
#[derive(Clone, Copy, Debug)]
pub struct GizmoDrag {
    pub joint: usize,
    pub channel: usize,
    /// Screen angle of the pointer around the centre at the last frame (radians,
    /// counter-clockwise).
    pub last_angle: f32,
    pub facing: f32,
}

impl Gizmo {
    /// The ring nearest `p`, if within reach.
    pub fn ring_at(&self, p: Pos2) -> Option<&Ring> {
        self.rings
            .iter()
            .map(|r| {
                let d = r
                    .points
                    .iter()
                    .map(|q| q.distance(p))
                    .fold(f32::MAX, f32::min);
                (r, d)
            })
            .filter(|(_, d)| *d <= GRAB_RADIUS)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, _)| r)
    }

    /// The pointer's angle around the centre, counter-clockwise as seen.
    pub fn angle_of(&self, p: Pos2) -> f32 {
        (-(p.y - self.centre.y)).atan2(p.x - self.centre.x)
    }
}

fn channel_color(channel_axis: motion_engine::math::Axis) -> Color32 {
    match channel_axis {
        motion_engine::math::Axis::X => Color32::from_rgb(235, 80, 80),
        motion_engine::math::Axis::Y => Color32::from_rgb(90, 210, 90),
        motion_engine::math::Axis::Z => Color32::from_rgb(90, 140, 255),
    }
}

/// The gizmo for the selected joint of B', when it has rotation channels.
pub fn gizmo(
    state: &AppState,
    shown: &motion_engine::clip::Clip,
    pickables: &[crate::state::scene::Pickable],
    rect: egui::Rect,
    camera: &OrbitCamera,
) -> Option<Gizmo> {
    let p = state.solve().prepared()?;
    // A marker picked on B' stands for its joint (as in the constraint panel).
    let j = match state.selection().pick()? {
        Pick {
            figure: Figure::Result,
            kind: PickKind::Joint(j),
        } => j,
        Pick {
            figure: Figure::Result,
            kind: PickKind::Marker(m),
        } => p.target().markers.markers.get(m)?.joint,
        _ => return None,
    };
    p.target().rotation_dof(j)?;
    let position = pickables
        .iter()
        .find(|q| {
            q.pick
                == Pick {
                    figure: Figure::Result,
                    kind: PickKind::Joint(j),
                }
        })?
        .position;
    let joint = shown.skeleton.joints.get(j)?;
    let axes = joint.rotation_channel_axes();
    let frame = frame_at(shown, state.playback().time_secs());
    let world = shown.world_transforms(frame);
    let rotation = world.get(j)?.rotation.as_quat();
    let exact = channel_axes_world(p.target(), shown, &world, j, frame);
    let size = Vec2::new(rect.width(), rect.height());
    let to_screen = |q: Vec3| {
        camera
            .project(q, size)
            .map(|(s, _)| rect.left_top() + egui::vec2(s.x, s.y))
    };
    let centre = to_screen(position)?;
    let eye = camera.eye();
    // Rings of a fixed size on the screen, however far the joint is.
    let right = (camera.target - eye).cross(Vec3::Y).normalize_or(Vec3::X);
    let per_metre = to_screen(position + right)?.distance(centre).max(1e-3);
    let radius = RING_RADIUS_PX / per_metre;
    let rings = axes
        .iter()
        .enumerate()
        .map(|(channel, axis)| {
            let a = exact
                .as_ref()
                .and_then(|e| e.get(channel).copied())
                .unwrap_or(rotation * axis.unit().as_vec3())
                .normalize_or(Vec3::Y);
            let u = a.any_orthonormal_vector();
            let v = a.cross(u);
            let points = (0..=RING_POINTS)
                .filter_map(|k| {
                    let phi = std::f32::consts::TAU * k as f32 / RING_POINTS as f32;
                    to_screen(position + (u * phi.cos() + v * phi.sin()) * radius)
                })
                .collect();
            Ring {
                channel,
                points,
                facing: if a.dot(eye - position) >= 0.0 {
                    1.0
                } else {
                    -1.0
                },
            }
        })
        .collect();
    Some(Gizmo {
        joint: j,
        joint_name: joint.name.clone(),
        centre,
        rings,
    })
}

pub fn paint(
    painter: &egui::Painter,
    g: &Gizmo,
    axes: &[motion_engine::math::Axis],
    active: Option<usize>,
    hovered: Option<usize>,
) {
    for r in &g.rings {
        let color = axes
            .get(r.channel)
            .map_or(Color32::WHITE, |a| channel_color(*a));
        let width = if Some(r.channel) == active || Some(r.channel) == hovered {
            3.5
        } else {
            2.0
        };
        painter.add(egui::Shape::line(
            r.points.clone(),
            egui::Stroke::new(width, color),
        ));
    }
    painter.circle_filled(g.centre, 3.0, Color32::WHITE);
}

/// The index of the constraint at `frame`, to hold `joint` in.
pub fn constraint_at(state: &AppState, frame: usize) -> Option<usize> {
    state
        .project()
        .document()
        .constraints
        .iter()
        .position(|c| c.frame == frame)
}

/// The world axis each rotation channel of joint `j` turns it about in `shown`'s
/// pose at `frame` (`world`): `parent · Ref · R_a0 … R_a(k−1) · e_ak` for channel k,
/// with the angles decomposed as the character's DOFs are. `None` for the body root
/// (its DOFs are relative to the heading) or a joint the character does not know.
fn channel_axes_world(
    target: &motion_engine::character::Character,
    shown: &motion_engine::clip::Clip,
    world: &[motion_engine::skeleton::WorldTransform],
    j: usize,
    frame: usize,
) -> Option<Vec<Vec3>> {
    if j == target.body_root {
        return None;
    }
    let reference = *target.reference_rotations.get(j)?;
    let order = *target.orders.get(j)?;
    let local = *shown.poses.get(frame)?.rotations.get(j)?;
    let angles = order.from_quat(reference.inverse() * local);
    let parent = shown.skeleton.joints[j]
        .parent
        .and_then(|p| world.get(p))
        .map_or(glam::DQuat::IDENTITY, |w| w.rotation);
    let frame_rotation = parent * reference;
    Some(
        order
            .channel_axes(angles)
            .iter()
            .map(|a| (frame_rotation * *a).as_vec3())
            .collect(),
    )
}

/// Turns channel `channel` of `joint` in the constraint at `frame` by `degrees`.
pub fn turn(joint: String, channel: usize, frame: usize, degrees: f64) -> Command {
    Command::edit(&format!("rotate {joint}"), move |d| {
        if let Some(a) = d
            .constraints
            .iter_mut()
            .find(|c| c.frame == frame)
            .and_then(|c| c.joints.get_mut(&joint))
            .and_then(|a| a.get_mut(channel))
        {
            *a += degrees;
        }
    })
}

/// A drag that starts on a ring of the gizmo turns that channel of the joint, keyed
/// in the pose constraint at the current frame (made from B's current pose if there
/// is none).
pub(super) fn gizmo_drag(
    ui: &egui::Ui,
    state: &AppState,
    ui_state: &mut super::UiState,
    response: &egui::Response,
    gizmo: Option<&Gizmo>,
    out: &mut Vec<Command>,
) {
    let primary = egui::PointerButton::Primary;
    let Some(g) = gizmo else {
        ui_state.gizmo_drag = None;
        return;
    };
    let frame = state.current_frame();
    if response.drag_started_by(primary) {
        let origin = ui.input(|i| i.pointer.press_origin());
        if let Some(ring) = origin.and_then(|p| g.ring_at(p)) {
            ui_state.gizmo_drag = Some(GizmoDrag {
                joint: g.joint,
                channel: ring.channel,
                last_angle: g.angle_of(origin.unwrap_or(g.centre)),
                facing: ring.facing,
            });
            key_joint(state, frame, &g.joint_name, out);
        }
    }
    let Some(mut drag) = ui_state.gizmo_drag.filter(|d| d.joint == g.joint) else {
        ui_state.gizmo_drag = None;
        return;
    };
    if let Some(p) = response.interact_pointer_pos() {
        let angle = g.angle_of(p);
        let mut swept = angle - drag.last_angle;
        if swept > std::f32::consts::PI {
            swept -= std::f32::consts::TAU;
        } else if swept < -std::f32::consts::PI {
            swept += std::f32::consts::TAU;
        }
        if swept != 0.0 {
            let degrees = f64::from(swept * drag.facing).to_degrees();
            out.push(turn(g.joint_name.clone(), drag.channel, frame, degrees));
        }
        drag.last_angle = angle;
    }
    ui_state.gizmo_drag =
        (response.dragged_by(primary) && !response.drag_stopped()).then_some(drag);
}

/// Makes sure the constraint at `frame` holds `joint` (from B's current pose) and
/// selects it, so the viewport previews the edit.
fn key_joint(state: &AppState, frame: usize, joint: &str, out: &mut Vec<Command>) {
    match constraint_at(state, frame) {
        Some(i) => {
            out.push(Command::SelectConstraint(Some(i)));
            if !state.project().document().constraints[i]
                .joints
                .contains_key(joint)
            {
                let held = super::constraints::current_constraint(state, frame, Some(joint))
                    .and_then(|mut c| c.joints.remove(joint));
                if let Some(angles) = held {
                    let name = joint.to_owned();
                    out.push(Command::edit("constraint joint", move |d| {
                        if let Some(c) = d.constraints.get_mut(i) {
                            c.joints.insert(name, angles);
                        }
                    }));
                }
            }
        }
        None => {
            let c = super::constraints::current_constraint(state, frame, Some(joint));
            super::constraints::add_constraint(state, out, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use motion_engine::character::Character;
    use motion_engine::demo_assets;

    #[test]
    fn each_ring_is_the_axis_its_channel_turns_the_joint_about() {
        let clip = demo_assets::dog_walk();
        let target = Character::new(clip.skeleton.clone(), Some(&clip));
        let frame = 17;
        let world = clip.world_transforms(frame);
        let mut checked = 0;
        for (j, joint) in clip.skeleton.joints.iter().enumerate() {
            if j == target.body_root || joint.rotation_channel_axes().len() != 3 {
                continue;
            }
            let axes = channel_axes_world(&target, &clip, &world, j, frame).unwrap();
            let (reference, order) = (target.reference_rotations[j], target.orders[j]);
            let local = clip.poses[frame].rotations[j];
            let angles = order.from_quat(reference.inverse() * local);
            let parent = world[joint.parent.unwrap()].rotation;
            for (k, axis) in axes.iter().enumerate() {
                let eps = 1e-4;
                let mut turned = angles;
                turned[k] += eps;
                let after = parent * reference * order.to_quat(turned);
                let expected = glam::DQuat::from_axis_angle(axis.as_dvec3().normalize(), eps)
                    * world[j].rotation;
                let err = (after * expected.inverse()).to_axis_angle().1.abs();
                assert!(
                    err < 1e-8,
                    "joint {} channel {k}: off by {err} rad",
                    joint.name
                );
            }
            checked += 1;
        }
        assert!(checked > 5, "{checked} joints checked");
    }
}
