//! One Python worker process and its framing. Its stdin and stdout are Unix socket pairs rather
//! than pipes, for two reasons: a read can time out (`SO_RCVTIMEO`), so a hung worker is
//! detected by the thread waiting for it with no helper thread in between; and a write uses
//! `MSG_NOSIGNAL`, so a worker that died is an error rather than a SIGPIPE, whose default action
//! the binary restores (so that `inspect | head` ends quietly) and which would kill the process.
//! Its stderr is kept (the last lines) to explain a crash.
//!
//! Not here: which worker serves which episodes (see the pool) and what the frames mean beyond
//! their bytes (see `run_episodes` and the script, `gym_worker.py`).

use std::collections::{HashSet, VecDeque};
use std::io::{BufRead, BufReader, ErrorKind, Read};
use std::os::fd::{AsRawFd, OwnedFd};
use std::os::unix::net::UnixStream;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The worker script, shipped inside the binary.
pub(super) const SCRIPT: &str = include_str!("gym_worker.py");

/// Lines of a worker's stderr kept for error messages.
const STDERR_LINES: usize = 12;

/// Why a request failed.
#[derive(Debug)]
pub(super) enum Failure {
    /// The worker answered with an error (a Python exception); it is still usable.
    Refused(String),
    /// The worker died, hung or garbled its reply; it is gone.
    Lost(String),
}

pub(super) struct Worker {
    child: Child,
    /// Our ends of its stdin and stdout.
    requests: UnixStream,
    replies: UnixStream,
    stderr: Arc<Mutex<VecDeque<String>>>,
    timeout: Duration,
    /// The task keys this worker has been told how to make.
    pub(super) made: HashSet<u32>,
    /// What the worker said when it started (JSON).
    pub(super) hello: String,
}

