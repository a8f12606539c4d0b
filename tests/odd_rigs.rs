//! No panic on any valid rig: the whole pipeline (`pipeline::run`, as the CLI's
//! `transfer` runs it) onto every rig and take in ../shared/data as target B, and onto
//! odd rigs built here (a single chain, a star of eight legs, two joints, 500 joints,
//! every joint translating, Z-up, metres, UUID-like names, an up-axis node at the
//! origin), with A / A' = the Bandai normal / old walks. Each must give Ok or a clear
//! error; a panic fails the test naming the rig. Clips are cut short to keep it fast.

mod common;

use glam::{DQuat, DVec3};
use motion_engine::clip::Clip;
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::math::{Axis, EulerOrder};
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use motion_engine::skeleton::{Channel, Joint, Pose, Skeleton};
use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

const FPS: f64 = 30.0;
const FRAMES: usize = 30;

fn settings(components: Option<usize>) -> PipelineSettings {
    let mut s = PipelineSettings::default();
    s.transfer.max_iterations = 4;
    s.components = components;
    s
}

/// Bandai normal and old walks, cut to one second.
fn source(dir: &Path) -> (Clip, Clip) {
    let load = |style: &str| {
        let path = dir.join(format!("human/bandai1_walk_{style}_001.bvh"));
        load_clip(&path, &ImportOptions::default())
            .unwrap()
            .trimmed_secs(0.0, 1.0)
    };
    (load("normal"), load("old"))
}

#[derive(Debug)]
enum Outcome {
    Solved { dofs: usize, components: usize },
    Refused(String),
}

/// The whole pipeline onto `target`; a panic becomes `Err` with its message.
fn transfer(
    a: &Clip,
    a_new: &Clip,
    target: &Clip,
    components: Option<usize>,
) -> Result<Outcome, String> {
    let request = TransferRequest {
        source: a.clone(),
        source_new: a_new.clone(),
        target: target.clone(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: settings(components),
    };
    let run = catch_unwind(AssertUnwindSafe(|| {
        pipeline::run(&request, |_| ControlFlow::Continue(()))
    }));
    match run {
        Ok(Ok(outcome)) => {
            let finite = outcome
                .clip
                .poses
                .iter()
                .all(|p| p.translations.iter().all(|t| t.is_finite()));
            if !finite {
                return Err("B' has non-finite joint positions".into());
            }
            Ok(Outcome::Solved {
                dofs: outcome.prepared.target().dof_count(),
                components: outcome.prepared.problem().components(),
            })
        }
        Ok(Err(e)) => {
            let message = e.to_string();
            if message.trim().is_empty() {
                Err("an error without a message".into())
            } else {
                Ok(Outcome::Refused(message))
            }
        }
        Err(panic) => Err(panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_string()))
            .map_or_else(|| "panicked".into(), |m| format!("panicked: {m}"))),
    }
}

