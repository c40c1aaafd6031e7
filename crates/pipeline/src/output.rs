//! Writing results: an output directory that appears whole or not at all, that never replaces
//! what eyeforge did not write, and the files in it.
//!
//! Every command writes into a hidden sibling directory (`.DIR.tmp-PID-N`) and renames it onto
//! `DIR` only when everything succeeded, so a failed run leaves no partial output behind. The
//! finished directory carries a manifest ([`MANIFEST`]: the command and every file it wrote).
//! An existing `DIR` is replaced only when it is empty, or when that manifest says an earlier
//! run of the same command wrote it and it holds nothing else; anything else needs
//! [`OutputRules::force`]. A directory that holds an input of the run, or the current
//! directory, is never replaced. A run interrupted by SIGINT or SIGTERM removes its staging
//! directory ([`abandon_all`], called by the CLI); one that is killed leaves it, and any later
//! run next to it removes it.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use eyeforge_core::Grid2;

use crate::error::{Error, Result};
use crate::segment::Segmentation;

/// The manifest every finished output directory holds: who wrote it and which files.
pub const MANIFEST: &str = ".eyeforge-output.json";

/// The file that marks a staging directory as eyeforge's, so that a later run may remove it.
const STAGING_MARK: &str = ".eyeforge-staging";

/// A directory with more entries than this is not walked: it is not an eyeforge output.
const MAX_WALK: usize = 200_000;

/// Who writes an output directory and what it may replace.
#[derive(Clone, Debug)]
pub struct OutputRules {
    command: String,
    force: bool,
    replace_own: bool,
    inputs: Vec<PathBuf>,
    confine: Option<PathBuf>,
}

impl OutputRules {
    /// The rules of `eyeforge COMMAND`: a new directory, or one that an earlier run of the same
    /// command wrote.
    pub fn new(command: &str) -> Self {
        Self {
            command: command.to_string(),
            force: false,
            replace_own: true,
            inputs: Vec::new(),
            confine: None,
        }
    }

    /// With `force`, an existing directory is replaced whatever it holds (except an input of
    /// the run or the current directory).
    #[must_use]
    pub fn force(mut self, force: bool) -> Self {
        self.force = force;
        self
    }

    /// Without `force`, not even an earlier output of the same command is replaced (the
    /// workbench's Save, which asks first).
    #[must_use]
    pub fn never_replace(mut self) -> Self {
        self.replace_own = false;
        self
    }

    /// `path` is read by this run: the output directory must not hold it.
    #[must_use]
    pub fn input(mut self, path: impl Into<PathBuf>) -> Self {
        self.inputs.push(path.into());
        self
    }

    /// Every write stays inside the canonical directory `root`, checked where it is made, not
    /// before: the parent directory is opened (a symbolic link as its last name refused) and
    /// the path it really has, read back from the open descriptor, must lie in `root`; the
    /// staging directory is made and then written through its own descriptor, so a directory
    /// swapped for a link after the check cannot lead the files out (Linux; elsewhere the
    /// check is made on the resolved path). For a server that writes where a client says.
    #[must_use]
    pub fn confine_to(mut self, root: impl Into<PathBuf>) -> Self {
        self.confine = Some(root.into());
        self
    }

    /// [`OutputRules::input`] in place.
    pub fn add_input(&mut self, path: impl Into<PathBuf>) {
        self.inputs.push(path.into());
    }

    /// The command's name, as the manifest records it.
    pub fn command(&self) -> &str {
        &self.command
    }
}

/// What the manifest says.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Manifest {
    written_by: String,
    command: String,
    files: Vec<String>,
}

