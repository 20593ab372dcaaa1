//! Batched fsync: a background thread that makes the lines appended to a file durable
//! within [`SYNC_INTERVAL`] of their write, with at most one `fdatasync` per interval
//! however many runs finish in it (an fsync per run would cost more than a short run).
//!
//! A write reaches the kernel at once (a killed process loses nothing written); the sync
//! makes it survive a crash of the machine or a power cut. A failed sync (a full disk on
//! delayed allocation, an I/O error) is kept and returned by the next [`Syncer::check`].

use std::fs::File;
use std::io;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The longest a written line waits for its sync (plus the sync's own time).
pub const SYNC_INTERVAL: Duration = Duration::from_millis(250);

#[derive(Default)]
struct State {
    /// Written since the last sync began.
    dirty: bool,
    /// The owner is gone: sync what is dirty and end.
    stop: bool,
    /// The first failed sync, not yet reported.
    failed: Option<io::Error>,
}

/// Syncs a file in the background after each [`Syncer::written`]; dropped, it syncs what
/// is left and joins its thread.
pub struct Syncer {
    shared: Arc<(Mutex<State>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl Syncer {
    /// Starts syncing `file` (a handle onto the file the caller writes).
    pub fn new(file: File) -> Self {
        let shared = Arc::new((Mutex::new(State::default()), Condvar::new()));
        let for_thread = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("ris-sync".into())
            .spawn(move || run(&file, &for_thread))
            .ok();
        Self { shared, thread }
    }

    /// Lines were written: they are synced within [`SYNC_INTERVAL`].
    pub fn written(&self) {
        let (state, wake) = &*self.shared;
        lock(state).dirty = true;
        wake.notify_one();
    }

    /// The first sync that failed since the last check, if one did.
    pub fn check(&self) -> io::Result<()> {
        match lock(&self.shared.0).failed.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Whether a background thread runs (false when the system refused one: then
    /// [`Syncer::written`] has no effect and the caller should sync itself).
    pub fn is_running(&self) -> bool {
        self.thread.is_some()
    }
}

impl Drop for Syncer {
    fn drop(&mut self) {
        let (state, wake) = &*self.shared;
        lock(state).stop = true;
        wake.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The thread: wait for a write, sync, rest an interval so that the writes of the next
/// interval share one sync; on stop, sync what is dirty and end.
fn run(file: &File, shared: &(Mutex<State>, Condvar)) {
    let (state, wake) = shared;
    loop {
        let mut s = lock(state);
        while !s.dirty && !s.stop {
            s = wake.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        let (dirty, stop) = (s.dirty, s.stop);
        s.dirty = false;
        drop(s);
        if dirty && let Err(e) = file.sync_data() {
            lock(state).failed.get_or_insert(e);
        }
        if stop {
            return;
        }
        // rest an interval, unless told to stop
        let s = lock(state);
        let _rest = wake
            .wait_timeout_while(s, SYNC_INTERVAL, |s| !s.stop)
            .unwrap_or_else(|e| e.into_inner());
    }
}

fn lock(m: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::time::Instant;

    #[test]
    fn writes_are_synced_in_batches_and_the_owner_waits_for_the_last() {
        let dir = std::env::temp_dir().join(format!("ris-sync-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.csv");
        let mut f = File::create(&path).unwrap();
        let syncer = Syncer::new(f.try_clone().unwrap());
        assert!(syncer.is_running());
        let start = Instant::now();
        for k in 0..100 {
            writeln!(f, "line {k}").unwrap();
            syncer.written();
        }
        syncer.check().unwrap();
        drop(syncer);
        // 100 writes, one or two syncs: the writes did not wait for them
        assert!(
            start.elapsed() < 10 * SYNC_INTERVAL,
            "{:?}",
            start.elapsed()
        );
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 100);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
