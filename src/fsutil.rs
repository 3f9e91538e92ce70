//! Safe output files: written under a temporary name beside the target and renamed into place
//! only when complete, so an interrupted or failed write never leaves a partial file under the
//! final name, and an existing file is never replaced unless the caller allows it. Every file we
//! create is created exclusively, never through a symbolic link and never over an existing file,
//! and a run folder is locked by the process writing into it, so two processes never write the
//! same files.
//!
//! Not here: any format; this only moves bytes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::{Error, Result};

/// What to do when the target already exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overwrite {
    #[default]
    Refuse,
    Replace,
}

/// Creates the folder and its parents.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|cause| Error::Io {
        what: "cannot create the folder",
        path: dir.to_path_buf(),
        cause,
    })
}

/// What a path holds, told from its first bytes (or that it is a folder) before anything parses
/// it, so that a command given the wrong kind of file says what it got instead of calling it
/// damaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sniffed {
    Missing,
    Folder,
    Empty,
    /// Starts as an MCAP file (or is cut inside its magic).
    Mcap,
    Parquet,
    /// A JSON document of ours, by its `format`.
    Policies,
    ReplayManifest,
    AnalysisManifest,
    Json,
    Text,
    Other,
}

impl Sniffed {
    /// The kind, as a phrase: "a Parquet table".
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Sniffed::Missing => "missing",
            Sniffed::Folder => "a folder",
            Sniffed::Empty => "an empty file",
            Sniffed::Mcap => "an MCAP file",
            Sniffed::Parquet => "a Parquet table",
            Sniffed::Policies => "a policies file (policies.json)",
            Sniffed::ReplayManifest => "a replay manifest (replay.json)",
            Sniffed::AnalysisManifest => "an analysis list (analysis.json)",
            Sniffed::Json => "a JSON file",
            Sniffed::Text => "a text file",
            Sniffed::Other => "a file of another kind",
        }
    }
}

/// What is at `path` (see [`Sniffed`]); reads at most its first 4 KiB.
pub fn sniff(path: &Path) -> Sniffed {
    let Ok(meta) = std::fs::metadata(path) else { return Sniffed::Missing };
    if meta.is_dir() {
        return Sniffed::Folder;
    }
    let mut start = Vec::with_capacity(4096);
    if File::open(path)
        .and_then(|f| std::io::Read::read_to_end(&mut std::io::Read::take(f, 4096), &mut start))
        .is_err()
    {
        return Sniffed::Other;
    }
    let text = String::from_utf8_lossy(&start);
    match start.as_slice() {
        [] => Sniffed::Empty,
        bytes if bytes.starts_with(mcap::MAGIC) || mcap::MAGIC.starts_with(bytes) => Sniffed::Mcap,
        bytes if bytes.starts_with(b"PAR1") => Sniffed::Parquet,
        _ if text.trim_start().starts_with(['{', '[']) => {
            let format = |name: &str| text.contains(&format!("\"mfea-rl/{name}/"));
            match () {
                () if format("policies") => Sniffed::Policies,
                () if format("replay") => Sniffed::ReplayManifest,
                () if format("analysis") => Sniffed::AnalysisManifest,
                () => Sniffed::Json,
            }
        }
        _ if std::str::from_utf8(&start).is_ok() => Sniffed::Text,
        _ => Sniffed::Other,
    }
}

/// Folders a command created for its output, removed again (those still empty, deepest first)
/// unless the command succeeded and called [`NewFolders::keep`]: a command that fails leaves no
/// folder behind. Only empty folders are removed, so nothing anyone wrote is ever lost.
#[derive(Debug)]
pub struct NewFolders {
    /// The folders that did not exist, outermost first.
    created: Vec<PathBuf>,
}

impl NewFolders {
    /// Creates `dir` and its missing parents.
    pub fn create(dir: &Path) -> Result<Self> {
        let created: Vec<PathBuf> = dir
            .ancestors()
            .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
            .map(Path::to_path_buf)
            .collect();
        create_dir(dir)?;
        Ok(Self { created: created.into_iter().rev().collect() })
    }

