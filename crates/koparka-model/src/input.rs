//! Opening and reading input files with their size bounded before a byte is read: folders refused, pipes and devices read to at most the limit plus one byte.

use std::fs::{File, Metadata};
use std::io::{self, Read};
use std::path::Path;

/// What kind of input a file is, and how much of it may be read.
#[derive(Clone, Copy, Debug)]
pub struct Limit {
    /// What the file should be, for messages: "a scene file", "a mesh file".
    pub what: &'static str,
    /// The most bytes it may hold.
    pub bytes: u64,
    /// What to do about a file over the limit, said after the limit.
    pub fix: &'static str,
}

impl Limit {
    /// The error for an input over the limit: `size` when it is known (a regular file), else
    /// the input went on past the limit (a pipe or a device).
    pub fn exceeded(&self, size: Option<u64>) -> io::Error {
        let (what, limit, fix) = (self.what, limit_words(self.bytes), self.fix);
        let size = size.map_or_else(|| "it goes on past that".to_string(), |s| format!("it holds {s} bytes"));
        invalid(format!("{what} is larger than the {limit} limit ({size}): {fix}"))
    }
}

/// A limit as a message says it: `4194304-byte (4 MiB)`, as in "the 4194304-byte (4 MiB) limit".
pub fn limit_words(n: u64) -> String {
    match n {
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{n}-byte ({} MiB)", n >> 20),
        n if n >= 1 << 10 && n % (1 << 10) == 0 => format!("{n}-byte ({} KiB)", n >> 10),
        n => format!("{n}-byte"),
    }
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

/// What a file that is not a regular file is, for messages: `a FIFO (named pipe)`.
pub fn kind(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a folder";
    }
    if t.is_file() {
        return "a regular file";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// An input opened for reading: the file, and its size where that means something (a
/// regular file's; a pipe's or a device's reported size does not).
pub struct Opened {
    pub file: File,
    pub size: Option<u64>,
    /// Whether it is a FIFO (a named pipe, or a pipe named by `/dev/fd/N`).
    pub fifo: bool,
}

/// Opens `path` for reading as `what` ("a recording"), refusing a folder by name. Symbolic links
/// are followed. A FIFO is opened without waiting for a writer (opening one blocks until a writer
/// comes, which may be never, and no signal ends that wait cleanly): with a writer there, it is
/// read as a pipe is, as the writer writes; with none, [`read_opened`] says so.
pub fn open(path: &Path, what: &str) -> io::Result<Opened> {
    let meta = std::fs::metadata(path)?;
    if meta.is_dir() {
        return Err(invalid(format!("it is a folder, not {what}: give the path of the file inside it")));
    }
    let file = open_without_waiting(path)?;
    // The size of what was opened, not of what the path named a moment before.
    let meta = file.metadata()?;
    let size = meta.is_file().then_some(meta.len());
    Ok(Opened { file, size, fifo: is_fifo(&meta) })
}

#[cfg(unix)]
fn open_without_waiting(path: &Path) -> io::Result<File> {
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::OpenOptionsExt;
    let file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path)?;
    // Opened: reads wait for data again, as a pipe's reader expects (a FIFO's writer may be slow).
    // SAFETY: plain fcntl calls on a descriptor `file` owns and keeps open for the calls.
    let flags = unsafe { libc::fcntl(file.as_raw_fd(), libc::F_GETFL) };
    if flags < 0 || unsafe { libc::fcntl(file.as_raw_fd(), libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(io::Error::last_os_error());
    }
    // A FIFO's writer may open it a moment after this reader did (a program started beside this
    // one): wait for it, a bounded while, rather than read nothing at once and call the input
    // empty. Linux reports a FIFO that never had a writer as neither readable nor hung up, so
    // poll returns as soon as a writer has written or come and gone, and the wait stays bounded
    // whatever the signals (each slice returns on one).
    if file.metadata().is_ok_and(|m| is_fifo(&m)) {
        let mut fd = libc::pollfd { fd: file.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        for _ in 0..FIFO_WRITER_WAIT_SLICES {
            // SAFETY: one pollfd, valid for the call, on a descriptor `file` keeps open.
            if unsafe { libc::poll(&mut fd, 1, 100) } > 0 {
                break;
            }
        }
    }
    Ok(file)
}

/// How long a FIFO's reader waits for a writer, in slices of 100 ms: ten seconds.
#[cfg(unix)]
const FIFO_WRITER_WAIT_SLICES: usize = 100;

#[cfg(not(unix))]
fn open_without_waiting(path: &Path) -> io::Result<File> {
    File::open(path)
}

fn is_fifo(meta: &Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        meta.file_type().is_fifo()
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        false
    }
}

/// Opens `path` as a regular file only: a pipe, a device or a folder is refused before it is
/// opened, since opening a FIFO with no writer would wait for ever and a device never ends.
pub fn open_regular(path: &Path, what: &str) -> io::Result<Opened> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(invalid(format!("it is {}, not {what}: give a regular file", kind(&meta))));
    }
    open(path, what)
}

