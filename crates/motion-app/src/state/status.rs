//! The status bar's messages: what the app did last, and what went wrong.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info,
    Error,
}

#[derive(Clone, Debug)]
pub struct StatusMessage {
    pub level: Level,
    pub text: String,
}

/// The messages of this run, the newest last (the status bar shows it).
#[derive(Debug, Default)]
pub struct Status {
    messages: Vec<StatusMessage>,
}

impl Status {
    pub fn last(&self) -> Option<&StatusMessage> {
        self.messages.last()
    }

    pub fn messages(&self) -> &[StatusMessage] {
        &self.messages
    }

    pub(crate) fn info(&mut self, text: impl Into<String>) {
        self.messages.push(StatusMessage {
            level: Level::Info,
            text: text.into(),
        });
    }

    /// Also printed on stderr, so a headless run or a log shows it.
    pub(crate) fn error(&mut self, text: impl Into<String>) {
        let text = text.into();
        eprintln!("error: {text}");
        self.messages.push(StatusMessage {
            level: Level::Error,
            text,
        });
    }

    pub(crate) fn clear(&mut self) {
        self.messages.clear();
    }
}
