//! Body root and body parts on rigs the engine was not built around (issue 9): the same
//! on every take of a rig, never a foot control, blind to names, and right on the three
//! MANN dog takes (labels from names are the ground truth of the evaluation only).

mod common;

use motion_analogies::evaluate::{rig_correspondence, rig_row, RIG_TAKES};
use motion_engine::character::Character;
use motion_engine::clip::Clip;
use motion_engine::correspondence::Match;
use motion_engine::import::{load_clip, load_clip_with_animations, ImportOptions};
use motion_engine::pipeline::{self, PipelineSettings};
use std::path::Path;

fn load(path: &Path, animation: Option<&str>) -> Clip {
    let options = ImportOptions {
        animation: animation.map(Into::into),
        ..Default::default()
    };
    load_clip(path, &options).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn bandai_normal(mocap: &Path) -> Clip {
    load(&mocap.join("human/bandai1_walk_normal_001.bvh"), None)
}

#[test]
fn the_three_dog_takes_get_their_body_parts_right() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let human = bandai_normal(&mocap);
    let dir = mocap.join("quadruped");
    let takes = [
        (
            "dog_mann_D1_007_KAN01_001_walk.bvh",
            load(&dir.join("dog_mann_D1_007_KAN01_001_walk.bvh"), None).trimmed_secs(1.6, 9.4),
        ),
        (
            "dog_mann_D1_009_KAN01_002_trot.bvh",
            load(&dir.join("dog_mann_D1_009_KAN01_002_trot.bvh"), None),
        ),
        (
            "dog_mann_D1_010_KAN01_004_canter.bvh",
            load(&dir.join("dog_mann_D1_010_KAN01_004_canter.bvh"), None),
        ),
    ];
    for (file, dog) in &takes {
        let row = rig_correspondence(&human, dog, file).unwrap();
        println!(
            "{file}: {}/{} matched, accuracy {:.3}",
            row.matched, row.eligible, row.accuracy
        );
        assert!(
            row.accuracy >= 0.95,
            "{file}: label accuracy {:.3} < 0.95",
            row.accuracy
        );
        // Four legs, spine, neck and head: moving markers with a counterpart on the human
        // find a partner (the tail has none).
        assert!(
            row.matched as f64 >= 0.9 * row.eligible as f64,
            "{file}: only {}/{} matched",
            row.matched,
            row.eligible
        );
    }
}

fn rigs(mocap: &Path) -> Vec<std::path::PathBuf> {
    [
        "quadruped/quaternius_farm_cow.glb",
        "quadruped/quaternius_rat.glb",
        "quadruped/quaternius_wolf.glb",
        "humanoid/quaternius_casual_male.glb",
    ]
    .iter()
    .map(|f| mocap.join("../rigs").join(f))
    .collect()
}

#[test]
fn every_take_of_a_rig_has_the_same_body_root_and_it_holds_the_body() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    for path in rigs(&mocap) {
        let (_, animations) = load_clip_with_animations(&path, &ImportOptions::default()).unwrap();
        assert!(animations.len() >= 4, "{}", path.display());
        let mut roots = Vec::new();
        for animation in &animations {
            let clip = load(&path, Some(animation)).resampled(30.0);
            let character = Character::new(clip.skeleton.clone(), Some(&clip));
            character
                .analyze(&clip)
                .unwrap_or_else(|e| panic!("{} {animation}: {e}", path.display()));
            // The body, not a foot control: at least half of the skeleton below it.
            let below = (0..clip.skeleton.len())
                .filter(|&j| clip.skeleton.is_descendant(j, character.body_root))
                .count();
            assert!(
                2 * below >= clip.skeleton.len(),
                "{} {animation}: only {below} of {} joints below the body root",
                path.display(),
                clip.skeleton.len()
            );
            roots.push(character.body_root);
            // Without its mesh every joint counts as deforming; the IK targets and
            // poles are still recognised as controls (the wolf's unweighted root bone
            // `Body`, which moves in most takes, then passes for the body: not checked).
            if !path.ends_with("quaternius_wolf.glb") {
                let mut bare = clip.clone();
                bare.mesh = None;
                let without = Character::new(bare.skeleton.clone(), Some(&bare));
                assert_eq!(
                    without.body_root,
                    character.body_root,
                    "{} {animation}: without its mesh",
                    path.display()
                );
            }
        }
        assert!(
            roots.iter().all(|&r| r == roots[0]),
            "{}: body roots {roots:?} over {animations:?}",
            path.display()
        );
    }
}

