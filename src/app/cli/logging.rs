//! The CLI's logger: the library's `log` lines on stderr, `Info` and above, printed above
//! the progress bar of `galmix run` while one is drawn.

use indicatif::ProgressBar;
use std::sync::Mutex;

/// The progress bar the logger must pause for while it prints.
pub(super) static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

struct Logger;
impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let line = match r.level() {
            log::Level::Info => format!("{}", r.args()),
            l => format!("{l}: {}", r.args()),
        };
        match BAR.lock().ok().and_then(|b| b.clone()) {
            Some(bar) => bar.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }
    fn flush(&self) {}
}
static LOGGER: Logger = Logger;

/// Make the logger the `log` crate's (once; a second call changes nothing).
pub(super) fn install() {
    let _ = log::set_logger(&LOGGER).map(|()| log::set_max_level(log::LevelFilter::Info));
}