    /// The command succeeded: its folders stay.
    pub fn keep(mut self) {
        self.created.clear();
    }
}

impl Drop for NewFolders {
    fn drop(&mut self) {
        for dir in self.created.iter().rev() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// Creates a new file for writing. Fails if anything exists at `path`, a symbolic link
/// included (which is therefore never followed).
pub(crate) fn create_new(path: &Path) -> Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW);
    }
    options.open(path).map_err(|cause| Error::Io { what: "cannot create", path: path.to_path_buf(), cause })
}

/// Whether anything (a file, a folder, a link, even a dangling one) is at `path`.
pub fn occupied(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok()
}

/// Where the symbolic link at `path` points, when it points at nothing.
pub(crate) fn dangling_link(path: &Path) -> Option<PathBuf> {
    let target = std::fs::read_link(path).ok()?;
    (!path.exists()).then_some(target)
}

/// Refuses a dangling symbolic link at `path`: it is not a file of ours to read or keep.
pub(crate) fn refuse_dangling_link(path: &Path) -> Result<()> {
    match dangling_link(path) {
        Some(target) => Err(Error::DanglingLink { path: path.to_path_buf(), target }),
        None => Ok(()),
    }
}

/// Removes whatever file or link is at `path` (a link itself, never its target); fine if none.
pub(crate) fn remove_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(cause) if cause.kind() != std::io::ErrorKind::NotFound => {
            Err(Error::Io { what: "cannot remove", path: path.to_path_buf(), cause })
        }
        _ => Ok(()),
    }
}

/// The marker of our temporary files: `.<name>.partial-<pid>-<n>`.
const TEMP_MARK: &str = ".partial-";

/// A temporary name beside `target`, unique to this process and call.
fn temp_name(target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    target.with_file_name(format!(".{name}{TEMP_MARK}{}-{n}", std::process::id()))
}

/// Whether `name` is one of our temporary files' names.
pub(crate) fn is_temporary(name: &str) -> bool {
    name.strip_prefix('.').is_some_and(|n| n.contains(TEMP_MARK))
}

/// Whether a process with this id is running (on other systems: assume it is).
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
        // SAFETY: signal 0 only checks whether the process exists; nothing is sent.
        let status = unsafe { libc::kill(pid, 0) };
        status == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes the temporary files in `dir` that processes no longer running left behind (a
/// `kill -9` during a write); returns the removed paths. Others' live temporaries stay.
pub(crate) fn remove_stale_temporaries(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(cause) if cause.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(cause) => return Err(Error::Io { what: "cannot list", path: dir.to_path_buf(), cause }),
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some((_, tail)) = name.strip_prefix('.').and_then(|n| n.rsplit_once(TEMP_MARK)) else { continue };
        let Some(pid) = tail.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != std::process::id() && !process_alive(pid) {
            remove_if_present(&entry.path())?;
            removed.push(entry.path());
        }
    }
    Ok(removed)
}

