//! Every file the program writes goes through here: a unique temporary file in the target's own folder, renamed into place only over a regular file (or nothing), never over one of the command's inputs.
//!
//! Why each rule: renaming over a device node or FIFO would replace it with a regular file; a
//! target that is also an input would be destroyed by the write; two commands writing one target
//! at once must each write whole files (the last rename wins) rather than interleave; a write
//! error (a full disk, `/dev/full`) must fail the command, not leave a short file as if complete.
//! Targets that are not regular files (devices, FIFOs, sockets, folders) are refused: a picture
//! or a recording sent to a terminal or a pipe is never what was meant, and refusing is the one
//! answer that cannot lose data.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Nothing was written: the target names no file, is not a regular file, has no folder or
    /// is one of the command's inputs; no temporary could be made beside it; or the bytes could
    /// not be made (a picture that does not encode as PNG).
    #[error("{}: {what}", path.display())]
    Refused {
        /// The target refused.
        path: PathBuf,
        /// Why, in words.
        what: String,
    },
    /// Creating, writing, syncing or renaming failed.
    #[error("writing {}: {source}", path.display())]
    Io {
        /// The file (or folder) the operation was on.
        path: PathBuf,
        /// The system's error.
        source: io::Error,
    },
}

/// A file being written: bytes go to a temporary beside the target, which [`Output::commit`]
/// renames into place. Dropped without a commit, the temporary is removed.
#[derive(Debug)]
pub struct Output {
    target: PathBuf,
    temp: PathBuf,
    file: Option<File>,
}

/// Why `path` cannot be written to, if it cannot: it exists and is not a regular file, its
/// folder does not exist, or it is the same file as one of `inputs`.
pub fn check_target(path: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    let refuse = |what: String| Err(OutputError::Refused { path: path.to_path_buf(), what });
    if path.as_os_str().is_empty() || path.file_name().is_none() {
        return refuse("names no file: give a file name".into());
    }
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() => {}
        // A link is followed to what it names, which must be a regular file too.
        Ok(m) if m.file_type().is_symlink() => match std::fs::metadata(path) {
            Ok(t) if t.is_file() => {}
            Ok(_) => return refuse("is a link to something that is not a regular file: give a file name".into()),
            Err(_) => return refuse("is a link to nothing: remove it or give another name".into()),
        },
        Ok(m) if m.is_dir() => return refuse("is a folder: give a file name inside it".into()),
        Ok(_) => return refuse("exists and is not a regular file (a device, FIFO or socket): give a file name".into()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return refuse(format!("cannot be looked at: {e}")),
    }
    let folder = folder_of(path);
    if !folder.is_dir() {
        return refuse(format!("its folder {} does not exist (it is not created for you): make it first", folder.display()));
    }
    for input in inputs {
        if same_file(path, input) {
            return refuse(format!(
                "is also this command's input {}: writing it would destroy what is read; give another name",
                input.display()
            ));
        }
    }
    Ok(())
}

/// Whether two paths name one existing file (through links, `..` and hard links alike).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `DIR` for `--out DIR`: used as it is when it is a folder, created when only it is missing
/// (its parent exists), refused otherwise.
pub fn out_dir(dir: &Path) -> Result<(), OutputError> {
    let refuse = |what: String| Err(OutputError::Refused { path: dir.to_path_buf(), what });
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => refuse("is not a folder: --out takes a folder".into()),
        Err(_) => {
            let parent = folder_of(dir);
            if !parent.is_dir() {
                return refuse(format!("neither it nor its parent {} exists: make the parent first", parent.display()));
            }
            match std::fs::create_dir(dir) {
                Ok(()) => Ok(()),
                // Made meanwhile by a command beside this one: as good.
                Err(_) if dir.is_dir() => Ok(()),
                Err(e) => Err(OutputError::Io { path: dir.to_path_buf(), source: e }),
            }
        }
    }
}

impl Output {
    /// Starts writing `target`, which must pass [`check_target`] against the command's `inputs`.
    pub fn create(target: &Path, inputs: &[&Path]) -> Result<Self, OutputError> {
        check_target(target, inputs)?;
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let folder = folder_of(target);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
        for attempt in 0..16 {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            // Hidden, beside the target (a rename within one file system is atomic), and unique to
            // this process, this write and this instant; `create_new` makes sure of it.
            let temp = folder.join(format!(".{name}.{}-{n}-{nanos}-{attempt}.partial", std::process::id()));
            match OpenOptions::new().write(true).create_new(true).open(&temp) {
                Ok(file) => return Ok(Self { target: target.to_path_buf(), temp, file: Some(file) }),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(OutputError::Io { path: target.to_path_buf(), source: e }),
            }
        }
        Err(OutputError::Refused { path: target.to_path_buf(), what: "no unique temporary name could be made beside it".into() })
    }