/// Reads an opened input whole: refused before reading if its size is over the limit, and
/// never more than the limit plus one byte read in any case (a file that grows, a pipe, a device).
pub fn read_opened(opened: Opened, limit: &Limit) -> io::Result<Vec<u8>> {
    if let Some(size) = opened.size
        && size > limit.bytes
    {
        return Err(limit.exceeded(Some(size)));
    }
    let mut out = Vec::with_capacity(opened.size.unwrap_or(0) as usize);
    opened.file.take(limit.bytes.saturating_add(1)).read_to_end(&mut out)?;
    if out.len() as u64 > limit.bytes {
        return Err(limit.exceeded(opened.size.filter(|&s| s > limit.bytes)));
    }
    if out.is_empty() && opened.fifo {
        return Err(invalid(format!(
            "it is a FIFO (named pipe) and nothing was written to it (no program had it open to write): \
             start the program that writes {}, or give a regular file",
            limit.what
        )));
    }
    Ok(out)
}

/// Reads `path` whole within `limit`: see [`open`] and [`read_opened`].
pub fn read(path: &Path, limit: &Limit) -> io::Result<Vec<u8>> {
    read_opened(open(path, limit.what)?, limit)
}

/// Reads `path` as UTF-8 text within `limit`.
pub fn read_text(path: &Path, limit: &Limit) -> io::Result<String> {
    let bytes = read(path, limit)?;
    String::from_utf8(bytes).map_err(|_| io::Error::new(io::ErrorKind::InvalidData, format!("{} must be text (UTF-8)", limit.what)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: Limit = Limit { what: "a test file", bytes: 8, fix: "make it shorter" };

    #[test]
    fn limits_are_checked_on_regular_files_and_devices() {
        let dir = std::env::temp_dir().join(format!("koparka-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (ok, big) = (dir.join("ok"), dir.join("big"));
        std::fs::write(&ok, b"12345678").unwrap();
        std::fs::write(&big, b"123456789").unwrap();
        assert_eq!(read(&ok, &TINY).unwrap(), b"12345678");
        let e = read(&big, &TINY).unwrap_err().to_string();
        assert!(e.contains("larger than the 8-byte limit (it holds 9 bytes): make it shorter"), "{e}");
        let e = read(&dir, &TINY).unwrap_err().to_string();
        assert!(e.contains("folder"), "{e}");
        #[cfg(unix)]
        {
            let e = read(Path::new("/dev/zero"), &TINY).unwrap_err().to_string();
            assert!(e.contains("larger than the 8-byte limit (it goes on past that)"), "{e}");
            let e = open_regular(Path::new("/dev/zero"), "a test file").err().unwrap().to_string();
            assert!(e.contains("a character device"), "{e}");
            // A FIFO with no writer is not waited for.
            let fifo = dir.join("fifo");
            assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
            let e = read(&fifo, &TINY).unwrap_err().to_string();
            assert!(e.contains("FIFO") && e.contains("nothing was written"), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(limit_words(4 << 20), "4194304-byte (4 MiB)");
    }
}