/// Writes `bytes` to `path`, complete or not at all (see [`AtomicFile`]).
pub fn write_whole(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<()> {
    write_closed(path, bytes, overwrite)?.commit()
}

/// `bytes` written whole for `path`, still under a temporary name: published by
/// [`ClosedFile::commit`], with others written the same way.
pub(crate) fn write_closed(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<ClosedFile> {
    let mut file = AtomicFile::create(path, overwrite)?;
    std::io::Write::write_all(&mut file, bytes).map_err(|cause| Error::Io {
        what: "cannot write",
        path: path.to_path_buf(),
        cause,
    })?;
    file.close()
}

/// A file being written; call [`AtomicFile::commit`] to publish it. Dropping it uncommitted
/// removes the temporary file and leaves any previous file at the target untouched.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    overwrite: Overwrite,
    writer: Option<BufWriter<File>>,
    committed: bool,
}

impl AtomicFile {
    pub fn create(target: impl AsRef<Path>, overwrite: Overwrite) -> Result<Self> {
        let target = target.as_ref().to_path_buf();
        if overwrite == Overwrite::Refuse && occupied(&target) {
            return Err(Error::WouldOverwrite { path: target });
        }
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            create_dir(parent)?;
        }
        let temp = temp_name(&target);
        let file = create_new(&temp)?;
        Ok(Self { target, temp, overwrite, writer: Some(BufWriter::new(file)), committed: false })
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs and moves the file into place: over the target with
    /// [`Overwrite::Replace`] (a link there is replaced, not followed), and only if nothing is
    /// there yet with [`Overwrite::Refuse`], checked atomically. On failure the temporary file
    /// is removed (by drop) and the target keeps its previous content.
    pub fn commit(self) -> Result<()> {
        self.close()?.commit()
    }

    /// Flushes, syncs and closes the file, still under its temporary name: a set of files is
    /// published together by committing each once all are written ([`ClosedFile::commit`]).
    pub fn close(mut self) -> Result<ClosedFile> {
        let writer = self.writer.take().expect("writer is present until commit");
        let write_error = |source| Error::Io { what: "cannot write", path: self.temp.clone(), cause: source };
        let file = writer.into_inner().map_err(|e| write_error(e.into_error()))?;
        file.sync_all().map_err(write_error)?;
        drop(file);
        // The temporary file is the closed one's now: not removed by this drop.
        self.committed = true;
        Ok(ClosedFile {
            target: std::mem::take(&mut self.target),
            temp: std::mem::take(&mut self.temp),
            overwrite: self.overwrite,
            committed: false,
        })
    }
}

/// A whole file written under a temporary name beside its target, waiting to be moved into
/// place; removed if dropped before [`ClosedFile::commit`].
#[derive(Debug)]
pub struct ClosedFile {
    target: PathBuf,
    temp: PathBuf,
    overwrite: Overwrite,
    committed: bool,
}

impl ClosedFile {
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the file into place (see [`AtomicFile::commit`]).
    pub fn commit(mut self) -> Result<()> {
        let moved = match self.overwrite {
            Overwrite::Replace => std::fs::rename(&self.temp, &self.target),
            // A hard link fails if the target exists, where a rename would replace it.
            Overwrite::Refuse => match std::fs::hard_link(&self.temp, &self.target) {
                Ok(()) => {
                    let _ = std::fs::remove_file(&self.temp);
                    Ok(())
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(e),
                // A file system without hard links: check, then rename (our callers hold the
                // run folder's lock, so nothing of ours can come in between).
                Err(_) if occupied(&self.target) => Err(std::io::ErrorKind::AlreadyExists.into()),
                Err(_) => std::fs::rename(&self.temp, &self.target),
            },
        };
        moved.map_err(|cause| match cause.kind() {
            std::io::ErrorKind::AlreadyExists => Error::WouldOverwrite { path: self.target.clone() },
            _ => Error::Io { what: "cannot move the finished file to", path: self.target.clone(), cause },
        })?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for ClosedFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.as_mut().expect("writer is present until commit").write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.as_mut().expect("writer is present until commit").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            drop(self.writer.take());
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// An exclusive lock on a run folder, held by one process for as long as it writes there. It is
/// an advisory lock (`File::try_lock`, `flock` on Unix) on `.mfea-rl.lock` in the folder, so a killed process leaves no lock
/// behind (the kernel drops it), and the holder removes the file when it is done. The file holds
/// the holder's process id and host name, for the next one's error. On a shared file system the
/// lock holds across machines where the file system's locks do (NFSv4, Lustre mounted with
/// `flock`).
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
}

impl RunLock {
    /// Locks `dir` (creating it), or fails at once with [`Error::RunInUse`].
    pub(crate) fn acquire(dir: &Path) -> Result<Self> {
        Self::acquire_named(dir, crate::run_folder::LOCK)
    }

    /// Locks `dir` by the lock file `name` in it (creating the folder): another lock of the
    /// same folder, such as a shard's in a pipeline's output folder. Fails at once with
    /// [`Error::RunInUse`].
    pub(crate) fn acquire_named(dir: &Path, name: &str) -> Result<Self> {
        create_dir(dir)?;
        let path = dir.join(name);
        // A holder removes the file before it lets go, so a file we lock may already be gone
        // from the folder: then lock the new one.
        for _ in 0..100 {
            let mut file = open_lock_file(&path)?;
            if !try_lock(&file, &path)? {
                return Err(Error::RunInUse { path: dir.to_path_buf(), holder: holder(&path) });
            }
            if !same_file(&file, &path) {
                continue;
            }
            file.set_len(0)
                .and_then(|()| file.write_all(format!("{} {}", std::process::id(), host_name()).as_bytes()))
                .map_err(|cause| Error::Io { what: "cannot write", path: path.clone(), cause })?;
            return Ok(Self { file, path });
        }
        Err(Error::RunInUse { path: dir.to_path_buf(), holder: "processes that keep replacing it".into() })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still locked (the lock goes with the descriptor, after this).
        if same_file(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Who writes in a run folder, as far as its lock file tells without taking the lock (which
/// would refuse a writer starting at that moment).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Writer {
    /// The lock file names a process that is alive.
    Alive(u32),
    /// The lock file names a process that no longer exists: it was killed while writing.
    Gone(u32),
    /// No lock file (or none with a pid): nobody writes there now.
    Nobody,
}

/// The writer of run folder `dir` (see [`Writer`]).
pub fn writer(dir: &Path) -> Writer {
    let Ok(text) = std::fs::read_to_string(dir.join(crate::run_folder::LOCK)) else { return Writer::Nobody };
    let Some((pid, host)) = lock_holder(&text) else { return Writer::Nobody };
    // A process on another machine cannot be looked for from here: take it as alive.
    let elsewhere = host.is_some_and(|host| host != host_name());
    if elsewhere || process_alive(pid) { Writer::Alive(pid) } else { Writer::Gone(pid) }
}

/// A lock file's process id and host (files of earlier versions hold the id alone).
fn lock_holder(text: &str) -> Option<(u32, Option<&str>)> {
    let mut words = text.split_whitespace();
    let pid = words.next()?.parse().ok()?;
    Some((pid, words.next()))
}

/// This machine's name (empty where the system will not say).
pub fn host_name() -> String {
    #[cfg(unix)]
    {
        let mut buffer = [0u8; 256];
        // SAFETY: the buffer is valid for its length; gethostname writes at most that much.
        if unsafe { libc::gethostname(buffer.as_mut_ptr().cast(), buffer.len()) } == 0 {
            let end = buffer.iter().position(|&b| b == 0).unwrap_or(buffer.len());
            return String::from_utf8_lossy(&buffer[..end]).into_owned();
        }
    }
    std::env::var("HOSTNAME").unwrap_or_default()
}

/// Who holds a lock file: the pid its holder writes right after locking (waited for briefly,
/// since a holder that has just locked may not have written it yet).
fn holder(path: &Path) -> String {
    for _ in 0..20 {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        match lock_holder(&text) {
            Some((pid, Some(host))) => return format!("process {pid} on {host}"),
            Some((pid, None)) => return format!("process {pid}"),
            None => {}
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    "another process".to_string()
}

fn open_lock_file(path: &Path) -> Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true).write(true).create(true).truncate(false);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW);
    }
    options.open(path).map_err(|cause| Error::Io {
        what: "cannot open the lock file",
        path: path.to_path_buf(),
        cause,
    })
}

/// Takes the lock without waiting (the standard library's `flock`): `false` if another process
/// holds it.
fn try_lock(file: &File, path: &Path) -> Result<bool> {
    match file.try_lock() {
        Ok(()) => Ok(true),
        Err(std::fs::TryLockError::WouldBlock) => Ok(false),
        Err(std::fs::TryLockError::Error(cause)) => {
            Err(Error::Io { what: "cannot lock", path: path.to_path_buf(), cause })
        }
    }
}

/// Whether `path` still names the file open as `file`.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::symlink_metadata(path)) {
            (Ok(open), Ok(named)) => open.dev() == named.dev() && open.ino() == named.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}
