//! Ownership of an output directory: an advisory `flock(2)` on a lock file in it, held for the
//! life of the process that writes the directory (`run --out DIR`: `DIR/run.lock`; `sweep --out
//! DIR`: `DIR/sweep.lock`). The kernel drops the lock when the last descriptor of it closes —
//! at exit, at a crash, at SIGKILL — so a lock never outlives its holders and never needs to be
//! removed by hand. The file holds the holder's pid, host and command line, for the message a
//! second writer gets.
//!
//! A sweep hands its lock to the runs it starts ([`DirLock::share_with`]): the descriptor stays
//! open in each child, so after a SIGKILL of the sweep the directory stays locked until every
//! run it started has exited (they also get SIGTERM when the sweep dies, and checkpoint).
//!
//! On a file system without `flock` support (`ENOLCK`, `EOPNOTSUPP`, `ENOSYS`) the directory is
//! written unlocked, with a warning.

use anyhow::{bail, Context};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::Path;

/// An exclusive advisory lock on a directory, released when dropped (or when the process ends).
pub struct DirLock {
    file: Option<File>,
}

impl DirLock {
    /// Takes the exclusive lock `dir/name` (creating `dir` and the file), or refuses naming the
    /// holder: `what` says what the directory is ("run directory", "sweep directory").
    pub fn acquire(dir: &Path, name: &str, what: &str) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(name);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("opening the lock file {}", path.display()))?;
        // SAFETY: flock(2) on a descriptor we own; no memory is involved
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            match e.raw_os_error() {
                Some(libc::EWOULDBLOCK) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    let holder = holder.trim();
                    let holder = if holder.is_empty() { "another process (it has not yet said which)" } else { holder };
                    let runs = if what == "sweep directory" { " (or the runs it started, still running)" } else { "" };
                    bail!(
                        "{} is in use: another process holds its lock {} — {holder}{runs}; nothing was written. Wait for it to end, or choose another directory",
                        dir.display(),
                        path.display()
                    );
                }
                Some(libc::ENOLCK | libc::EOPNOTSUPP | libc::ENOSYS) => {
                    note!(
                        "warning: {} does not support file locks ({e}): the {what} is written without one, so make sure no other process writes it",
                        dir.display()
                    );
                    return Ok(Self { file: None });
                }
                _ => return Err(e).with_context(|| format!("locking {}", path.display())),
            }
        }
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let host = if host.trim().is_empty() { "an unknown host" } else { host.trim() };
        let line = format!(
            "pid {} on {host}, writing the {what}: {}\n",
            std::process::id(),
            std::env::args().collect::<Vec<_>>().join(" ")
        );
        let written = file
            .set_len(0)
            .and_then(|_| file.rewind())
            .and_then(|_| file.write_all(line.as_bytes()))
            .and_then(|_| file.flush());
        written.with_context(|| format!("writing the lock file {}", path.display()))?;
        Ok(Self { file: Some(file) })
    }

    /// Lets `cmd`'s child keep this lock open (its descriptor survives `exec`) and sends the
    /// child SIGTERM when this process dies (Linux `PR_SET_PDEATHSIG`): a sweep killed hard
    /// leaves its directory locked until every run it started has checkpointed and exited.
    pub fn share_with(&self, cmd: &mut std::process::Command) {
        let fd = self.file.as_ref().map(|f| f.as_raw_fd());
        // SAFETY: getpid is async-signal-safe; the closure runs in the forked child
        let parent = unsafe { libc::getpid() };
        let hook = move || -> std::io::Result<()> {
            // SAFETY: only async-signal-safe calls (fcntl, prctl, getppid, _exit) between fork
            // and exec, on the child's own descriptor table
            unsafe {
                if let Some(fd) = fd {
                    if libc::fcntl(fd, libc::F_SETFD, 0) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                }
                #[cfg(target_os = "linux")]
                {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    if libc::getppid() != parent {
                        libc::_exit(75);
                    }
                }
            }
            let _ = parent;
            Ok(())
        };
        // SAFETY: the hook is async-signal-safe (above)
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(cmd, hook);
        }
    }
}