/// Every joint renamed to a UUID-like string (deterministic).
fn renamed(mut clip: Clip, seed: u64) -> Clip {
    let mut state = seed | 1;
    for j in &mut clip.skeleton.joints {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        j.name = format!("{:016x}-{:08x}", state, state.rotate_left(17) as u32);
    }
    clip
}

fn matches(source: &Clip, target: &Clip) -> (usize, Vec<Match>) {
    let settings = PipelineSettings::default();
    let (ca, aa) = Character::from_example(source, settings.fps).unwrap();
    let (cb, ab) = Character::from_example(target, settings.fps).unwrap();
    let c = pipeline::correspond(&ca, &aa, &cb, Some(&ab), &[], &settings.correspondence).unwrap();
    (cb.body_root, c.matches)
}

#[test]
fn names_never_matter() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let human = bandai_normal(&mocap).trimmed_secs(0.0, 3.0);
    let mut targets: Vec<(String, Clip)> = rigs(&mocap)
        .iter()
        .map(|p| {
            let (_, animations) = load_clip_with_animations(p, &ImportOptions::default()).unwrap();
            let walk = animations.iter().find(|a| a.ends_with("Walk")).unwrap();
            (format!("{} {walk}", p.display()), load(p, Some(walk)))
        })
        .collect();
    let canter = mocap.join("quadruped/dog_mann_D1_010_KAN01_004_canter.bvh");
    targets.push((canter.display().to_string(), load(&canter, None)));
    assert!(
        targets.len() >= 3,
        "{:?}",
        targets.iter().map(|t| &t.0).collect::<Vec<_>>()
    );
    for (k, (name, target)) in targets.iter().enumerate() {
        let (root, expected) = matches(&human, target);
        let (root2, got) = matches(
            &renamed(human.clone(), 7 + k as u64),
            &renamed(target.clone(), 1000 + k as u64),
        );
        assert_eq!(root, root2, "{name}: body root changed with the names");
        assert!(!expected.is_empty(), "{name}: nothing matched");
        assert_eq!(
            expected, got,
            "{name}: correspondence changed with the names"
        );
    }
}

/// Spine, limb pairs (in order, each as a set: sides follow the travel direction) and
/// appendages, by joint index.
type Parts = (Vec<usize>, Vec<(usize, [usize; 2])>, Vec<(usize, usize)>);

fn parts(clip: &Clip) -> Parts {
    use motion_engine::correspondence::structure::BodyStructure;
    let (c, a) = Character::from_example(clip, 30.0).unwrap();
    let s = BodyStructure::new(&c, &a.markers);
    let pairs = s
        .limb_pairs
        .iter()
        .map(|&(idx, [x, y])| (s.spine[idx], [x.min(y), x.max(y)]))
        .collect();
    let appendages = s
        .appendages
        .iter()
        .map(|&(idx, j)| (s.spine[idx], j))
        .collect();
    (s.spine, pairs, appendages)
}

#[test]
fn every_take_of_a_rig_has_the_same_body_parts() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let mut rigs: Vec<(String, Vec<Clip>)> = rigs(&mocap)
        .iter()
        .map(|path| {
            let (_, animations) =
                load_clip_with_animations(path, &ImportOptions::default()).unwrap();
            let clips = animations.iter().map(|a| load(path, Some(a))).collect();
            (path.display().to_string(), clips)
        })
        .collect();
    let dog = |f: &str| load(&mocap.join("quadruped").join(f), None);
    rigs.push((
        "MANN dog".into(),
        vec![
            dog("dog_mann_D1_007_KAN01_001_walk.bvh").trimmed_secs(1.6, 9.4),
            dog("dog_mann_D1_009_KAN01_002_trot.bvh"),
            dog("dog_mann_D1_010_KAN01_004_canter.bvh"),
        ],
    ));
    for (name, clips) in &rigs {
        let first = parts(&clips[0]);
        assert!(first.1.len() >= 2, "{name}: {first:?}");
        for clip in &clips[1..] {
            assert_eq!(
                parts(clip),
                first,
                "{name}: {} vs {}",
                clip.name,
                clips[0].name
            );
        }
    }
}