/// An output directory under construction.
#[derive(Debug)]
pub struct OutputDir {
    /// The directory as the user named it (for messages).
    target: PathBuf,
    /// Where it is renamed to: `target`, or what `target` links to when it is a symbolic link.
    real: PathBuf,
    /// Where the files are written.
    tmp: PathBuf,
    /// The staging directory's own entry, which is renamed or removed (`tmp` but under
    /// [`OutputRules::confine_to`], where `tmp` names its descriptor).
    staged: PathBuf,
    rules: OutputRules,
    committed: bool,
    /// Under [`OutputRules::confine_to`]: the open parent and staging directories, through
    /// whose descriptors (`/proc/self/fd/N`) `real` and `tmp` are named.
    _held: Option<(std::fs::File, std::fs::File)>,
}

/// Opens the directory `p`, refusing a symbolic link as its last name.
fn open_dir(p: &Path) -> std::io::Result<std::fs::File> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_DIRECTORY | libc::O_NOFOLLOW);
    }
    o.open(p)
}

/// The open directory `f` (opened as `p`): where it really is, and a path that names it
/// whatever is renamed or linked later (Linux's `/proc/self/fd/N`; elsewhere `p` resolved).
fn held_dir(f: &std::fs::File, p: &Path) -> std::io::Result<(PathBuf, PathBuf)> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let at = PathBuf::from(format!("/proc/self/fd/{}", f.as_raw_fd()));
        if let Ok(real) = std::fs::read_link(&at) {
            return Ok((real, at));
        }
    }
    let _ = f;
    let real = p.canonicalize()?;
    Ok((real.clone(), real))
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// The staging directories of this process, removed by [`abandon_all`].
static ACTIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Set by [`abandon_all`]: no new file is started in a staging directory.
static STOPPING: AtomicBool = AtomicBool::new(false);

fn active() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    ACTIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// Whether [`abandon_all`] has run: an error the main thread meets now is the removal's
/// doing, and the signal handler is about to exit with the signal's code.
pub fn stopping() -> bool {
    STOPPING.load(Ordering::SeqCst)
}