    /// Where the bytes go until the commit (a killed run's recording is left here).
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// The file the commit renames the temporary over.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Takes the temporary file out to write into (`None` once taken); [`Output::commit_file`]
    /// puts it back and commits.
    pub fn take_file(&mut self) -> Option<File> {
        self.file.take()
    }

    /// Flushes and syncs `file` (the one taken out), then renames the temporary into place.
    pub fn commit_file(mut self, file: File) -> Result<PathBuf, OutputError> {
        self.file = Some(file);
        self.commit()
    }

    /// Flushes and syncs the temporary, checks the target is still a regular file or absent, and
    /// renames the temporary over it.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let io_err = |path: &Path, source| OutputError::Io { path: path.to_path_buf(), source };
        if let Some(mut f) = self.file.take() {
            f.flush().and_then(|_| f.sync_all()).map_err(|e| io_err(&self.target, e))?;
        }
        // Something may have been put there while we wrote.
        check_target(&self.target, &[])?;
        std::fs::rename(&self.temp, &self.target).map_err(|e| io_err(&self.target, e))?;
        self.temp = PathBuf::new();
        Ok(self.target.clone())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if !self.temp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Opens `target`, an existing regular file that [`check_target`] accepts, to append to: for a
/// journal, which grows a line at a time as work finishes and which a rename could not keep.
/// Start it with [`write_file`], so that it too never lands on what it must not.
pub fn append_file(target: &Path, inputs: &[&Path]) -> Result<File, OutputError> {
    check_target(target, inputs)?;
    OpenOptions::new().append(true).open(target).map_err(|e| OutputError::Io { path: target.to_path_buf(), source: e })
}

/// Writes `bytes` to `target` through an [`Output`].
pub fn write_file(target: &Path, inputs: &[&Path], bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let mut out = Output::create(target, inputs)?;
    let mut file = out.take_file().ok_or_else(|| OutputError::Refused { path: target.to_path_buf(), what: "already written".into() })?;
    file.write_all(bytes).map_err(|e| OutputError::Io { path: target.to_path_buf(), source: e })?;
    out.commit_file(file)
}

/// A file that hands what has been written to the disk every [`SYNC_BYTES`] as it goes: the sync
/// before the rename then has only the tail left, where it had the whole file (16 ms of a 2 s
/// run's 0.4 s for its 7 MB here). On Linux the write-out is only started (`sync_file_range`),
/// and the disk writes while the recorder goes on encoding: a sync that waited for it stopped
/// the recorder for the disk's time, 8 ms for each 2 MiB in a good hour, and the run behind it
/// once the batches in flight were full. What makes a finished file safe is the sync before the
/// rename, in either case.
#[derive(Debug)]
pub struct Syncing {
    file: File,
    unsynced: u64,
}

/// How much is written between two syncs.
pub const SYNC_BYTES: u64 = 2 << 20;

impl Syncing {
    /// Writes to `file`, from its current position.
    pub fn new(file: File) -> Self {
        Self { file, unsynced: 0 }
    }

    /// The file back, for [`Output::commit_file`] to sync and rename.
    pub fn into_file(self) -> File {
        self.file
    }
}

impl Write for Syncing {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.unsynced += n as u64;
        if self.unsynced >= SYNC_BYTES {
            self.unsynced = 0;
            // The bytes are written whatever this says, so it cannot fail the write (the caller
            // would take them for lost): it only gets ahead of the sync before the rename, which
            // reports any error of the disk's (the kernel keeps it for that sync).
            let _ = start_write_out(&self.file);
        }
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Starts writing every dirty page of `file` to the disk without waiting for it.
#[cfg(target_os = "linux")]
fn start_write_out(file: &File) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    // SAFETY: a plain system call on a descriptor `file` owns and keeps open for the call; offset
    // and length 0 mean the whole file, and the flag only starts the write-out.
    let r = unsafe { libc::sync_file_range(file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE) };
    if r == 0 { Ok(()) } else { Err(io::Error::last_os_error()) }
}

/// Elsewhere the data is synced, which waits for the disk.
#[cfg(not(target_os = "linux"))]
fn start_write_out(file: &File) -> io::Result<()> {
    file.sync_data()
}

/// Writes `image` as PNG to `path`, refusing to write over any of the command's `inputs`:
/// encoded in memory, then written through [`write_file`] (a unique temporary beside the
/// target, renamed only over a regular file), so two commands drawing one picture never mix
/// their bytes and a refused target is left as it was.
pub fn save_png<P>(image: &image::ImageBuffer<P, Vec<P::Subpixel>>, path: &Path, inputs: &[&Path]) -> Result<(), OutputError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let png =
        encode_png(image).map_err(|e| OutputError::Refused { path: path.to_path_buf(), what: format!("cannot be encoded as PNG: {e}") })?;
    write_file(path, inputs, &png).map(|_| ())
}

