//! What the app persists: the session file (clip sources, chosen animations, pairs,
//! constraints, settings, camera, view options), the undo history of edits, and the
//! autosave that is offered back after a crash. Plain data, no egui, so it is tested
//! headless.

use crate::render::OrbitCamera;
use anyhow::{bail, Context, Result};
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use motion_engine::export::write_atomically;
use motion_engine::pipeline::PipelineSettings;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const SESSION_FORMAT: &str = "motion-analogies-session";
pub const SESSION_VERSION: u32 = 1;

/// The three clip slots of a transfer (paper §2: Q_A, Q_A', Q_B).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Slot {
    /// A: the source character's example motion.
    Source,
    /// A': the source character's new motion.
    SourceNew,
    /// B: the target character, with or without its example motion.
    Target,
}

impl Slot {
    pub const ALL: [Slot; 3] = [Slot::Source, Slot::SourceNew, Slot::Target];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn title(self) -> &'static str {
        match self {
            Slot::Source => "Source example (A)",
            Slot::SourceNew => "Source new motion (A')",
            Slot::Target => "Target (B)",
        }
    }

    /// What the slot is for, in one line (the card says it).
    pub fn purpose(self) -> &'static str {
        match self {
            Slot::Source => "A: the source character doing an example motion",
            Slot::SourceNew => "A': the source character doing the new motion",
            Slot::Target => "B: the target character (with its own example motion)",
        }
    }

    pub fn short(self) -> &'static str {
        match self {
            Slot::Source => "A",
            Slot::SourceNew => "A'",
            Slot::Target => "B",
        }
    }
}

/// Where a slot's clip comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClipOrigin {
    File {
        path: PathBuf,
    },
    /// One of the built-in demo cases (`demo::CASES`); the slot names which clip.
    DemoCase {
        case: String,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClipSource {
    pub origin: ClipOrigin,
    /// The glTF animation chosen (by name), when the file has several.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub animation: Option<String>,
    /// Overrides the file's units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metres_per_unit: Option<f64>,
    /// The file is Z-up: turn it to the core's Y-up.
    #[serde(default)]
    pub z_up: bool,
    /// Only this part of the take, (start, end) in seconds (one of the parts the slot
    /// card lists where the motion changes); the whole take when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_secs: Option<(f64, f64)>,
}

impl ClipSource {
    pub fn file(path: PathBuf) -> ClipSource {
        ClipSource {
            origin: ClipOrigin::File { path },
            animation: None,
            metres_per_unit: None,
            z_up: false,
            range_secs: None,
        }
    }

    pub fn demo(case: &str) -> ClipSource {
        ClipSource {
            origin: ClipOrigin::DemoCase {
                case: case.to_owned(),
            },
            animation: None,
            metres_per_unit: None,
            z_up: false,
            range_secs: None,
        }
    }

    pub fn label(&self) -> String {
        match &self.origin {
            ClipOrigin::File { path } => motion_engine::import::file_label(path),
            ClipOrigin::DemoCase { case } => format!("demo: {case}"),
        }
    }
}

/// The edits undo and redo step through.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Document {
    pub target_has_example: bool,
    pub pairs: Vec<ManualPair>,
    pub constraints: Vec<PoseConstraint>,
    pub settings: PipelineSettings,
}