/// Removes every staging directory this process has open, and stops new files from being
/// started in them: for a signal handler that then exits (SIGINT, SIGTERM).
pub fn abandon_all() {
    STOPPING.store(true, Ordering::SeqCst);
    let dirs = active().clone();
    for d in dirs {
        // A file being written meanwhile can make one pass fail with "not empty".
        for _ in 0..5 {
            if std::fs::remove_dir_all(&d).is_ok() || !d.exists() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
}

/// Whether `pid` is a process that still runs; `None` where that cannot be told.
fn process_alive(pid: u32) -> Option<bool> {
    if !Path::new("/proc/self").exists() {
        return None;
    }
    Some(pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists())
}

/// Removes the staging directories (`.NAME.tmp-PID-N`, and their `.old` twins) in `parent` that
/// runs left behind when they were killed: those whose process no longer exists and that carry
/// eyeforge's staging mark (or, from older versions, are named after `own_name`). Only where
/// that can be told (Linux's `/proc`); elsewhere they stay. Failures are ignored: a leftover
/// directory is untidy, not wrong.
fn remove_stale_staging(parent: &Path, own_name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    let own_prefix = format!(".{own_name}.tmp-");
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(f) = file_name.to_str() else {
            continue;
        };
        let Some((_, rest)) = f.strip_prefix('.').and_then(|f| f.rsplit_once(".tmp-")) else {
            continue;
        };
        let rest = rest.strip_suffix(".old").unwrap_or(rest);
        let mut parts = rest.split('-');
        let (Some(pid), Some(n), None) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let (Ok(pid), Ok(_)) = (pid.parse::<u32>(), n.parse::<u64>()) else {
            continue;
        };
        if process_alive(pid) != Some(false) || !entry.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        let path = entry.path();
        let ours = f.starts_with(&own_prefix)
            || path.join(STAGING_MARK).is_file()
            || path.join(MANIFEST).is_file();
        if ours {
            let _ = std::fs::remove_dir_all(&path);
        }
    }
}

/// Every file under `dir` (not following links), as `/`-separated relative paths; `None` when
/// there are more than [`MAX_WALK`] entries or one cannot be read.
fn list_files(dir: &Path) -> Option<BTreeSet<String>> {
    let mut out = BTreeSet::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    let mut seen = 0usize;
    while let Some((d, rel)) = stack.pop() {
        for entry in std::fs::read_dir(&d).ok()? {
            let entry = entry.ok()?;
            seen += 1;
            if seen > MAX_WALK {
                return None;
            }
            let name = entry.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            if entry.file_type().ok()?.is_dir() {
                stack.push((entry.path(), r));
            } else {
                out.insert(r);
            }
        }
    }
    Some(out)
}

/// The first few of `names`, for a message.
fn some_of(names: &[&String]) -> String {
    let mut s: Vec<String> = names.iter().take(3).map(|n| n.to_string()).collect();
    if names.len() > 3 {
        s.push(format!("and {} more", names.len() - 3));
    }
    s.join(", ")
}

/// Whether the existing directory `real` (named `shown` to the user) may be replaced under
/// `rules`: `Ok` when it may, a one-line [`Error::Usage`] saying why not and what to do.
fn check_replace(shown: &Path, real: &Path, rules: &OutputRules) -> Result<()> {
    let d = shown.display();
    let canon = real.canonicalize().map_err(|e| Error::io(shown, e))?;
    if let Ok(cwd) = std::env::current_dir().and_then(|c| c.canonicalize()) {
        if cwd.starts_with(&canon) {
            return Err(Error::Usage(format!(
                "{d}: is the current directory or holds it, which an output never replaces; \
                 name a new directory for the output"
            )));
        }
    }
    for input in &rules.inputs {
        if let Ok(ci) = input.canonicalize() {
            if ci.starts_with(&canon) {
                return Err(Error::Usage(format!(
                    "{d}: holds {}, an input of this run, which an output never replaces; \
                     choose another output directory",
                    input.display()
                )));
            }
        }
    }
    let Ok(mut entries) = std::fs::read_dir(real) else {
        return Err(Error::Usage(format!("{d}: exists and cannot be read")));
    };
    if entries.next().is_none() || rules.force {
        return Ok(());
    }
    let force_hint = "use --force to replace it, or choose another output directory";
    let manifest: Option<Manifest> = std::fs::read(real.join(MANIFEST))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let Some(m) = manifest else {
        return Err(Error::Usage(format!(
            "{d}: exists and was not written by eyeforge; {force_hint}"
        )));
    };
    if !rules.replace_own {
        return Err(Error::Usage(format!(
            "{d}: exists (written by `eyeforge {}`); {force_hint}",
            m.command
        )));
    }
    if m.command != rules.command {
        return Err(Error::Usage(format!(
            "{d}: was written by `eyeforge {}`, not `eyeforge {}`; {force_hint}",
            m.command, rules.command
        )));
    }
    let Some(files) = list_files(real) else {
        return Err(Error::Usage(format!(
            "{d}: holds more files than an eyeforge output; {force_hint}"
        )));
    };
    let written: BTreeSet<&str> = m.files.iter().map(String::as_str).collect();
    let extra: Vec<&String> = files
        .iter()
        .filter(|f| f.as_str() != MANIFEST && !written.contains(f.as_str()))
        .collect();
    if !extra.is_empty() {
        return Err(Error::Usage(format!(
            "{d}: holds files that eyeforge did not write ({}); {force_hint}",
            some_of(&extra)
        )));
    }
    Ok(())
}

impl OutputDir {
    /// Starts building the directory `target` (created or replaced on [`OutputDir::commit`])
    /// under `rules`.
    ///
    /// # Errors
    /// [`Error::Usage`] when `target` exists and may not be replaced (see the module doc), is
    /// not a directory, or lies under a regular file; [`Error::Io`] when the staging directory
    /// cannot be made.
    pub fn create(target: &Path, rules: &OutputRules) -> Result<Self> {
        if target.as_os_str().is_empty() {
            return Err(Error::Usage("the output directory name is empty".into()));
        }
        let d = target.display();
        let real = match std::fs::symlink_metadata(target) {
            Ok(m) if m.file_type().is_symlink() => match target.canonicalize() {
                Ok(r) if r.is_dir() => r,
                Ok(r) => {
                    return Err(Error::Usage(format!(
                        "{d}: links to {}, which is not a directory",
                        r.display()
                    )))
                }
                Err(_) => {
                    return Err(Error::Usage(format!(
                        "{d}: is a symbolic link to a missing directory"
                    )))
                }
            },
            Ok(m) if !m.is_dir() => {
                return Err(Error::Usage(format!("{d}: exists and is not a directory")))
            }
            _ => target.to_path_buf(),
        };
        // "." and ".." have no name to rename onto; so is the current directory's.
        let named = real.file_name().is_some_and(|n| n != "." && n != "..");
        if !named {
            return Err(Error::Usage(format!(
                "{d}: is the current directory or holds it, which an output never replaces; \
                 name a new directory for the output"
            )));
        }
        if real.is_dir() {
            check_replace(target, &real, rules)?;
        }
        let parent = match real.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // A directory cannot be made under a regular file: say which one (the system's error,
        // "File exists", names neither).
        if let Some(file) = parent
            .ancestors()
            .find(|a| !a.as_os_str().is_empty() && a.exists() && !a.is_dir())
        {
            return Err(Error::Usage(format!(
                "{d}: {} is a file, not a directory",
                file.display()
            )));
        }
        if !parent.is_dir() {
            std::fs::create_dir_all(&parent).map_err(|e| Error::io(target, e))?;
        }
        let name = real
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        remove_stale_staging(&parent, &name);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp_name = format!(".{name}.tmp-{}-{n}", std::process::id());
        let (real, tmp, staged, held) = match &rules.confine {
            None => {
                let tmp = parent.join(&tmp_name);
                std::fs::create_dir(&tmp).map_err(|e| Error::io(target, e))?;
                (real, tmp.clone(), tmp, None)
            }
            Some(root) => {
                // The root is not named: a server's client need not learn where it lies.
                let outside = || {
                    Error::Usage(format!(
                        "{d}: lies outside the directory outputs are confined to; name a \
                         directory inside it"
                    ))
                };
                let pf = open_dir(&parent).map_err(|_| outside())?;
                let (parent_real, parent_at) = held_dir(&pf, &parent).map_err(|_| outside())?;
                if !parent_real.starts_with(root) {
                    return Err(outside());
                }
                let tmp = parent_at.join(&tmp_name);
                std::fs::create_dir(&tmp).map_err(|e| Error::io(target, e))?;
                let tf = open_dir(&tmp).map_err(|e| Error::io(target, e))?;
                let (_, tmp_at) = held_dir(&tf, &tmp).map_err(|e| Error::io(target, e))?;
                let real_name = real
                    .file_name()
                    .map(|n| n.to_os_string())
                    .unwrap_or_default();
                (
                    parent_at.join(real_name),
                    tmp_at,
                    parent_at.join(&tmp_name),
                    Some((pf, tf)),
                )
            }
        };
        active().push(staged.clone());
        let out = Self {
            target: target.to_path_buf(),
            real,
            tmp,
            staged,
            rules: rules.clone(),
            committed: false,
            _held: held,
        };
        std::fs::write(out.tmp.join(STAGING_MARK), b"").map_err(|e| Error::io(target, e))?;
        Ok(out)
    }

    /// The directory being written (temporary until committed).
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The final location.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Path of `name` inside the directory being written; subdirectories are created.
    pub fn file(&self, name: &str) -> Result<PathBuf> {
        if STOPPING.load(Ordering::SeqCst) {
            return Err(Error::Cancelled);
        }
        let p = self.tmp.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(self.target.join(name), e))?;
        }
        Ok(p)
    }

    /// Writes `bytes` to `name`.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.file(name)?;
        let io = |e| Error::io(self.target.join(name), e);
        if self.rules.confine.is_none() {
            return std::fs::write(&p, bytes).map_err(io);
        }
        // A name made in the staging directory by someone else (a link) is not written through.
        let mut o = std::fs::OpenOptions::new();
        o.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            o.custom_flags(libc::O_NOFOLLOW);
        }
        o.open(&p).and_then(|mut f| f.write_all(bytes)).map_err(io)
    }

    /// Writes `name` through a buffered writer given to `f`.
    pub fn write_with<E: std::fmt::Display>(
        &self,
        name: &str,
        f: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::result::Result<(), E>,
    ) -> Result<()> {
        let p = self.file(name)?;
        let file = std::fs::File::create(&p).map_err(|e| Error::io(self.target.join(name), e))?;
        let mut w = std::io::BufWriter::new(file);
        f(&mut w)
            .map_err(|e| Error::io(self.target.join(name), std::io::Error::other(e.to_string())))?;
        w.flush().map_err(|e| Error::io(self.target.join(name), e))
    }

    /// Writes `value` as pretty JSON to `name`.
    pub fn write_json<T: serde::Serialize>(&self, name: &str, value: &T) -> Result<()> {
        let text = serde_json::to_string_pretty(value)
            .map_err(|e| Error::io(self.target.join(name), std::io::Error::other(e)))?;
        self.write(name, text.as_bytes())
    }

    /// Moves the finished directory into place, replacing an existing one that may be replaced
    /// (checked again: it may have changed during the run), and writes the manifest.
    pub fn commit(mut self) -> Result<PathBuf> {
        let _ = std::fs::remove_file(self.tmp.join(STAGING_MARK));
        let files: Vec<String> = list_files(&self.tmp)
            .unwrap_or_default()
            .into_iter()
            .filter(|f| f != MANIFEST)
            .collect();
        let manifest = Manifest {
            written_by: format!("eyeforge {}", env!("CARGO_PKG_VERSION")),
            command: self.rules.command.clone(),
            files,
        };
        let text = serde_json::to_string_pretty(&manifest)
            .map_err(|e| Error::io(self.target.join(MANIFEST), std::io::Error::other(e)))?;
        std::fs::write(self.tmp.join(MANIFEST), text)
            .map_err(|e| Error::io(self.target.join(MANIFEST), e))?;
        let had_old = self.real.is_dir();
        if had_old {
            check_replace(&self.target, &self.real, &self.rules)?;
        }
        let mut old = self.staged.clone().into_os_string();
        old.push(".old");
        let old = PathBuf::from(old);
        if had_old {
            std::fs::rename(&self.real, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        if let Err(e) = std::fs::rename(&self.staged, &self.real) {
            if had_old {
                let _ = std::fs::rename(&old, &self.real);
            }
            return Err(Error::io(&self.target, e));
        }
        self.committed = true;
        self.forget();
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(self.target.clone())
    }

    /// Takes the staging directory off the list [`abandon_all`] removes.
    fn forget(&self) {
        active().retain(|p| p != &self.staged);
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staged);
            self.forget();
        }
    }
}