/// Issue 9's goal on every rig of `RIG_TAKES`, not only on the mean: label accuracy
/// ≥ 0.95 on humanoids and ≥ 0.90 on the others, and coverage (matched / eligible: moving
/// markers whose labelled part has a counterpart on the human) ≥ 0.90. The farm cow's and
/// the rat's torso bones, which run beside the spine, must be matched; tails need not be.
#[test]
fn every_rig_meets_the_coverage_and_accuracy_goals() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let human = bandai_normal(&mocap);
    let data = mocap.parent().unwrap();
    for take in RIG_TAKES {
        let row = rig_row(&human, data, take);
        assert!(row.error.is_none(), "{}: {:?}", row.rig, row.error);
        let coverage = row.matched as f64 / row.eligible.max(1) as f64;
        let goal = if take.1.contains("humanoid") {
            0.95
        } else {
            0.90
        };
        println!(
            "{}: {}/{} matched, accuracy {:.3}",
            row.rig, row.matched, row.eligible, row.accuracy
        );
        assert!(row.eligible > 0, "{}: nothing eligible", row.rig);
        assert!(
            coverage >= 0.90,
            "{}: coverage {}/{} < 0.90",
            row.rig,
            row.matched,
            row.eligible
        );
        assert!(
            row.accuracy >= goal,
            "{}: label accuracy {:.3} < {goal}",
            row.rig,
            row.accuracy
        );
    }
}

/// The take played backwards: the body walks backwards, facing where it faced.
fn backwards(clip: &Clip) -> Clip {
    let mut c = clip.clone();
    c.poses.reverse();
    c.name = format!("{} backwards", clip.name);
    c
}

/// Limb pairs with their sides, by joint index.
fn sided_pairs(clip: &Clip) -> Vec<(usize, [usize; 2])> {
    use motion_engine::correspondence::structure::BodyStructure;
    let (c, a) = Character::from_example(clip, 30.0).unwrap();
    BodyStructure::new(&c, &a.markers).limb_pairs
}

/// Left and right come from the body's own front (its head end, or where its feet
/// point), not from the direction of travel: a take played backwards, and the MANN dog
/// lying before its walk, keep the sides of the forward walk, and the correspondence onto
/// a backward trot stays right. (The casual man's legs end at the knees, its feet being
/// IK controls outside the body: its sides follow the way its shins' tips swing, which
/// a take played backwards turns around.)
#[test]
fn backward_and_lying_takes_keep_their_sides() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let rigs = mocap.join("../rigs");
    let walk = load(
        &mocap.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh"),
        None,
    );
    let takes = vec![
        bandai_normal(&mocap),
        walk.trimmed_secs(1.6, 9.4),
        load(
            &mocap.join("quadruped/dog_mann_D1_009_KAN01_002_trot.bvh"),
            None,
        ),
        load(&rigs.join("humanoid/xia_normal_walk.bvh"), None),
        load(&rigs.join("quadruped/quaternius_wolf.glb"), Some("Walk")),
        load(
            &rigs.join("quadruped/quaternius_farm_cow.glb"),
            Some("Armature|Armature|Walk"),
        ),
        load(&rigs.join("quadruped/quaternius_rat.glb"), Some("Rat_Walk")),
    ];
    for clip in &takes {
        let forward = sided_pairs(clip);
        assert!(forward.len() >= 2, "{}: {forward:?}", clip.name);
        assert_eq!(
            sided_pairs(&backwards(clip)),
            forward,
            "{}: sides changed when walking backwards",
            clip.name
        );
    }
    let lying = walk.trimmed_secs(0.0, 1.6);
    assert_eq!(
        sided_pairs(&lying),
        sided_pairs(&takes[1]),
        "the dog lying has other sides than walking"
    );
    let human = &takes[0];
    let trot = backwards(&takes[2]);
    let row = rig_correspondence(human, &trot, "dog_mann_D1_009_KAN01_002_trot.bvh").unwrap();
    assert!(
        row.accuracy >= 0.95,
        "backward trot: label accuracy {:.3}",
        row.accuracy
    );
}