impl Default for Document {
    fn default() -> Self {
        Document {
            target_has_example: true,
            pairs: Vec::new(),
            constraints: Vec::new(),
            settings: PipelineSettings::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewOptions {
    /// Show the examples A and B beside A' and B'.
    pub show_examples: bool,
    /// Markers and bones are overlays on the bodies, off until asked for.
    pub show_markers: bool,
    pub show_bones: bool,
    /// Correspondence lines: of the hovered or selected marker or joint, or all of
    /// them with `all_pair_lines`.
    pub show_pair_lines: bool,
    pub all_pair_lines: bool,
    /// Each character walks in place (its ground position subtracted).
    pub follow: bool,
    pub looping: bool,
    pub speed: f32,
    /// One view of every figure, or A' and B' in panes of their own.
    pub panes: PaneLayout,
    /// An edit of a solved document re-solves at once, warm-started, while the user
    /// is still dragging (otherwise B' waits for Re-solve).
    pub live_resolve: bool,
    /// The last solve's curves and marks under the timeline.
    pub show_curves: bool,
}

/// How the viewport shows the characters (View menu). The panes share the one
/// timeline and the camera's orbit and zoom; each frames its own character.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum PaneLayout {
    /// All the figures in one view, left to right.
    #[default]
    Single,
    /// A' (with A) on the left, B' (with B) on the right.
    SideBySide,
    /// B' (with B) fills the viewport; A' (with A) in an inset at the top right.
    PictureInPicture,
}

impl PaneLayout {
    pub fn is_split(self) -> bool {
        self != PaneLayout::Single
    }
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            show_examples: false,
            show_markers: false,
            show_bones: false,
            show_pair_lines: true,
            all_pair_lines: false,
            follow: true,
            looping: true,
            speed: 1.0,
            panes: PaneLayout::Single,
            live_resolve: true,
            show_curves: true,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Session {
    pub format: String,
    pub version: u32,
    pub slots: [Option<ClipSource>; 3],
    pub document: Document,
    #[serde(default)]
    pub camera: OrbitCamera,
    #[serde(default)]
    pub view: ViewOptions,
    /// Where the panels were docked when the session was saved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<super::layout::PanelLayout>,
}

impl Default for Session {
    fn default() -> Self {
        Session {
            format: SESSION_FORMAT.to_owned(),
            version: SESSION_VERSION,
            slots: [None, None, None],
            document: Document::default(),
            camera: OrbitCamera::default(),
            view: ViewOptions::default(),
            layout: None,
        }
    }
}

impl Session {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a session always serialises")
    }

    pub fn from_json(text: &str) -> Result<Session> {
        let session: Session = serde_json::from_str(text).context("not a session file")?;
        if session.format != SESSION_FORMAT {
            bail!("not a session file (format '{}')", session.format);
        }
        if session.version > SESSION_VERSION {
            bail!(
                "the session was written by a newer version (format {} > {SESSION_VERSION})",
                session.version
            );
        }
        Ok(session)
    }

    pub fn load(path: &Path) -> Result<Session> {
        let bytes = motion_engine::import::read_bytes(path)?;
        let text = std::str::from_utf8(&bytes)
            .with_context(|| format!("{}: not UTF-8 text", path.display()))?;
        Session::from_json(text).with_context(|| format!("{}", path.display()))
    }

    /// Written to a temporary file and renamed.
    pub fn save(&self, path: &Path) -> Result<()> {
        write_atomically(path, self.to_json().as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }
}

/// Snapshot undo over `Document` (small: pairs, constraints, settings).
#[derive(Debug, Default)]
pub struct History {
    undo: Vec<Document>,
    redo: Vec<Document>,
}

const MAX_UNDO: usize = 200;

impl History {
    /// Records the document as it was before an edit.
    pub fn record(&mut self, before: Document) {
        if self.undo.last() == Some(&before) {
            return;
        }
        self.undo.push(before);
        if self.undo.len() > MAX_UNDO {
            self.undo.remove(0);
        }
        self.redo.clear();
    }

    pub fn undo(&mut self, current: &mut Document) -> bool {
        match self.undo.pop() {
            Some(previous) => {
                self.redo.push(std::mem::replace(current, previous));
                true
            }
            None => false,
        }
    }

    pub fn redo(&mut self, current: &mut Document) -> bool {
        match self.redo.pop() {
            Some(next) => {
                self.undo.push(std::mem::replace(current, next));
                true
            }
            None => false,
        }
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}

/// The autosave of one running session: the session as it is now, rewritten after each
/// change, removed on a clean exit (a window closed, SIGTERM or SIGINT). Each run keeps
/// its own file, named by the session's identity, beside an owner file naming its
/// process, so two windows never overwrite each other's work and a session is offered
/// back only when it was really lost: its file is left and its process is gone.
#[derive(Clone, Debug)]
pub struct Autosave {
    /// `STATE_DIR/autosaves`.
    pub dir: PathBuf,
    /// The session's identity: when and by which process it was started.
    pub id: String,
}

/// A session some earlier run left behind.
#[derive(Debug)]
pub struct LostSession {
    pub path: PathBuf,
    pub session: Result<Session>,
}

impl Autosave {
    /// `$MOTION_ANALOGIES_STATE_DIR`, else `$XDG_STATE_HOME/motion-analogies`, else
    /// `~/.local/state/motion-analogies`.
    pub fn state_dir() -> PathBuf {
        std::env::var_os("MOTION_ANALOGIES_STATE_DIR")
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("XDG_STATE_HOME")
                    .map(|d| PathBuf::from(d).join("motion-analogies"))
            })
            .or_else(|| {
                std::env::var_os("HOME")
                    .map(|h| PathBuf::from(h).join(".local/state/motion-analogies"))
            })
            .unwrap_or_else(|| std::env::temp_dir().join("motion-analogies"))
    }

    /// A new session's autosave in the default state folder.
    pub fn default_location() -> Autosave {
        Autosave::new_in(&Autosave::state_dir())
    }

    pub fn new_in(state_dir: &Path) -> Autosave {
        let millis = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        Autosave {
            dir: state_dir.join("autosaves"),
            id: format!("{millis}-{}", std::process::id()),
        }
    }

    pub fn path(&self) -> PathBuf {
        self.dir.join(format!("{}.session.json", self.id))
    }

    fn owner_path(session_file: &Path) -> PathBuf {
        session_file.with_extension("owner")
    }

    pub fn write(&self, session: &Session) -> Result<()> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let path = self.path();
        let owner = Autosave::owner_path(&path);
        if !owner.is_file() {
            write_atomically(&owner, std::process::id().to_string().as_bytes())
                .with_context(|| format!("writing {}", owner.display()))?;
        }
        session.save(&path)
    }

    /// Sessions left by runs that did not end cleanly and whose process is gone, the
    /// newest first. An unreadable one is reported, not deleted.
    pub fn lost_sessions(&self) -> Vec<LostSession> {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        let mut found: Vec<(std::time::SystemTime, PathBuf)> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.to_string_lossy().ends_with(".session.json") && *p != self.path())
            .filter(|p| !owner_is_running(&Autosave::owner_path(p)))
            .map(|p| {
                let modified = std::fs::metadata(&p)
                    .and_then(|m| m.modified())
                    .unwrap_or(std::time::UNIX_EPOCH);
                (modified, p)
            })
            .collect();
        found.sort_by_key(|f| std::cmp::Reverse(f.0));
        found
            .into_iter()
            .map(|(_, path)| LostSession {
                session: Session::load(&path),
                path,
            })
            .collect()
    }