/// Colour of the `index`-th structure in overlays; the model's known structures keep fixed colours.
pub fn structure_colour(name: &str, index: usize) -> [u8; 3] {
    use eyeforge_core::Structure;
    match Structure::from_name(name) {
        Some(Structure::GlobeOuter) => [255, 140, 0],
        Some(Structure::GlobeInner) => [0, 200, 255],
        Some(Structure::Lens) => [50, 230, 50],
        Some(Structure::Iris) => [255, 0, 200],
        Some(Structure::CiliaryBody) => [255, 235, 0],
        None => {
            const PALETTE: [[u8; 3]; 6] = [
                [230, 25, 75],
                [60, 180, 75],
                [0, 130, 200],
                [245, 130, 48],
                [145, 30, 180],
                [70, 240, 240],
            ];
            PALETTE[index % PALETTE.len()]
        }
    }
}

/// The closed polygon through `points` (image pixels) as a tiny-skia path: pixel centre
/// `(i, j)` is at `(i + 0.5, j + 0.5)` in tiny-skia's continuous frame.
pub(crate) fn closed_path(points: impl Iterator<Item = (f64, f64)>) -> Option<tiny_skia::Path> {
    let mut pb = tiny_skia::PathBuilder::new();
    for (k, (x, y)) in points.enumerate() {
        let (x, y) = (x as f32 + 0.5, y as f32 + 0.5);
        if k == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    pb.close();
    pb.finish()
}

/// Draws every structure's contours over the image (Figure 5 of Dai et al. 2010), and where
/// tissue was cut off the outer wall with a legend (the segmentation's `wall_cuts`), returns
/// RGB8.
pub fn overlay(rgb: &[u8], width: u32, height: u32, seg: &Segmentation) -> Vec<u8> {
    let Some(mut pm) = tiny_skia::Pixmap::new(width, height) else {
        return rgb.to_vec();
    };
    for (px, src) in pm.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        px.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    let stroke_w = (width.max(height) as f32 / 500.0).clamp(1.0, 8.0);
    for (i, s) in seg.structures.iter().enumerate() {
        let [r, g, b] = structure_colour(&s.name, i);
        let mut paint = tiny_skia::Paint::default();
        paint.set_color_rgba8(r, g, b, 255);
        paint.anti_alias = true;
        let stroke = tiny_skia::Stroke {
            width: stroke_w,
            ..Default::default()
        };
        for c in &s.contours {
            if let Some(path) = closed_path(c.points.iter().map(|p| (p.x, p.y))) {
                pm.stroke_path(
                    &path,
                    &paint,
                    &stroke,
                    tiny_skia::Transform::identity(),
                    None,
                );
            }
        }
    }
    crate::figures::draw_wall_cuts(&mut pm, seg, 1.0, stroke_w);
    pm.data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Writes a grid of f32 as a NumPy `.npy` file (little-endian, C order), readable by `numpy.load`.
pub fn write_npy_f32(w: &mut impl Write, g: &Grid2<f32>) -> std::io::Result<()> {
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}), }}",
        g.rows(),
        g.cols()
    );
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    w.write_all(b"\x93NUMPY\x01\x00")?;
    w.write_all(&(header.len() as u16).to_le_bytes())?;
    w.write_all(header.as_bytes())?;
    let mut buf = Vec::with_capacity(g.len() * 4);
    for v in g.as_slice() {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&buf)
}

