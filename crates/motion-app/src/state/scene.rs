//! Scene preparation: which characters stand where at the current time, their markers
//! coloured by correspondence score, the lines joining matched markers, and what a
//! click can pick. CPU only; the result goes to `render::SceneGeometry`.

use super::loading::BodyMesh;
use crate::render::scene::{Placement, SceneGeometry, SceneStyle};
use glam::{DVec3, Vec3};
use motion_engine::clip::Clip;
use motion_engine::correspondence::structure::Part;
use motion_engine::correspondence::Correspondence;
use motion_engine::markers::MarkerSet;
use motion_engine::pipeline::Prepared;
use motion_engine::skeleton::WorldTransform;

/// A character in the viewport.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Figure {
    /// A, the source example.
    Source,
    /// A', the source's new motion.
    SourceNew,
    /// B' (the result), or B while there is none.
    Result,
    /// B, the target's example.
    Target,
}

impl Figure {
    pub fn label(self) -> &'static str {
        match self {
            Figure::Source => "A",
            Figure::SourceNew => "A'",
            Figure::Result => "B'",
            Figure::Target => "B",
        }
    }

    /// Source-side figures carry the source's markers.
    pub fn is_source(self) -> bool {
        matches!(self, Figure::Source | Figure::SourceNew)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PickKind {
    Marker(usize),
    Joint(usize),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pick {
    pub figure: Figure,
    pub kind: PickKind,
}

/// Something a click can pick, where it is.
#[derive(Clone, Debug)]
pub struct Pickable {
    pub pick: Pick,
    pub position: Vec3,
    pub name: String,
}

/// One figure to draw.
pub struct FigureInput<'a> {
    pub figure: Figure,
    pub clip: &'a Clip,
    pub time_secs: f64,
    pub markers: Option<&'a MarkerSet>,
    pub body_root: usize,
    pub scale_m: f32,
    pub color: [f32; 4],
    /// The body made for a clip without a mesh of its own.
    pub body: Option<&'a BodyMesh>,
    /// Per joint, the colour of its body part (`part_color`); `None` draws the
    /// figure in `color`.
    pub part_colors: Option<Vec<[f32; 4]>>,
}

pub struct SceneInput<'a> {
    pub figures: Vec<FigureInput<'a>>,
    pub correspondence: Option<&'a Correspondence>,
    pub show_markers: bool,
    /// The bones, drawn through the body.
    pub show_bones: bool,
    pub show_pair_lines: bool,
    /// Every pair's line; otherwise only those of the hovered or selected marker or
    /// joint.
    pub all_pair_lines: bool,
    pub follow: bool,
    pub selection: Option<Pick>,
    pub hovered: Option<Pick>,
    pub pending_pair_source: Option<usize>,
}

pub struct PreparedScene {
    pub geometry: SceneGeometry,
    pub pickables: Vec<Pickable>,
    /// Correspondence lines drawn.
    pub pair_lines: usize,
    /// Where each figure's name goes: above its head.
    pub labels: Vec<(Figure, Vec3)>,
}

/// Colours of the body parts (`BodyStructure`): limb pairs in attachment order from
/// the body root (a human's legs and a dog's hind legs first), the right side darker;
/// appendages (a tail) in sand; the spine keeps the character's own colour.
pub fn part_color(part: Option<Part>, base: [f32; 4]) -> [f32; 4] {
    const LIMBS: [[f32; 3]; 4] = [
        [0.30, 0.72, 0.38],
        [0.68, 0.42, 0.88],
        [0.20, 0.70, 0.72],
        [0.90, 0.45, 0.65],
    ];
    match part {
        Some(Part::Limb { pair, side, .. }) => {
            let c = LIMBS[pair % LIMBS.len()];
            let k = if side < 0 { 0.72 } else { 1.0 };
            [c[0] * k, c[1] * k, c[2] * k, 1.0]
        }
        Some(Part::Appendage { .. }) => [0.80, 0.70, 0.45, 1.0],
        Some(Part::Spine { .. }) | None => base,
    }
}

