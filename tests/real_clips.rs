//! Import and analysis on the real motion capture in ../shared/data.
mod common;

use motion_engine::character::Character;
use motion_engine::import::{load_clip, ImportOptions};

#[test]
fn every_bvh_in_the_data_set_loads() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let mut count = 0;
    for sub in ["human", "quadruped"] {
        for entry in std::fs::read_dir(dir.join(sub)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "bvh") {
                let clip = load_clip(&path, &ImportOptions::default()).unwrap();
                // Takes of a second (a single stride, as bandai1_walk_normal_002) too.
                assert!(
                    clip.frame_count() >= 30 && !clip.is_static(),
                    "{}",
                    path.display()
                );
                assert!(
                    [30.0, 60.0, 120.0].contains(&clip.fps),
                    "{} at {}",
                    path.display(),
                    clip.fps
                );
                count += 1;
            }
        }
    }
    assert!(count >= 12, "found {count} BVH files");
}

#[test]
fn bandai_feet_reach_the_floor_and_dog_hips_are_near_41_cm() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let human = load_clip(
        &dir.join("human/bandai1_walk_normal_001.bvh"),
        &ImportOptions::default(),
    )
    .unwrap();
    let toe = human.skeleton.find("Toes_L").unwrap();
    let min_toe = human
        .world_positions()
        .iter()
        .map(|p| p[toe].y)
        .fold(f64::MAX, f64::min);
    assert!(
        (-1.0..6.0).contains(&min_toe),
        "lowest left toe {min_toe} cm"
    );
    let dog = load_clip(
        &dir.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh"),
        &ImportOptions::default(),
    )
    .unwrap();
    let dog = dog.trimmed_secs(1.6, 9.4).resampled(30.0);
    let hips = dog.skeleton.find("Hips").unwrap();
    let positions = dog.world_positions();
    let mean_hips = positions.iter().map(|p| p[hips].y).sum::<f64>() / positions.len() as f64;
    assert!(
        (35.0..50.0).contains(&mean_hips),
        "dog hips at {mean_hips} cm"
    );
    let ch = Character::new(dog.skeleton.clone(), Some(&dog));
    let a = ch.analyze(&dog).unwrap();
    eprintln!(
        "dog: dofs {} markers {} h {:.1} speed {:.2} h/s travel {:.2}",
        ch.dof_count(),
        ch.markers.len(),
        a.h,
        a.mean_speed_h_per_sec(),
        a.travel_angle
    );
    assert_eq!(ch.dof_count(), 64);
    assert!((a.h - 40.0).abs() < 6.0);
    // Round trip: body DOFs back to a pose give the same marker positions.
    let q: Vec<f64> = a.body_dofs.column(10).iter().copied().collect();
    let pose = ch.pose_from_body_dofs(&q, a.heading[10], a.root_ground[10], a.h, a.ground_height);
    let w0 = dog.world_transforms(10);
    let w1 = dog.skeleton.world_transforms(&pose);
    for (x, y) in w0.iter().zip(&w1) {
        assert!(
            (x.position - y.position).length() < 1e-6 * a.h,
            "{:?} vs {:?}",
            x.position,
            y.position
        );
    }
}
