//! Bringing clips into the slots: files (the same code path for a drop and for
//! File → Open) and the built-in demo cases. Runs on a task thread; the session is
//! only touched when a load succeeds.

use super::session::{ClipOrigin, ClipSource, Document, Slot};
use anyhow::{Context, Result};
use motion_engine::clip::Clip;
use motion_engine::import::{self, ImportOptions};
use std::sync::Arc;

/// A clip in a slot, with where it came from.
#[derive(Clone)]
pub struct LoadedClip {
    pub clip: Arc<Clip>,
    pub source: ClipSource,
    /// The file's animation names (glTF, FBX), for the chooser.
    pub animations: Vec<String>,
    /// The index in `animations` of the one read (without a choice, the first that
    /// moves).
    pub animation: Option<usize>,
    /// What the reader chose, repaired or left out, for the card.
    pub notes: Vec<String>,
    /// Whether the clip holds one pose (`Clip::is_static`), found once at load.
    pub is_static: bool,
    /// Body scale in metres (for the slot card and viewport spacing).
    pub body_scale_m: f64,
    pub dofs: usize,
    /// What unit the file was read in, and why.
    pub units: String,
    /// How the clip walks (speed, stride period), for the card.
    pub gait: Option<motion_engine::locomotion::gait::Gait>,
    /// Where the motion changes within the take (more than one: the card lists them).
    pub segments: Vec<motion_engine::locomotion::segments::Segment>,
    /// The parts of the whole take, when the slot reads only one of them
    /// (`ClipSource::range_secs`): what the card's Part chooser offers.
    pub take_segments: Vec<motion_engine::locomotion::segments::Segment>,
    /// A body made for a clip that brings no mesh (BVH, the demo characters): what
    /// the viewport draws for it; the clip itself (and so an export) is unchanged.
    pub body: Option<Arc<BodyMesh>>,
}

/// A generated body mesh and, per primitive, the joint whose bone it is.
pub struct BodyMesh {
    pub mesh: motion_engine::mesh::SkinnedMesh,
    pub bones: Vec<usize>,
}

impl LoadedClip {
    pub fn new(clip: Clip, source: ClipSource, animations: Vec<String>) -> LoadedClip {
        let character =
            motion_engine::character::Character::new(clip.skeleton.clone(), Some(&clip));
        let fps = motion_engine::pipeline::DEFAULT_FPS;
        let analysis = character.analyze(&clip.resampled(fps)).ok();
        let gait = analysis.as_ref().map(|a| {
            let feet = motion_engine::locomotion::gait::find_feet(
                &clip.skeleton,
                &character.markers,
                &a.markers,
            );
            motion_engine::locomotion::gait::measure(a, &character.markers, &feet)
        });
        let segments = analysis
            .as_ref()
            .map(motion_engine::locomotion::segments::segments)
            .unwrap_or_default();
        let units = match &source.origin {
            super::session::ClipOrigin::File { path } => {
                motion_engine::import::describe_units(path, &clip, source.metres_per_unit)
            }
            _ => "centimetres (the demo's own characters)".into(),
        };
        let body = clip.mesh.is_none().then(|| {
            let shape = motion_engine::body_mesh::BodyShape::guess(&clip.skeleton);
            let (mesh, bones) =
                motion_engine::body_mesh::body_mesh(&clip.skeleton, &shape, character.body_root);
            Arc::new(BodyMesh { mesh, bones })
        });
        let is_static = clip.is_static();
        LoadedClip {
            is_static,
            units,
            gait,
            take_segments: segments.clone(),
            segments,
            body,
            body_scale_m: character.example_scale * clip.skeleton.metres_per_unit,
            dofs: character.dof_count(),
            clip: Arc::new(clip),
            source,
            animations,
            animation: None,
            notes: Vec::new(),
        }
    }