/// The frame of `clip` shown at `time_secs`, looping over its duration.
pub fn frame_at(clip: &Clip, time_secs: f64) -> usize {
    let n = clip.frame_count();
    if n == 0 {
        return 0;
    }
    let d = clip.duration_secs();
    let t = if d > 0.0 {
        time_secs.rem_euclid(d + 1.0 / clip.fps)
    } else {
        0.0
    };
    ((t * clip.fps).round() as usize).min(n - 1)
}

fn score_colors(c: Option<&Correspondence>, markers: usize, source: bool) -> Vec<[f32; 4]> {
    let mut best = vec![None::<f64>; markers];
    for m in c.map(|c| c.matches.as_slice()).unwrap_or_default() {
        let i = if source {
            m.source_marker
        } else {
            m.target_marker
        };
        if let Some(b) = best.get_mut(i) {
            *b = Some(b.map_or(m.score, |s: f64| s.max(m.score)));
        }
    }
    best.into_iter()
        .map(|s| s.map_or(SceneStyle::UNMATCHED, SceneStyle::score_color))
        .collect()
}

/// Lays the figures out left to right, a gap apart, on the ground grid.
pub fn prepare_scene(input: &SceneInput) -> PreparedScene {
    let mut g = SceneGeometry::new();
    let mut pickables = Vec::new();
    let mut labels = Vec::new();
    let widest = input
        .figures
        .iter()
        .map(|f| f.scale_m)
        .fold(0.5f32, f32::max);
    let gap = 1.6 * widest;
    let n = input.figures.len() as f32;
    let mut marker_world: Vec<(Figure, Vec<Vec3>, &MarkerSet)> = Vec::new();
    for (k, f) in input.figures.iter().enumerate() {
        let frame = frame_at(f.clip, f.time_secs);
        let world: Vec<WorldTransform> = f.clip.world_transforms(frame);
        let root = world.get(f.body_root).map_or(DVec3::ZERO, |w| w.position);
        let origin = if input.follow {
            DVec3::new(root.x, 0.0, root.z)
        } else {
            DVec3::ZERO
        };
        let place = Placement {
            metres_per_unit: f.clip.skeleton.metres_per_unit,
            origin,
            offset: Vec3::new((k as f32 - (n - 1.0) / 2.0) * gap, 0.0, 0.0),
        };
        let highlight = match input.selection {
            Some(Pick {
                figure,
                kind: PickKind::Joint(j),
            }) if figure == f.figure => Some(j),
            _ => None,
        };
        let has_mesh = draw_body(&mut g, f, &world, &place, highlight, input.show_bones);
        let top = world
            .iter()
            .map(|w| place.place(w.position))
            .fold(Vec3::NEG_INFINITY, Vec3::max);
        let base = place.place(DVec3::new(root.x, 0.0, root.z));
        labels.push((
            f.figure,
            Vec3::new(base.x, top.y + 0.12 * f.scale_m, base.z),
        ));
        for (j, w) in world.iter().enumerate() {
            pickables.push(Pickable {
                pick: Pick {
                    figure: f.figure,
                    kind: PickKind::Joint(j),
                },
                position: place.place(w.position),
                name: format!(
                    "{} joint {}",
                    f.figure.label(),
                    f.clip.skeleton.joints[j].name
                ),
            });
        }
        let Some(markers) = f
            .markers
            .filter(|m| m.markers.iter().all(|mk| mk.joint < world.len()))
        else {
            continue;
        };
        let positions: Vec<Vec3> = markers
            .positions(&world)
            .into_iter()
            .map(|p| place.place(p))
            .collect();
        let colors = score_colors(input.correspondence, markers.len(), f.figure.is_source());
        for (i, p) in positions.iter().enumerate() {
            let pick = Pick {
                figure: f.figure,
                kind: PickKind::Marker(i),
            };
            let selected = input.selection == Some(pick)
                || (f.figure.is_source() && input.pending_pair_source == Some(i));
            let (color, r) = if selected {
                (SceneStyle::SELECTED, 0.022)
            } else {
                (colors[i], 0.013)
            };
            if input.show_markers || selected {
                if has_mesh {
                    g.overlay_sphere(*p, r * f.scale_m, color);
                } else {
                    g.sphere(*p, r * f.scale_m, color);
                }
            }
            pickables.push(Pickable {
                pick,
                position: *p,
                name: format!("{} marker {}", f.figure.label(), markers.markers[i].name),
            });
        }
        marker_world.push((f.figure, positions, markers));
    }
    let mut pair_lines = 0;
    if input.show_pair_lines {
        let find = |fig: Figure| marker_world.iter().find(|(f, _, _)| *f == fig);
        if let (Some(c), Some((_, a, ma)), Some((_, b, mb))) = (
            input.correspondence,
            find(Figure::SourceNew),
            find(Figure::Result),
        ) {
            let focus = input.hovered.or(input.selection);
            for m in &c.matches {
                if !input.all_pair_lines && !focus.is_some_and(|f| in_focus(f, m, ma, mb)) {
                    continue;
                }
                if let (Some(pa), Some(pb)) = (a.get(m.source_marker), b.get(m.target_marker)) {
                    g.line(*pa, *pb, SceneStyle::PAIR_LINE);
                    if !input.all_pair_lines {
                        // The line's ends, seen through the bodies.
                        let r = 0.016 * widest;
                        g.overlay_sphere(*pa, r, SceneStyle::PAIR_LINE);
                        g.overlay_sphere(*pb, r, SceneStyle::PAIR_LINE);
                    }
                    pair_lines += 1;
                }
            }
        }
    }
    let extent = if g.is_empty() {
        5.0
    } else {
        (g.max - g.min).abs().max_element().max(2.0) * 1.5
    };
    let spacing = if extent > 20.0 { 1.0 } else { 0.25 };
    g.grid(extent.min(60.0), spacing);
    PreparedScene {
        geometry: g,
        pickables,
        pair_lines,
        labels,
    }
}