/// `image` as PNG bytes: fast deflate, every row filtered by Paeth's predictor. The `image`
/// crate's default tries all five filters on every row and keeps the best: 2.9 ms a 1280×720
/// picture here against 1.7 ms for Paeth alone, for files only 3 % smaller.
pub fn encode_png<P>(image: &image::ImageBuffer<P, Vec<P::Subpixel>>) -> Result<Vec<u8>, image::ImageError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::{EncodableLayout, ImageEncoder};
    let mut png = Vec::new();
    PngEncoder::new_with_quality(&mut png, CompressionType::Fast, FilterType::Paeth).write_image(
        image.as_raw().as_bytes(),
        image.width(),
        image.height(),
        P::COLOR_TYPE,
    )?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_syncing_file_holds_what_was_written() {
        let d = dir("syncing");
        let target = d.join("big.bin");
        let mut out = Output::create(&target, &[]).unwrap();
        let mut file = Syncing::new(out.take_file().unwrap());
        // Past two syncs, in writes of odd sizes.
        let bytes: Vec<u8> = (0..(2 * SYNC_BYTES + 12_345)).map(|i| (i * 7 % 251) as u8).collect();
        for chunk in bytes.chunks(100_003) {
            file.write_all(chunk).unwrap();
        }
        out.commit_file(file.into_file()).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), bytes);
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("koparka-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_is_replaced_whole_and_no_temporary_is_left() {
        let d = dir("whole");
        let t = d.join("a.txt");
        write_file(&t, &[], b"first").unwrap();
        write_file(&t, &[], b"second").unwrap();
        assert_eq!(std::fs::read(&t).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "no temporary left beside it");
        // Dropped without a commit: nothing appears, nothing is left.
        let out = Output::create(&d.join("b.txt"), &[]).unwrap();
        let temp = out.temp_path().to_path_buf();
        assert!(temp.exists());
        drop(out);
        assert!(!temp.exists() && !d.join("b.txt").exists());
    }

    #[test]
    fn folders_inputs_and_missing_folders_are_refused() {
        let d = dir("refused");
        let err = |r: Result<PathBuf, OutputError>| r.unwrap_err().to_string();
        assert!(err(write_file(&d, &[], b"x")).contains("is a folder"));
        assert!(err(write_file(&d.join("no/such/x.png"), &[], b"x")).contains("does not exist"));
        assert!(!d.join("no").exists(), "no folder is made");
        let input = d.join("in.mcap");
        std::fs::write(&input, b"data").unwrap();
        let via = d.join("..").join(d.file_name().unwrap()).join("in.mcap");
        assert!(err(write_file(&via, &[&input], b"x")).contains("also this command's input"));
        assert_eq!(std::fs::read(&input).unwrap(), b"data");
    }

    #[test]
    fn a_fifo_a_link_to_one_and_a_dangling_link_are_refused() {
        let d = dir("special");
        let fifo = d.join("pipe");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let msg = write_file(&fifo, &[], b"x").unwrap_err().to_string();
        assert!(msg.contains("not a regular file"), "{msg}");
        std::os::unix::fs::symlink(&fifo, d.join("to-pipe")).unwrap();
        assert!(write_file(&d.join("to-pipe"), &[], b"x").unwrap_err().to_string().contains("not a regular file"));
        std::os::unix::fs::symlink(d.join("nothing"), d.join("dangling")).unwrap();
        assert!(write_file(&d.join("dangling"), &[], b"x").unwrap_err().to_string().contains("link to nothing"));
        // Still a FIFO: nothing was renamed over it.
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    }

    #[test]
    fn out_dir_is_made_only_under_a_parent_that_exists() {
        let d = dir("outdir");
        out_dir(&d.join("new")).unwrap();
        assert!(d.join("new").is_dir());
        assert!(out_dir(&d.join("a/b")).unwrap_err().to_string().contains("parent"));
        std::fs::write(d.join("file"), b"").unwrap();
        assert!(out_dir(&d.join("file")).unwrap_err().to_string().contains("not a folder"));
    }
}