/// Writes the outputs of `eyeforge segment` into `out` under `prefix` (`""` or `"sub/"`):
/// `contours.json`, `overlay.png`, and `phi/<structure>.npy` for every structure whose φ was kept.
pub fn write_segmentation(
    out: &OutputDir,
    prefix: &str,
    rgb: &[u8],
    seg: &Segmentation,
) -> Result<()> {
    out.write_json(&format!("{prefix}contours.json"), seg)?;
    let ov = overlay(rgb, seg.width, seg.height, seg);
    out.write_with(&format!("{prefix}overlay.png"), |w| {
        eyeforge_imageio::write_png_rgb8(w, seg.width, seg.height, &ov)
    })?;
    for s in &seg.structures {
        if let Some(phi) = &s.phi {
            out.write_with(&format!("{prefix}phi/{}.npy", s.name), |w| {
                write_npy_f32(w, phi)
            })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_output_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        {
            let o = OutputDir::create(&target, &OutputRules::new("test")).unwrap();
            o.write("a.txt", b"x").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    fn rules() -> OutputRules {
        OutputRules::new("test")
    }

    fn write_out(target: &Path, rules: &OutputRules, file: &str) -> Result<PathBuf> {
        let o = OutputDir::create(target, rules)?;
        o.write(file, b"new")?;
        o.commit()
    }

    #[test]
    fn a_new_directory_gets_a_manifest_of_its_files() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        write_out(&target, &rules(), "sub/a.txt").unwrap();
        let m: Manifest =
            serde_json::from_slice(&std::fs::read(target.join(MANIFEST)).unwrap()).unwrap();
        assert_eq!(m.command, "test");
        assert_eq!(m.files, vec!["sub/a.txt".to_string()]);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn an_earlier_output_of_the_same_command_is_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        write_out(&target, &rules(), "old.txt").unwrap();
        write_out(&target, &rules(), "sub/a.txt").unwrap();
        assert_eq!(std::fs::read(target.join("sub/a.txt")).unwrap(), b"new");
        assert!(!target.join("old.txt").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn an_empty_directory_is_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        std::fs::create_dir(&target).unwrap();
        write_out(&target, &rules(), "a.txt").unwrap();
        assert!(target.join("a.txt").is_file());
    }

    /// The user's files are never replaced without --force: a directory eyeforge did not
    /// write, one another command wrote, one that has gained a file since.
    #[test]
    fn what_eyeforge_did_not_write_is_refused_without_force() {
        let dir = tempfile::tempdir().unwrap();
        let mine = dir.path().join("mine");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("notes.txt"), b"mine").unwrap();
        let e = write_out(&mine, &rules(), "a.txt").unwrap_err().to_string();
        assert!(
            e.contains("was not written by eyeforge; use --force"),
            "{e}"
        );
        assert_eq!(std::fs::read(mine.join("notes.txt")).unwrap(), b"mine");

        let other = dir.path().join("other");
        write_out(&other, &OutputRules::new("mesh"), "m.msh").unwrap();
        let e = write_out(&other, &rules(), "a.txt")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("written by `eyeforge mesh`, not `eyeforge test`"),
            "{e}"
        );
        assert!(other.join("m.msh").is_file());

        let grown = dir.path().join("grown");
        write_out(&grown, &rules(), "a.txt").unwrap();
        std::fs::create_dir(grown.join("build")).unwrap();
        std::fs::write(grown.join("build/NOTES.txt"), b"mine").unwrap();
        let e = write_out(&grown, &rules(), "a.txt")
            .unwrap_err()
            .to_string();
        assert!(e.contains("did not write (build/NOTES.txt)"), "{e}");
        assert!(grown.join("build/NOTES.txt").is_file());
        // No staging directory is left by the refusals.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);

        write_out(&mine, &rules().force(true), "a.txt").unwrap();
        assert!(!mine.join("notes.txt").exists());
        assert!(mine.join("a.txt").is_file());
    }

    #[test]
    fn the_same_command_never_replaces_under_never_replace() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("s");
        write_out(&target, &rules(), "a.txt").unwrap();
        let e = write_out(&target, &rules().never_replace(), "b.txt")
            .unwrap_err()
            .to_string();
        assert!(e.contains("exists (written by `eyeforge test`)"), "{e}");
        write_out(&target, &rules().never_replace().force(true), "b.txt").unwrap();
        assert!(target.join("b.txt").is_file());
    }

    #[test]
    fn a_directory_holding_an_input_is_never_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("t2");
        std::fs::create_dir_all(target.join("in")).unwrap();
        let spec = target.join("in/spec.toml");
        std::fs::write(&spec, b"x").unwrap();
        let e = write_out(&target, &rules().force(true).input(&spec), "a")
            .unwrap_err()
            .to_string();
        assert!(e.contains("an input of this run"), "{e}");
        assert!(spec.is_file());
    }

    #[test]
    fn dot_and_dot_dot_are_refused() {
        for t in [".", "..", "a/.."] {
            let e = OutputDir::create(Path::new(t), &rules().force(true)).unwrap_err();
            assert!(e.to_string().contains("current directory"), "{t}: {e}");
            assert!(e.is_bad_input());
        }
    }

    /// A symbolic link given as the output is written through: the link stays a link.
    #[cfg(unix)]
    /// Under `confine_to`, a target whose parent leads out of the root is refused, and one
    /// whose parent is swapped for a link out of the root after the output was started is
    /// still written where it was started (Linux: through the held descriptors).
    #[test]
    #[cfg(target_os = "linux")]
    fn confined_writes_stay_where_they_were_checked() {
        let root = tempfile::tempdir().unwrap();
        let outside = tempfile::tempdir().unwrap();
        let root_dir = root.path().canonicalize().unwrap();
        std::os::unix::fs::symlink(outside.path(), root.path().join("link")).unwrap();
        let rules = || rules().confine_to(&root_dir);
        let e = OutputDir::create(&root.path().join("link/out"), &rules()).unwrap_err();
        assert!(e.to_string().contains("lies outside"), "{e}");
        assert_eq!(std::fs::read_dir(outside.path()).unwrap().count(), 0);

        std::fs::create_dir(root.path().join("a")).unwrap();
        let out = OutputDir::create(&root.path().join("a/out"), &rules()).unwrap();
        std::fs::rename(root.path().join("a"), root.path().join("b")).unwrap();
        std::os::unix::fs::symlink(outside.path(), root.path().join("a")).unwrap();
        out.write("spec.toml", b"x").unwrap();
        out.commit().unwrap();
        assert_eq!(
            std::fs::read(root.path().join("b/out/spec.toml")).unwrap(),
            b"x"
        );
        assert_eq!(std::fs::read_dir(outside.path()).unwrap().count(), 0);
        assert!(!root.path().join("b").read_dir().unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp-")));
    }

    #[test]
    fn a_symbolic_link_is_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real");
        let link = dir.path().join("link");
        write_out(&real, &rules(), "old.txt").unwrap();
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_out(&link, &rules(), "a.txt").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert!(real.join("a.txt").is_file());
        assert!(!real.join("old.txt").exists());
        let dangling = dir.path().join("dangling");
        std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
        let e = write_out(&dangling, &rules(), "a").unwrap_err().to_string();
        assert!(e.contains("symbolic link to a missing directory"), "{e}");
    }

    #[test]
    fn npy_header_is_aligned() {
        let g = Grid2::from_fn(3, 5, |r, c| (r * 5 + c) as f32);
        let mut v = Vec::new();
        write_npy_f32(&mut v, &g).unwrap();
        let hlen = u16::from_le_bytes([v[8], v[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(v.len(), 10 + hlen + 15 * 4);
        assert_eq!(&v[10 + hlen + 4..10 + hlen + 8], &1.0f32.to_le_bytes());
    }

    /// Staging directories left by runs that died (a pid that no longer exists) are removed by
    /// the next run next to them, whatever their name when they carry eyeforge's mark; one of a
    /// live process, or a user's directory of the same shape without the mark, stays.
    #[cfg(target_os = "linux")]
    #[test]
    fn stale_staging_directories_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        // A pid above the kernel's pid_max (4 194 304 at most) belongs to no process.
        let dead = dir.path().join(".out.tmp-4999999-0");
        let live = dir
            .path()
            .join(format!(".out.tmp-{}-99", std::process::id()));
        let other_marked = dir.path().join(".other.tmp-4999999-3");
        let other_old = dir.path().join(".other.tmp-4999999-4.old");
        let users = dir.path().join(".mine.tmp-4999999-0");
        for d in [&dead, &live, &other_marked, &other_old, &users] {
            std::fs::create_dir(d).unwrap();
            std::fs::write(d.join("f"), "x").unwrap();
        }
        std::fs::write(other_marked.join(STAGING_MARK), "").unwrap();
        std::fs::write(other_old.join(MANIFEST), "{}").unwrap();
        let out = OutputDir::create(&dir.path().join("out"), &rules()).unwrap();
        out.commit().unwrap();
        assert!(!dead.exists());
        assert!(!other_marked.exists());
        assert!(!other_old.exists());
        assert!(live.exists());
        assert!(users.exists());
    }
}
