//! Playback: the time shown and whether it runs. Speed and looping are view options,
//! persisted with the session (`session::ViewOptions`).

use super::session::ViewOptions;

#[derive(Debug)]
pub struct Playback {
    time_secs: f64,
    playing: bool,
}

impl Default for Playback {
    /// A clip plays as soon as it is in.
    fn default() -> Self {
        Playback {
            time_secs: 0.0,
            playing: true,
        }
    }
}

impl Playback {
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    pub fn is_playing(&self) -> bool {
        self.playing
    }

    /// Moves to `time_secs`, within the timeline's `duration_secs`.
    pub(crate) fn seek(&mut self, time_secs: f64, duration_secs: f64) {
        self.time_secs = time_secs.clamp(0.0, duration_secs.max(0.0));
    }

    pub(crate) fn rewind(&mut self) {
        self.time_secs = 0.0;
    }

    pub(crate) fn toggle(&mut self) {
        self.playing = !self.playing;
    }

    /// One frame of `dt_secs` at the view's speed: loops, or stops at the end. Returns
    /// whether playback ran (the UI then repaints at once).
    pub(crate) fn advance(&mut self, dt_secs: f64, view: &ViewOptions, duration_secs: f64) -> bool {
        if !self.playing || duration_secs <= 0.0 {
            return false;
        }
        self.time_secs += dt_secs * view.speed as f64;
        if self.time_secs > duration_secs {
            if view.looping {
                self.time_secs = self.time_secs.rem_euclid(duration_secs.max(1e-6));
            } else {
                self.time_secs = duration_secs;
                self.playing = false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn playback_loops_or_stops_at_the_end() {
        let mut p = Playback::default();
        let mut view = ViewOptions::default();
        assert!(p.advance(0.75, &view, 1.0));
        assert!(p.advance(0.5, &view, 1.0));
        assert!((p.time_secs() - 0.25).abs() < 1e-12, "{}", p.time_secs());
        view.looping = false;
        view.speed = 2.0;
        assert!(p.advance(0.5, &view, 1.0));
        assert_eq!(p.time_secs(), 1.0);
        assert!(!p.is_playing());
        assert!(!p.advance(0.5, &view, 1.0));
        p.seek(-1.0, 1.0);
        assert_eq!(p.time_secs(), 0.0);
    }
}