impl Worker {
    /// Starts `python -u -c <script>` and waits for its hello.
    pub(super) fn start(python: &str, timeout: Duration) -> Result<Self, String> {
        let socket = |e: std::io::Error| format!("cannot make a socket pair for a worker ({e})");
        let (requests, child_stdin) = UnixStream::pair().map_err(socket)?;
        let (replies, child_stdout) = UnixStream::pair().map_err(socket)?;
        for (stream, what) in [(&requests, "write"), (&replies, "read")] {
            let timed = if what == "write" {
                stream.set_write_timeout(Some(timeout))
            } else {
                stream.set_read_timeout(Some(timeout))
            };
            timed.map_err(|e| format!("cannot set the worker's {what} timeout ({e})"))?;
        }
        // The command (holding the child's ends) is dropped at once, so that our side sees the
        // end of the stream when the worker exits.
        let mut command = Command::new(python);
        // A process group of its own: the terminal's Ctrl-C goes to our group only, and we stop
        // after the current generation, then tell the workers to quit.
        std::os::unix::process::CommandExt::process_group(&mut command, 0);
        let mut child = command
            .args(["-u", "-c", SCRIPT])
            .stdin(Stdio::from(OwnedFd::from(child_stdin)))
            .stdout(Stdio::from(OwnedFd::from(child_stdout)))
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                format!(
                    "cannot start Python `{python}` ({e}); install Python 3 with gymnasium, or set \
                     MFEA_RL_PYTHON to one that has it"
                )
            })?;
        let stderr = child.stderr.take().expect("piped");
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let kept = Arc::clone(&tail);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(std::io::Result::ok) {
                let mut tail = kept.lock().unwrap_or_else(|e| e.into_inner());
                if tail.len() == STDERR_LINES {
                    tail.pop_front();
                }
                tail.push_back(line);
            }
        });
        let mut worker = Worker {
            child,
            requests,
            replies,
            stderr: tail,
            timeout,
            made: HashSet::new(),
            hello: String::new(),
        };
        match worker.reply() {
            Ok(hello) => {
                worker.hello = String::from_utf8_lossy(&hello).into_owned();
                Ok(worker)
            }
            Err(Failure::Refused(message) | Failure::Lost(message)) => Err(message),
        }
    }

    /// Sends one request and waits for its reply.
    pub(super) fn request(&mut self, code: u8, payload: &[u8]) -> Result<Vec<u8>, Failure> {
        self.send(code, payload)?;
        self.reply()
    }

    /// Sends one request without waiting: the worker answers requests in order, so several can
    /// be in flight and [`Worker::reply`] takes their replies one by one.
    pub(super) fn send(&mut self, code: u8, payload: &[u8]) -> Result<(), Failure> {
        let mut frame = Vec::with_capacity(5 + payload.len());
        frame.push(code);
        frame.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        frame.extend_from_slice(payload);
        match send_all(&self.requests, &frame) {
            Ok(()) => Ok(()),
            Err(e) if is_timeout(&e) => Err(self.hung()),
            Err(e) => Err(Failure::Lost(self.died(&format!("could not be written to ({e})")))),
        }
    }

    /// The reply to the oldest request still unanswered.
    pub(super) fn reply(&mut self) -> Result<Vec<u8>, Failure> {
        let mut header = [0u8; 5];
        let read = (&self.replies).read_exact(&mut header).and_then(|()| {
            let length = u32::from_le_bytes(header[1..5].try_into().expect("4 bytes")) as usize;
            let mut payload = vec![0u8; length];
            (&self.replies).read_exact(&mut payload).map(|()| payload)
        });
        match (read, header[0]) {
            (Ok(payload), b'O') => Ok(payload),
            (Ok(message), b'E') => Err(Failure::Refused(String::from_utf8_lossy(&message).into_owned())),
            (Ok(_), code) => Err(Failure::Lost(format!("the worker sent an unknown reply code {code}"))),
            (Err(e), _) if is_timeout(&e) => Err(self.hung()),
            (Err(_), _) => Err(Failure::Lost(self.died("exited"))),
        }
    }

    fn hung(&mut self) -> Failure {
        let _ = self.child.kill();
        Failure::Lost(format!(
            "the worker did not answer within {} s (MFEA_RL_GYM_TIMEOUT) and was stopped",
            self.timeout.as_secs_f64()
        ))
    }

    /// Describes a worker that went away: its exit status and last stderr lines.
    fn died(&mut self, what: &str) -> String {
        let status = (0..50)
            .find_map(|_| match self.child.try_wait() {
                Ok(Some(status)) => Some(status.to_string()),
                _ => {
                    std::thread::sleep(Duration::from_millis(10));
                    None
                }
            })
            .unwrap_or_else(|| "still running".to_string());
        // The stderr thread may still be draining: give it a moment.
        std::thread::sleep(Duration::from_millis(20));
        let tail = self.stderr.lock().unwrap_or_else(|e| e.into_inner());
        let tail: Vec<&str> = tail.iter().map(String::as_str).collect();
        let mut message = format!("the worker {what} ({status})");
        if !tail.is_empty() {
            message.push_str(": ");
            message.push_str(&tail.join(" | "));
        }
        message
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = send_all(&self.requests, &[b'Q', 0, 0, 0, 0]);
        for _ in 0..20 {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)
}

/// Writes all of `bytes` with `MSG_NOSIGNAL`: a closed peer is `EPIPE`, never a signal.
fn send_all(stream: &UnixStream, mut bytes: &[u8]) -> std::io::Result<()> {
    while !bytes.is_empty() {
        // SAFETY: `bytes` is a live buffer of `bytes.len()` bytes; the fd is our open socket.
        let sent =
            unsafe { libc::send(stream.as_raw_fd(), bytes.as_ptr().cast(), bytes.len(), libc::MSG_NOSIGNAL) };
        if sent < 0 {
            let error = std::io::Error::last_os_error();
            if error.kind() == ErrorKind::Interrupted {
                continue;
            }
            return Err(error);
        }
        bytes = &bytes[sent as usize..];
    }
    Ok(())
}
