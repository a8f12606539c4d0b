//! Control bones follow (issue: any rig): on the farm cow, whose foot IK controls are
//! extra roots outside the body, the controls of B' move with the solved legs.

mod common;

use motion_analogies::evaluate;
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use std::ops::ControlFlow;

#[test]
fn the_cows_foot_controls_follow_its_solved_legs() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let cow_file = dir.join("../rigs/quadruped/quaternius_farm_cow.glb");
    if !cow_file.is_file() {
        common::missing(&cow_file.display().to_string(), "the shared rigs");
        return;
    }
    let cow = load_clip(
        &cow_file,
        &ImportOptions {
            animation: Some("Armature|Armature|Walk".into()),
            ..Default::default()
        },
    )
    .unwrap();
    let request = TransferRequest {
        source: evaluate::bandai(&dir, "normal").unwrap(),
        source_new: evaluate::bandai(&dir, "old").unwrap(),
        target: cow.clone(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let o = pipeline::run(&request, |_| ControlFlow::Continue(())).unwrap();
    let p = &o.prepared;
    let sk = &p.target().skeleton;
    let followers = &p.followers().list;
    assert!(
        followers.len() >= 4,
        "the cow's four foot controls follow its legs: {:?}",
        followers
            .iter()
            .map(|f| (&sk.joints[f.joint].name, &sk.joints[f.leader].name))
            .collect::<Vec<_>>()
    );
    let h = p.target_scale();
    for f in followers {
        println!(
            "{} follows {}",
            sk.joints[f.joint].name, sk.joints[f.leader].name
        );
    }
    for f in followers {
        assert!(!sk.is_descendant(f.joint, p.target().body_root));
        assert!(sk.is_descendant(f.leader, p.target().body_root));
        // In B' the control keeps its place at its leader, and so moves with the legs.
        let relative: Vec<_> = (0..o.clip.frame_count())
            .map(|t| {
                let w = o.clip.world_transforms(t);
                w[f.leader].rotation.inverse() * (w[f.joint].position - w[f.leader].position)
            })
            .collect();
        let spread = relative
            .iter()
            .map(|x| (*x - relative[0]).length())
            .fold(0.0, f64::max);
        assert!(
            spread < 1e-6 * h,
            "{} drifts from its leader by {spread}",
            sk.joints[f.joint].name
        );
        let first = o.clip.world_transforms(0)[f.joint].position;
        let travelled = (0..o.clip.frame_count())
            .map(|t| (o.clip.world_transforms(t)[f.joint].position - first).length())
            .fold(0.0, f64::max);
        assert!(
            travelled > 0.1 * h,
            "{} stays put in B' ({travelled:.3} units)",
            sk.joints[f.joint].name
        );
    }
}