#[test]
fn every_rig_in_the_data_set_transfers_or_says_why() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let (a, a_new) = source(&mocap);
    let mut files = Vec::new();
    common::clip_files(&mocap.join("../rigs"), &mut files);
    common::clip_files(&mocap, &mut files);
    assert!(files.len() >= 15, "found only {files:?}");
    let mut failures = Vec::new();
    for path in &files {
        let clip = load_clip(path, &ImportOptions::default())
            .unwrap_or_else(|e| panic!("{} must load: {e}", path.display()));
        let target = clip.trimmed_secs(0.0, 1.5);
        match transfer(&a, &a_new, &target, None) {
            Ok(outcome) => println!("{}: {outcome:?}", path.display()),
            Err(e) => failures.push(format!("{}: {e}", path.display())),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A rig under construction: joints with their animation.
struct Rig {
    joints: Vec<Joint>,
    /// Per joint: whether its translation is animated.
    translating: Vec<bool>,
}

fn rot_channels() -> Vec<Channel> {
    EulerOrder::ZXY
        .0
        .iter()
        .map(|&a| Channel::Rotation(a))
        .collect()
}

impl Rig {
    fn new() -> Rig {
        Rig {
            joints: Vec::new(),
            translating: Vec::new(),
        }
    }

    /// Adds a joint with three rotation channels (none for an end site); returns it.
    fn add(&mut self, parent: Option<usize>, offset: [f64; 3], end_site: bool) -> usize {
        let position = parent.is_none();
        let mut channels = Vec::new();
        if position {
            channels.extend([Axis::X, Axis::Y, Axis::Z].map(Channel::Position));
        }
        if !end_site {
            channels.extend(rot_channels());
        }
        self.joints.push(Joint {
            name: format!("joint{}", self.joints.len()),
            parent,
            offset: DVec3::from(offset),
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            rotation_order: (!end_site).then_some(EulerOrder::ZXY),
            channels,
            end_site,
        });
        self.translating.push(position);
        self.joints.len() - 1
    }

    /// A static helper joint without channels.
    fn add_static(&mut self, parent: usize, offset: [f64; 3]) -> usize {
        let j = self.add(Some(parent), offset, false);
        self.joints[j].channels.clear();
        self.joints[j].rotation_order = None;
        j
    }

    /// Every joint translates (position channels on all, varying).
    fn all_translating(mut self) -> Rig {
        for j in &mut self.joints {
            if !j.has_position_channels() {
                let mut c: Vec<Channel> =
                    [Axis::X, Axis::Y, Axis::Z].map(Channel::Position).to_vec();
                c.extend(j.channels.iter().copied());
                j.channels = c;
            }
        }
        self.translating = vec![true; self.joints.len()];
        self
    }

    /// A walk-like clip: the roots travel along +Z and bob, every rotating joint swings
    /// with its own phase, translating joints wobble about their offsets.
    fn clip(self, name: &str) -> Clip {
        let skeleton = Skeleton {
            joints: self.joints,
            metres_per_unit: 0.01,
        };
        let omega = 2.0 * std::f64::consts::PI * 1.5;
        let poses = (0..FRAMES)
            .map(|t| {
                let time = t as f64 / FPS;
                let mut pose: Pose = skeleton.rest_pose();
                for (j, joint) in skeleton.joints.iter().enumerate() {
                    let phase = omega * time + 0.7 * j as f64;
                    if joint.rotation_order.is_some() {
                        pose.rotations[j] = joint.rest_rotation
                            * DQuat::from_rotation_x(0.4 * phase.sin())
                            * DQuat::from_rotation_z(0.15 * phase.cos());
                    }
                    if self.translating[j] {
                        let wobble = 0.05 * joint.offset.length().max(1.0);
                        pose.translations[j] += DVec3::new(0.0, wobble * phase.sin(), 0.0);
                        if joint.parent.is_none() {
                            pose.translations[j].z += 60.0 * time;
                        }
                    }
                }
                pose
            })
            .collect();
        Clip {
            name: name.into(),
            skeleton,
            fps: FPS,
            poses,
            mesh: None,
        }
    }
}

/// A biped of 22 joints (and 4 end sites) in centimetres, hips at 90.
fn biped() -> Rig {
    let mut r = Rig::new();
    let hips = r.add(None, [0.0, 90.0, 0.0], false);
    let spine = r.add(Some(hips), [0.0, 10.0, 0.0], false);
    let chest = r.add(Some(spine), [0.0, 20.0, 0.0], false);
    let neck = r.add(Some(chest), [0.0, 20.0, 0.0], false);
    let head = r.add(Some(neck), [0.0, 10.0, 0.0], false);
    r.add(Some(head), [0.0, 10.0, 0.0], true);
    for side in [1.0, -1.0] {
        let shoulder = r.add(Some(chest), [10.0 * side, 15.0, 0.0], false);
        let elbow = r.add(Some(shoulder), [0.0, -25.0, 0.0], false);
        let wrist = r.add(Some(elbow), [0.0, -25.0, 0.0], false);
        r.add(Some(wrist), [0.0, -8.0, 0.0], true);
    }
    for side in [1.0, -1.0] {
        let hip = r.add(Some(hips), [8.0 * side, -5.0, 0.0], false);
        let knee = r.add(Some(hip), [0.0, -40.0, 0.0], false);
        let ankle = r.add(Some(knee), [0.0, -40.0, 0.0], false);
        let toe = r.add(Some(ankle), [0.0, -5.0, 10.0], false);
        r.add(Some(toe), [0.0, 0.0, 5.0], true);
    }
    r
}

fn single_chain() -> Rig {
    let mut r = Rig::new();
    let mut prev = r.add(None, [0.0, 100.0, 0.0], false);
    for _ in 0..11 {
        prev = r.add(Some(prev), [0.0, -8.0, -3.0], false);
    }
    r.add(Some(prev), [0.0, -5.0, 0.0], true);
    r
}

fn star_of_eight_legs() -> Rig {
    let mut r = Rig::new();
    let body = r.add(None, [0.0, 30.0, 0.0], false);
    for k in 0..8 {
        let angle = (k as f64 + 0.5) * std::f64::consts::FRAC_PI_4;
        let (s, c) = angle.sin_cos();
        let hip = r.add(Some(body), [10.0 * c, 0.0, 10.0 * s], false);
        let knee = r.add(Some(hip), [20.0 * c, 10.0, 20.0 * s], false);
        r.add(Some(knee), [10.0 * c, -40.0, 10.0 * s], true);
    }
    r
}

fn two_joints() -> Rig {
    let mut r = Rig::new();
    let root = r.add(None, [0.0, 50.0, 0.0], false);
    r.add(Some(root), [0.0, -50.0, 10.0], true);
    r
}

/// Seven body DOFs (root height, root and one joint's three angles): fewer than the
/// ten components a human walk keeps.
fn seven_dofs() -> Rig {
    let mut r = Rig::new();
    let root = r.add(None, [0.0, 50.0, 0.0], false);
    let leg = r.add(Some(root), [0.0, -25.0, 0.0], false);
    r.add(Some(leg), [0.0, -25.0, 10.0], true);
    r
}

/// The biped with 478 static helper joints (no channels), 500 joints in all.
fn five_hundred_joints() -> Rig {
    let mut r = biped();
    let body = r.joints.len();
    let mut k = 0;
    while r.joints.len() < 500 {
        let parent = (k * 7) % body;
        r.add_static(parent, [1.0, 1.0, (k % 5) as f64]);
        k += 1;
    }
    r
}

/// UUID-like joint names (deterministic).
fn uuid_names(mut clip: Clip) -> Clip {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    for j in &mut clip.skeleton.joints {
        let mut hex = String::new();
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            hex.push_str(&format!("{:08x}", state as u32));
        }
        j.name = format!(
            "{}-{}-{}-{}-{}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        );
    }
    clip
}

/// Units of metres: every length divided by 100.
fn in_metres(mut clip: Clip) -> Clip {
    for j in &mut clip.skeleton.joints {
        j.offset *= 0.01;
    }
    for p in &mut clip.poses {
        for t in &mut p.translations {
            *t *= 0.01;
        }
    }
    clip.skeleton.metres_per_unit = 1.0;
    clip
}

/// The same clip as a Z-up file would hold it (the reverse of `z_up_to_y_up`).
fn z_up(clip: &Clip) -> Clip {
    clip.turned_about_x(std::f64::consts::FRAC_PI_2)
}

/// A Z-up body under an up-axis node at the origin that turns it Y-up, every joint
/// (the node too) carrying varying translations.
fn up_axis_node_all_translating() -> Clip {
    let body = z_up(&biped().all_translating().clip("up-axis"));
    let mut joints = vec![Joint {
        name: "up".into(),
        parent: None,
        offset: DVec3::ZERO,
        rest_rotation: DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
        scale: 1.0,
        channels: [Axis::X, Axis::Y, Axis::Z]
            .map(Channel::Position)
            .into_iter()
            .chain(rot_channels())
            .collect(),
        rotation_order: Some(EulerOrder::ZXY),
        end_site: false,
    }];
    joints.extend(body.skeleton.joints.iter().cloned().map(|mut j| {
        j.parent = Some(j.parent.map_or(0, |p| p + 1));
        j
    }));
    let up_rest = joints[0].rest_rotation;
    let poses = body
        .poses
        .iter()
        .enumerate()
        .map(|(t, p)| {
            let mut translations = vec![DVec3::new(0.0, 0.0, 1e-3 * (t as f64).sin())];
            translations.extend(p.translations.iter().copied());
            let mut rotations = vec![up_rest];
            rotations.extend(p.rotations.iter().copied());
            Pose {
                translations,
                rotations,
            }
        })
        .collect();
    Clip {
        name: "up-axis node".into(),
        skeleton: Skeleton {
            joints,
            metres_per_unit: 0.01,
        },
        fps: FPS,
        poses,
        mesh: None,
    }
}

#[test]
fn odd_rigs_transfer_or_say_why() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let (a, a_new) = source(&mocap);
    let biped_clip = biped().clip("biped");
    // (rig, clip, must it solve?)
    let rigs: Vec<(&str, Clip, bool)> = vec![
        ("biped", biped_clip.clone(), true),
        ("single chain", single_chain().clip("chain"), false),
        ("star of 8 legs", star_of_eight_legs().clip("star"), false),
        ("2 joints (4 DOFs)", two_joints().clip("two"), true),
        ("7 DOFs", seven_dofs().clip("seven"), true),
        ("500 joints", five_hundred_joints().clip("500"), true),
        (
            "every joint translating",
            biped().all_translating().clip("translating"),
            true,
        ),
        ("Z-up, read as Y-up", z_up(&biped_clip), false),
        ("Z-up, turned Y-up", z_up(&biped_clip).z_up_to_y_up(), true),
        ("metres", in_metres(biped_clip.clone()), true),
        ("UUID-like names", uuid_names(biped_clip.clone()), true),
        (
            "up-axis node, every joint translating",
            up_axis_node_all_translating(),
            true,
        ),
    ];
    let mut failures = Vec::new();
    for (name, clip, must_solve) in &rigs {
        clip.skeleton.validate().unwrap();
        // More components than the smallest rigs have DOFs: the pipeline must cap L.
        match transfer(&a, &a_new, clip, Some(10)) {
            Ok(Outcome::Solved { dofs, components }) => {
                println!("{name}: solved, {dofs} body DOFs, L = {components}");
                if components > dofs {
                    failures.push(format!("{name}: L = {components} > {dofs} DOFs"));
                }
            }
            Ok(Outcome::Refused(message)) => {
                println!("{name}: refused: {message}");
                if *must_solve {
                    failures.push(format!("{name}: should solve, but: {message}"));
                }
            }
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The solver itself survives a problem with more components than DOFs (L > d, as a
/// hand-built problem or an old session could give it): only d columns of F can be
/// orthogonal and non-zero, the others stay zero.
#[test]
fn the_solver_survives_more_components_than_dofs() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let (a, a_new) = source(&mocap);
    for linear_initial_guess in [true, false] {
        let mut s = settings(None);
        s.transfer.linear_initial_guess = linear_initial_guess;
        let request = TransferRequest {
            source: a.clone(),
            source_new: a_new.clone(),
            target: two_joints().clip("two"),
            target_has_example: true,
            pairs: Vec::new(),
            constraints: Vec::new(),
            settings: s,
        };
        let mut problem = pipeline::prepare(&request).unwrap().problem().clone();
        let (d, k) = (problem.dofs(), problem.eigenmotion.ncols());
        let l = problem.components();
        assert!(l <= d, "the pipeline caps L = {l} by d = {d}");
        // Ten components over four DOFs.
        problem.eigenmotion = nalgebra::DMatrix::from_fn(10, k, |r, t| {
            problem.eigenmotion[(r % l, t)] * (1.0 + r as f64) + 1e-3 * ((r * 31 + t) as f64).sin()
        });
        let result = catch_unwind(AssertUnwindSafe(|| {
            motion_engine::transfer::solve(&problem, |_| ControlFlow::Continue(()))
        }))
        .expect("the solver must not panic when L > d");
        let f = &result.solution.coordinations;
        assert_eq!(f.shape(), (d, 10));
        assert!(f.iter().all(|v| v.is_finite()) && result.terms.total.is_finite());
        let live: Vec<usize> = (0..10).filter(|&c| f.column(c).norm() > 1e-12).collect();
        assert!(
            live.len() <= d,
            "{} non-zero columns over {d} DOFs",
            live.len()
        );
        for (i, &p) in live.iter().enumerate() {
            for &q in &live[i + 1..] {
                let cos = f.column(p).dot(&f.column(q)) / (f.column(p).norm() * f.column(q).norm());
                assert!(cos.abs() < 1e-6, "columns {p} and {q}: cos {cos}");
            }
        }
    }
}

/// The body parts of the generated rigs come from their topology and rest pose, not
/// from their (here deliberately unnatural, unmirrored) motion: the biped's legs pair at
/// the hips and its arms at the chest however it is turned, scaled, named or rooted;
/// the star's eight legs make four pairs.
#[test]
fn odd_rigs_get_their_limb_pairs() {
    use motion_engine::character::Character;
    use motion_engine::correspondence::structure::BodyStructure;
    let biped_clip = biped().clip("biped");
    let bipeds = [
        ("biped", biped_clip.clone(), 0),
        (
            "every joint translating",
            biped().all_translating().clip("t"),
            0,
        ),
        ("Z-up, turned Y-up", z_up(&biped_clip).z_up_to_y_up(), 0),
        ("metres", in_metres(biped_clip.clone()), 0),
        ("UUID-like names", uuid_names(biped_clip.clone()), 0),
        ("up-axis node", up_axis_node_all_translating(), 1),
    ];
    for (name, clip, hips) in bipeds {
        let (c, a) = Character::from_example(&clip, FPS).unwrap();
        assert_eq!(c.body_root, hips, "{name}: body root");
        let s = BodyStructure::new(&c, &a.markers);
        let pairs: Vec<(usize, usize)> = s
            .limb_pairs
            .iter()
            .map(|(idx, p)| (s.spine[*idx] - hips, p[0] - hips))
            .collect();
        // Legs at the hips, arms at the chest; the right ones (hip 19, shoulder 10,
        // at −x as the biped walks along +Z) on side −1.
        assert_eq!(pairs, vec![(0, 19), (2, 10)], "{name}: {:?}", s.limb_pairs);
    }
    let (c, a) = Character::from_example(&star_of_eight_legs().clip("star"), FPS).unwrap();
    let s = BodyStructure::new(&c, &a.markers);
    assert_eq!(s.limb_pairs.len(), 4, "{:?}", s.limb_pairs);
    assert!(s.appendages.is_empty(), "{:?}", s.appendages);
}