    /// Forgets a lost session (restored into this one, or discarded).
    pub fn forget(session_file: &Path) {
        let _ = std::fs::remove_file(session_file);
        let _ = std::fs::remove_file(Autosave::owner_path(session_file));
    }

    pub fn clear(&self) {
        Autosave::forget(&self.path());
    }

    /// Keeps this run's autosave as a session of its own (`STATE_DIR/sessions/ID.session.json`,
    /// put first in File → Open Recent) and removes the autosave, so that nothing is
    /// lost and no later start offers it as a crash: a run whose display went away
    /// ends this way. `None` when there is no autosave to keep (nothing was changed).
    pub fn keep_as_session(&self) -> Option<PathBuf> {
        let from = self.path();
        if !from.is_file() {
            Autosave::forget(&from);
            return None;
        }
        let state_dir = self.dir.parent()?;
        let sessions = state_dir.join("sessions");
        std::fs::create_dir_all(&sessions).ok()?;
        let to = sessions.join(format!("{}.session.json", self.id));
        std::fs::rename(&from, &to)
            .or_else(|_| std::fs::copy(&from, &to).map(|_| ()))
            .ok()?;
        Autosave::forget(&from);
        super::recent::Recent::load(Some(state_dir.join("recent.json"))).add(&to);
        Some(to)
    }
}