/// Whether match `m` (source marker of `ma`, target marker of `mb`) belongs to the
/// picked marker or joint.
fn in_focus(
    pick: Pick,
    m: &motion_engine::correspondence::Match,
    ma: &MarkerSet,
    mb: &MarkerSet,
) -> bool {
    let (marker, set) = if pick.figure.is_source() {
        (m.source_marker, ma)
    } else {
        (m.target_marker, mb)
    };
    match pick.kind {
        PickKind::Marker(i) => i == marker,
        PickKind::Joint(j) => set.markers.get(marker).is_some_and(|mk| mk.joint == j),
    }
}

/// A figure's body: its own skinned mesh (glTF), else the body made for it, else its
/// bones; the bones go over a body when asked. Returns whether a body hides the
/// bones (markers are then drawn through it).
fn draw_body(
    g: &mut SceneGeometry,
    f: &FigureInput,
    world: &[WorldTransform],
    place: &Placement,
    highlight: Option<usize>,
    show_bones: bool,
) -> bool {
    let own = f.clip.mesh.as_ref().filter(|m| !m.primitives.is_empty());
    let body = f
        .body
        .filter(|b| !b.mesh.primitives.is_empty() && b.mesh.skin_joints.len() <= world.len());
    if let Some(mesh) = own {
        g.skinned_mesh(mesh, world, place, [1.0; 4]);
    } else if let Some(body) = body {
        let colors: Vec<[f32; 4]> = body
            .bones
            .iter()
            .map(|&j| {
                f.part_colors
                    .as_ref()
                    .and_then(|c| c.get(j).copied())
                    .unwrap_or(f.color)
            })
            .collect();
        g.skinned_mesh_colored(&body.mesh, world, place, &colors);
    } else {
        g.skeleton(
            &f.clip.skeleton,
            world,
            place,
            f.color,
            f.scale_m,
            highlight,
        );
        return false;
    }
    if show_bones {
        let start = g.lit.len();
        g.skeleton(
            &f.clip.skeleton,
            world,
            place,
            SceneStyle::BONE_OVERLAY,
            f.scale_m,
            highlight,
        );
        let bones: Vec<_> = g.lit.drain(start..).collect();
        g.overlay.extend(bones);
    } else if let Some(j) = highlight.filter(|&j| j < world.len()) {
        g.overlay_sphere(
            place.place(world[j].position),
            0.03 * f.scale_m,
            SceneStyle::SELECTED,
        );
    }
    true
}

