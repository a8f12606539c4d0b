//! The short jobs off the UI thread: imports into the slots, opening a demo case and
//! writing an export, each a `worker::Task` polled once a frame.

use super::loading::{self, DemoCase, LoadedClip};
use super::session::{ClipSource, Document, Slot};
use crate::worker::{Task, Wake};
use motion_engine::clip::Clip;
use motion_engine::export::gltf::onto::OntoOptions;
use std::path::PathBuf;
use std::sync::Arc;

/// A job that ended, with its result (an error as the message to show).
pub enum JobDone {
    Imported {
        slot: Slot,
        label: String,
        result: Result<Box<LoadedClip>, String>,
    },
    DemoOpened(Result<Box<DemoCase>, String>),
    Exported(Result<PathBuf, String>),
}

pub struct Jobs {
    imports: Vec<(Slot, Task<anyhow::Result<LoadedClip>>)>,
    demo_load: Option<Task<anyhow::Result<DemoCase>>>,
    export: Option<Task<anyhow::Result<PathBuf>>>,
    wake: Wake,
}

fn flatten<T>(r: Result<anyhow::Result<T>, String>) -> Result<T, String> {
    r.and_then(|r| r.map_err(|e| format!("{e:#}")))
}

impl Jobs {
    pub(crate) fn new(wake: Wake) -> Jobs {
        Jobs {
            imports: Vec::new(),
            demo_load: None,
            export: None,
            wake,
        }
    }

    /// Whether a clip is being imported into `slot`.
    pub fn is_importing(&self, slot: Slot) -> bool {
        self.imports.iter().any(|(s, _)| *s == slot)
    }

    /// The first import under way: its slot and what it reads.
    pub fn first_import(&self) -> Option<(Slot, &str)> {
        self.imports
            .first()
            .map(|(slot, t)| (*slot, t.label.as_str()))
    }

    pub fn is_opening_demo(&self) -> bool {
        self.demo_load.is_some()
    }

    /// Clips are on their way into the slots (imports or a demo case).
    pub fn is_loading(&self) -> bool {
        !self.imports.is_empty() || self.demo_load.is_some()
    }

    pub fn is_exporting(&self) -> bool {
        self.export.is_some()
    }

    pub fn is_busy(&self) -> bool {
        self.is_loading() || self.is_exporting()
    }

    /// Imports `source` into `slot`, replacing an import into it under way.
    pub(crate) fn import(&mut self, slot: Slot, source: ClipSource) {
        self.imports.retain(|(s, _)| *s != slot);
        let task = Task::spawn("import", source.label(), self.wake.clone(), move || {
            loading::load_file(&source)
        });
        self.imports.push((slot, task));
    }

    /// Opens a demo case; with `document`, that document replaces the case's own (a
    /// session that was saved on a demo case).
    pub(crate) fn open_demo(&mut self, case: String, document: Option<Document>) {
        let label = format!("demo case {case}");
        self.demo_load = Some(Task::spawn("demo", label, self.wake.clone(), move || {
            loading::load_demo(&case).map(|mut c| {
                if let Some(doc) = document {
                    c.document = doc;
                }
                c
            })
        }));
    }

    /// Writes `clip` to `path` (onto B's file with `onto`, turned back to Z-up when B
    /// was), to a temporary file then renamed.
    pub(crate) fn export(
        &mut self,
        path: PathBuf,
        clip: Arc<Clip>,
        onto: Option<(OntoOptions, bool)>,
    ) {
        let label = format!("export {}", path.display());
        self.export = Some(Task::spawn("export", label, self.wake.clone(), move || {
            match onto {
                Some((options, z_up)) => {
                    // B was turned from Z-up on load: its file is not.
                    let clip = if z_up {
                        clip.turned_about_x(std::f64::consts::FRAC_PI_2)
                    } else {
                        (*clip).clone()
                    };
                    motion_engine::export::write_clip_onto(&path, &clip, Some(&options))
                }
                None => motion_engine::export::write_clip(&path, &clip),
            }
            .map(|()| path)
            .map_err(anyhow::Error::from)
        }));
    }

    /// The jobs that ended since the last poll.
    pub(crate) fn poll(&mut self) -> Vec<JobDone> {
        let mut done = Vec::new();
        let mut i = 0;
        while i < self.imports.len() {
            match self.imports[i].1.poll() {
                None => i += 1,
                Some(result) => {
                    let (slot, task) = self.imports.remove(i);
                    done.push(JobDone::Imported {
                        slot,
                        label: task.label,
                        result: flatten(result).map(Box::new),
                    });
                }
            }
        }
        if let Some(result) = self.demo_load.as_ref().and_then(Task::poll) {
            self.demo_load = None;
            done.push(JobDone::DemoOpened(flatten(result).map(Box::new)));
        }
        if let Some(result) = self.export.as_ref().and_then(Task::poll) {
            self.export = None;
            done.push(JobDone::Exported(flatten(result)));
        }
        done
    }
}