    /// Where the motion of `clip` changes (the segments of its analysis).
    pub fn segments_of(clip: &Clip) -> Vec<motion_engine::locomotion::segments::Segment> {
        let character = motion_engine::character::Character::new(clip.skeleton.clone(), Some(clip));
        character
            .analyze(&clip.resampled(motion_engine::pipeline::DEFAULT_FPS))
            .map(|a| motion_engine::locomotion::segments::segments(&a))
            .unwrap_or_default()
    }

    /// The name of the animation read, if the file has several.
    pub fn animation_name(&self) -> Option<&str> {
        self.animation
            .and_then(|i| self.animations.get(i))
            .map(String::as_str)
    }
}

/// Loads a file slot's clip with its overrides.
pub fn load_file(source: &ClipSource) -> Result<LoadedClip> {
    let ClipOrigin::File { path } = &source.origin else {
        anyhow::bail!("{} is not a file", source.label());
    };
    let options = ImportOptions {
        animation: source.animation.clone(),
        metres_per_unit: source.metres_per_unit,
        z_up: source.z_up,
        ..ImportOptions::default()
    };
    let imported = import::import_clip(path, &options)?;
    if imported.clip.frame_count() == 0 {
        anyhow::bail!("{}: the clip has no frames", path.display());
    }
    let (clip, take_segments) = match source.range_secs {
        Some((start, end)) => {
            // The whole take's parts stay on offer; the slot reads the one chosen.
            let whole = LoadedClip::segments_of(&imported.clip);
            let part = imported.clip.trimmed_secs(start, end);
            if part.frame_count() < 2 {
                anyhow::bail!(
                    "{}: the part {start:.2}-{end:.2} s keeps {} frame(s) of a {:.2} s take",
                    path.display(),
                    part.frame_count(),
                    imported.clip.duration_secs()
                );
            }
            (part, Some(whole))
        }
        None => (imported.clip, None),
    };
    let mut loaded = LoadedClip::new(clip, source.clone(), imported.animations);
    if let Some(whole) = take_segments {
        loaded.take_segments = whole;
    }
    loaded.animation = imported.animation;
    loaded.notes = imported.notes;
    Ok(loaded)
}

/// A demo case: its three clips and its document (pairs, constraints, settings).
pub struct DemoCase {
    pub case: String,
    pub clips: [LoadedClip; 3],
    pub document: Document,
}

pub fn load_demo(case: &str) -> Result<DemoCase> {
    let request = motion_engine::demo::case_request(case)
        .with_context(|| format!("loading the demo case {case}"))?;
    let source = ClipSource::demo(case);
    let clip = |c: Clip| LoadedClip::new(c, source.clone(), Vec::new());
    Ok(DemoCase {
        case: case.to_owned(),
        document: Document {
            target_has_example: request.target_has_example,
            pairs: request.pairs,
            constraints: request.constraints,
            settings: request.settings,
        },
        clips: [
            clip(request.source),
            clip(request.source_new),
            clip(request.target),
        ],
    })
}

/// Which slots `paths` go to: the first into `hovered` (or the first empty slot), the
/// rest into the slots after it.
pub fn assign_slots(hovered: Option<Slot>, empty: [bool; 3], count: usize) -> Vec<Slot> {
    let start = hovered
        .map(Slot::index)
        .or_else(|| empty.iter().position(|&e| e))
        .unwrap_or(0);
    (0..count.min(3))
        .map(|k| Slot::ALL[(start + k) % 3])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_files_fill_slots_from_the_one_under_the_pointer() {
        assert_eq!(
            assign_slots(Some(Slot::Target), [true; 3], 1),
            [Slot::Target]
        );
        assert_eq!(
            assign_slots(None, [false, true, true], 2),
            [Slot::SourceNew, Slot::Target]
        );
        assert_eq!(
            assign_slots(Some(Slot::SourceNew), [true; 3], 5),
            [Slot::SourceNew, Slot::Target, Slot::Source]
        );
    }
}