/// The pickable nearest to `pointer` (pixels) within `radius_px`, preferring markers.
pub fn pick_at(
    pickables: &[Pickable],
    camera: &crate::render::OrbitCamera,
    size_px: glam::Vec2,
    pointer: glam::Vec2,
    radius_px: f32,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, p) in pickables.iter().enumerate() {
        let Some((screen, _depth)) = camera.project(p.position, size_px) else {
            continue;
        };
        let mut d = screen.distance(pointer);
        if matches!(p.pick.kind, PickKind::Joint(_)) {
            d += 3.0; // a marker on a joint wins the tie
        }
        if d <= radius_px && best.is_none_or(|(_, bd)| d < bd) {
            best = Some((i, d));
        }
    }
    best.map(|(i, _)| i)
}

/// The figures of the viewport, left to right: [A,] A', B'[, B].
pub fn figure_order(show_examples: bool) -> Vec<Figure> {
    if show_examples {
        vec![
            Figure::Source,
            Figure::SourceNew,
            Figure::Result,
            Figure::Target,
        ]
    } else {
        vec![Figure::SourceNew, Figure::Result]
    }
}

/// Markers and body root of a figure, from the prepared problem.
pub fn figure_markers(prepared: Option<&Prepared>, figure: Figure) -> (Option<&MarkerSet>, usize) {
    match prepared {
        Some(p) if figure.is_source() => (Some(&p.source().markers), p.source().body_root),
        Some(p) => (Some(&p.target().markers), p.target().body_root),
        None => (None, 0),
    }
}

/// B' at the selected constraint's frame with the constraint's joint angles applied, so
/// an edit shows on the character before the re-solve. The body root's angles are
/// heading-free and left to the solve.
pub fn constraint_preview(state: &super::AppState) -> Option<Clip> {
    let i = state.selection().constraint()?;
    let c = state.project().document().constraints.get(i)?;
    let clip = state.solve().result_clip()?;
    if state.current_frame() != c.frame || c.frame >= clip.frame_count() {
        return None;
    }
    let p = state.solve().prepared()?;
    let mean = p.problem().mean_pose_b.as_slice();
    let dofs = motion_engine::constraints::to_dof_constraints(
        std::slice::from_ref(c),
        p.target(),
        p.problem().frames(),
        mean,
    )
    .ok()?;
    let mut q = mean.to_vec();
    for &(d, v) in &dofs.first()?.values {
        if let Some(slot) = q.get_mut(d) {
            *slot = v;
        }
    }
    let mut pose = clip.poses[c.frame].clone();
    for name in c.joints.keys() {
        let Some(j) = p.target().skeleton.find(name) else {
            continue;
        };
        if j != p.target().body_root && j < pose.rotations.len() {
            pose.rotations[j] = p.target().joint_rotation(&q, j);
        }
    }
    Some(Clip {
        name: clip.name.clone(),
        skeleton: clip.skeleton.clone(),
        fps: clip.fps,
        poses: vec![pose],
        mesh: clip.mesh.clone(),
    })
}
