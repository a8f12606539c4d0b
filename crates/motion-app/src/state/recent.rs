//! File → Open Recent: the sessions and clips opened or saved lately, newest first,
//! kept in the state folder beside the autosaves (`recent.json`) so that every later
//! start offers them. Without an autosave (tests, `--no-autosave`) the list lives in
//! memory only.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How many files the list keeps.
pub const MAX_RECENT: usize = 10;

/// The recent files, newest first.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Recent {
    /// The files, newest first, each once.
    pub files: Vec<PathBuf>,
    /// Where the list is kept (`None`: in memory only).
    #[serde(skip)]
    store: Option<PathBuf>,
}

impl Recent {
    /// The list kept at `store` (read back if it is there; a list that cannot be read
    /// starts empty: it is a convenience, never worth refusing to start over).
    pub fn load(store: Option<PathBuf>) -> Recent {
        let files = store
            .as_deref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .and_then(|t| serde_json::from_str::<Recent>(&t).ok())
            .map(|r| r.files)
            .unwrap_or_default();
        Recent { files, store }
    }

    /// Puts `path` first (made absolute, so that it opens from any folder), and saves.
    pub fn add(&mut self, path: &Path) {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        self.files.retain(|p| *p != path);
        self.files.insert(0, path);
        self.files.truncate(MAX_RECENT);
        if let Some(store) = &self.store {
            if let Some(dir) = store.parent() {
                let _ = std::fs::create_dir_all(dir);
            }
            if let Ok(text) = serde_json::to_string_pretty(self) {
                let _ = motion_engine::export::write_atomically(store, text.as_bytes());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_comes_first_once_and_the_list_comes_back() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().join("state/recent.json");
        let mut r = Recent::load(Some(store.clone()));
        assert!(r.files.is_empty());
        for name in ["a.bvh", "b.glb", "a.bvh"] {
            r.add(&dir.path().join(name));
        }
        assert_eq!(
            r.files,
            [dir.path().join("a.bvh"), dir.path().join("b.glb")]
        );
        for k in 0..20 {
            r.add(&dir.path().join(format!("{k}.bvh")));
        }
        assert_eq!(r.files.len(), MAX_RECENT);
        assert_eq!(Recent::load(Some(store)).files, r.files);
        // A list that cannot be read starts empty.
        let broken = dir.path().join("broken.json");
        std::fs::write(&broken, "{").unwrap();
        assert!(Recent::load(Some(broken)).files.is_empty());
    }
}