/// Whether the process named in an owner file still runs (Linux: its /proc entry).
fn owner_is_running(owner: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(owner) else {
        return false;
    };
    let Ok(pid) = text.trim().parse::<u32>() else {
        return false;
    };
    if pid == std::process::id() {
        return false;
    }
    let proc_dir = Path::new("/proc");
    if !proc_dir.is_dir() {
        // No way to tell: never offer a session that may be open in another window.
        return true;
    }
    proc_dir.join(pid.to_string()).is_dir()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_session_round_trips_through_its_file() {
        let mut s = Session::default();
        s.slots[0] = Some(ClipSource::file(PathBuf::from("/clips/walk.bvh")));
        s.slots[2] = Some(ClipSource {
            animation: Some("Walk".into()),
            z_up: true,
            ..ClipSource::file(PathBuf::from("/clips/Fox.glb"))
        });
        s.document.pairs.push(ManualPair {
            target: "Head.end".into(),
            source: "Head.end".into(),
            sign: Some(-1.0),
            gain: None,
        });
        s.camera.yaw = 1.25;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.session.json");
        s.save(&path).unwrap();
        assert_eq!(Session::load(&path).unwrap(), s);
        assert!(Session::from_json("{\"format\": \"x\"}").is_err());
    }

    #[test]
    fn a_run_whose_display_went_away_keeps_its_session_and_leaves_no_autosave() {
        let state = tempfile::tempdir().unwrap();
        let mut session = Session::default();
        session.camera.yaw = 0.5;
        let autosave = Autosave::new_in(state.path());
        autosave.write(&session).unwrap();
        let kept = autosave.keep_as_session().expect("the autosave is kept");
        assert_eq!(kept.parent().unwrap(), state.path().join("sessions"));
        assert_eq!(Session::load(&kept).unwrap(), session);
        assert!(!autosave.path().exists());
        assert!(!Autosave::owner_path(&autosave.path()).exists());
        let later = Autosave::new_in(state.path());
        assert!(later.lost_sessions().is_empty(), "offered as lost");
        let recent = crate::state::recent::Recent::load(Some(state.path().join("recent.json")));
        assert_eq!(recent.files.first(), Some(&kept));
        // Nothing changed, nothing written: nothing to keep.
        assert!(Autosave::new_in(state.path()).keep_as_session().is_none());
    }

    #[test]
    fn only_sessions_whose_process_is_gone_are_lost() {
        let state = tempfile::tempdir().unwrap();
        let mut running = Autosave::new_in(state.path());
        running.id = "running".into();
        running.write(&Session::default()).unwrap();
        // An earlier run whose process no longer exists (pid beyond any real one).
        let dead = Autosave {
            id: "dead".into(),
            ..running.clone()
        };
        dead.write(&Session::default()).unwrap();
        std::fs::write(Autosave::owner_path(&dead.path()), "4294967295").unwrap();
        // A second window of this user, still open: this very test's parent process.
        let alive = Autosave {
            id: "alive".into(),
            ..running.clone()
        };
        alive.write(&Session::default()).unwrap();
        let parent = std::fs::read_to_string("/proc/self/stat")
            .ok()
            .and_then(|s| s.split_whitespace().nth(3).map(str::to_owned))
            .unwrap();
        std::fs::write(Autosave::owner_path(&alive.path()), parent).unwrap();
        let lost = running.lost_sessions();
        assert_eq!(lost.len(), 1, "{lost:?}");
        assert_eq!(lost[0].path, dead.path());
        assert!(lost[0].session.is_ok());
        Autosave::forget(&lost[0].path);
        assert!(running.lost_sessions().is_empty());
        running.clear();
        assert!(!running.path().exists());
    }

    #[test]
    fn undo_and_redo_step_through_edits() {
        let mut h = History::default();
        let mut doc = Document::default();
        let v0 = doc.clone();
        h.record(doc.clone());
        doc.settings.transfer.w_pose = 1.0;
        let v1 = doc.clone();
        h.record(doc.clone());
        doc.target_has_example = false;
        assert!(h.undo(&mut doc));
        assert_eq!(doc, v1);
        assert!(h.undo(&mut doc));
        assert_eq!(doc, v0);
        assert!(!h.undo(&mut doc));
        assert!(h.redo(&mut doc));
        assert_eq!(doc, v1);
        h.record(doc.clone());
        assert!(!h.can_redo(), "a new edit drops the redo branch");
    }
}
