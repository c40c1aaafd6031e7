//! Autosave: every session's state on disk in the working directory, so that a reload, an
//! evicted session or a restarted server loses nothing.
//!
//! Each session has a folder `.eyeforge/sessions/ID/` holding what Save writes (`spec.toml`,
//! `features.json`, the image, `contours.json`) and `session.json` (where it came from, when
//! it last changed). After every request the session's spec, feature points and segmentation
//! are compared with what was last written, and only what changed is written again, each file
//! through a temporary name and a rename so that a crash leaves the previous version whole.
//! Reopening (`POST /api/sessions {"source": "autosave", "id": …}`) keeps the session's id,
//! its address `#/session/ID`, and its segmentation (no segmenting again).
//!
//! The server writes only inside `.eyeforge/sessions/` and removes only folders there that
//! hold its own `session.json`: the oldest beyond [`KEEP`], never one of a live session.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use eyeforge_pipeline::segment::Segmentation;
use serde::{Deserialize, Serialize};

use crate::error::{ApiError, ApiResult};
use crate::paths::Root;
use crate::session::{self, Origin, Session, CONTOURS_NAME, FEATURES_NAME, SPEC_NAME};

/// The autosave folder, relative to the working directory (hidden: the file list skips it).
pub const DIR: &str = ".eyeforge/sessions";

/// Autosaved sessions kept; older ones (that no live session owns) are removed.
pub const KEEP: usize = 24;

/// A session folder's description of itself.
pub const META_NAME: &str = "session.json";

/// Largest `session.json` read back (it is a few hundred bytes).
const MAX_META: u64 = 64 << 10;

/// What `session.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Meta {
    /// The session id.
    pub id: String,
    /// Where the session started.
    pub origin: Origin,
    /// The image's file name in the folder, when there is one.
    pub image: Option<String>,
    /// Last change, seconds since 1970.
    pub updated: u64,
    /// Whether a segmentation was saved.
    pub segmented: bool,
    /// Whether the session had a model.
    pub model: bool,
}

/// The autosave store of one working directory.
#[derive(Debug)]
pub struct Autosaves {
    root: Root,
}

/// What a session last wrote to its folder, so that only changes are written.
#[derive(Debug)]
pub struct Mark {
    store: Arc<Autosaves>,
    id: String,
    image: bool,
    spec: Option<String>,
    features: Option<String>,
    seg: Option<Arc<Segmentation>>,
    model: bool,
    warned: bool,
}

/// A session id: 32 lowercase hex digits (as the server makes them).
pub fn valid_id(id: &str) -> bool {
    id.len() == 32
        && id
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

fn now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Refuses a symbolic link or a non-directory at `p` (a link planted there would send the
/// server's writes elsewhere).
fn real_dir(p: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.file_type().is_symlink() || !m.is_dir() => Err(std::io::Error::other(format!(
            "{} is not a plain directory",
            p.display()
        ))),
        Ok(_) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => std::fs::create_dir(p),
        Err(e) => Err(e),
    }
}

/// Writes `bytes` to `dir/name` through a temporary file and a rename.
fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NOFOLLOW);
    }
    let mut f = opts.open(&tmp)?;
    f.write_all(bytes)?;
    drop(f);
    std::fs::rename(&tmp, dir.join(name)).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

impl Autosaves {
    /// The store of the working directory `root`.
    pub fn new(root: Root) -> Self {
        Self { root }
    }

    fn folder(&self, id: &str) -> PathBuf {
        self.root.dir().join(DIR).join(id)
    }

    /// Makes `.eyeforge/sessions/ID/` (refusing symbolic links on the way).
    fn make_folder(&self, id: &str) -> std::io::Result<PathBuf> {
        let top = self.root.dir().join(".eyeforge");
        real_dir(&top)?;
        let all = top.join("sessions");
        real_dir(&all)?;
        let dir = all.join(id);
        real_dir(&dir)?;
        Ok(dir)
    }

    /// A mark for a new session `id`: nothing written yet.
    pub fn mark(self: &Arc<Self>, id: &str) -> Mark {
        Mark {
            store: self.clone(),
            id: id.to_string(),
            image: false,
            spec: None,
            features: None,
            seg: None,
            model: false,
            warned: false,
        }
    }

    /// The autosaved sessions, newest first.
    pub fn list(&self) -> Vec<Meta> {
        let Ok(rd) = std::fs::read_dir(self.root.dir().join(DIR)) else {
            return Vec::new();
        };
        let mut out: Vec<Meta> = rd
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                if !valid_id(&name) {
                    return None;
                }
                let (_, bytes) = self
                    .root
                    .read(&format!("{DIR}/{name}/{META_NAME}"), MAX_META)
                    .ok()?;
                let m: Meta = serde_json::from_slice(&bytes).ok()?;
                (m.id == name).then_some(m)
            })
            .collect();
        out.sort_by(|a, b| b.updated.cmp(&a.updated).then_with(|| a.id.cmp(&b.id)));
        out
    }

    /// Removes the oldest folders beyond [`KEEP`], except those in `live`.
    pub fn prune(&self, live: &dyn Fn(&str) -> bool) {
        for m in self.list().iter().skip(KEEP) {
            if !live(&m.id) {
                let _ = std::fs::remove_dir_all(self.folder(&m.id));
            }
        }
    }

    /// The session autosaved as `id`, as it was: its spec, feature points and segmentation
    /// (taken as saved: it is the session's own, whatever its age).
    ///
    /// # Errors
    /// 404 when there is no such autosave; the errors of reading a saved session.
    pub fn reopen(&self, id: &str, max_pixels: u64) -> ApiResult<Session> {
        if !valid_id(id) {
            return Err(ApiError::bad(format!(
                "{:?} is not a session id (32 hex digits)",
                id.chars().take(64).collect::<String>()
            )));
        }
        let rel = format!("{DIR}/{id}");
        let (_, bytes) = self
            .root
            .read(&format!("{rel}/{META_NAME}"), MAX_META)
            .map_err(|_| {
                ApiError::not_found(format!(
                    "no autosave of session {id}; open the image or a saved session again"
                ))
            })?;
        let meta: Meta = serde_json::from_slice(&bytes).map_err(|e| {
            ApiError::unprocessable(format!("{rel}/{META_NAME}: not a session description: {e}"))
        })?;
        let spec = format!("{rel}/{SPEC_NAME}");
        let mut s = if self.folder(id).join(SPEC_NAME).is_file() {
            session::spec_session_with(&self.root, &spec, max_pixels, session::Contours::Always)?
        } else if let Origin::Schematic { eye, axial_length } = &meta.origin {
            session::schematic_session(*eye, *axial_length)?
        } else {
            let name = meta.image.as_deref().ok_or_else(|| {
                ApiError::unprocessable(format!("{rel}/{META_NAME}: names no image"))
            })?;
            session::image_session(&self.root, &format!("{rel}/{name}"), 1 << 30, max_pixels)?
        };
        s.set_origin(meta.origin);
        Ok(s)
    }
}

/// Writes what changed in `s` since its last autosave. A failure (a read-only working
/// directory, say) is printed once and does not fail the request.
pub fn autosave(s: &mut Session) {
    let Some(mut mark) = s.autosave.take() else {
        return;
    };
    if let Err(e) = write_changes(&mut mark, s) {
        if !mark.warned {
            eprintln!(
                "eyeforge serve: could not autosave session {} in {DIR}: {e}",
                mark.id
            );
            mark.warned = true;
        }
    }
    s.autosave = Some(mark);
}

fn write_changes(mark: &mut Mark, s: &Session) -> std::io::Result<()> {
    let spec = s.spec_toml().ok();
    let features = spec.as_ref().map(|_| s.features_json());
    let seg_same = match (&mark.seg, s.segmentation()) {
        (Some(a), Some(b)) => Arc::ptr_eq(a, b),
        (None, None) => true,
        _ => false,
    };
    let model = s.model().is_some();
    let changed = !mark.image
        || spec != mark.spec
        || features != mark.features
        || !seg_same
        || model != mark.model;
    if !changed {
        return Ok(());
    }
    let dir = mark.store.make_folder(&mark.id)?;
    let image = s.inputs().image.as_ref();
    if !mark.image {
        if let Some(img) = image {
            write_atomic(&dir, &img.name, &img.bytes)?;
        }
    }
    // The segmentation first: a spec is never newer on disk than the contours it goes with.
    if !seg_same {
        match s.segmentation() {
            Some(seg) => {
                let json = serde_json::to_vec(seg.as_ref()).map_err(std::io::Error::other)?;
                write_atomic(&dir, CONTOURS_NAME, &json)?;
            }
            None => match std::fs::remove_file(dir.join(CONTOURS_NAME)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                _ => {}
            },
        }
    }
    if features != mark.features {
        if let Some(f) = &features {
            write_atomic(&dir, FEATURES_NAME, f.as_bytes())?;
        }
    }
    if spec != mark.spec {
        if let Some(t) = &spec {
            write_atomic(&dir, SPEC_NAME, t.as_bytes())?;
        }
    }
    let meta = Meta {
        id: mark.id.clone(),
        origin: s.origin().clone(),
        image: image.map(|i| i.name.clone()),
        updated: now(),
        segmented: s.segmentation().is_some(),
        model,
    };
    let text = serde_json::to_vec_pretty(&meta).map_err(std::io::Error::other)?;
    write_atomic(&dir, META_NAME, &text)?;
    mark.image = true;
    mark.spec = spec;
    mark.features = features;
    mark.seg = s.segmentation().cloned();
    mark.model = model;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_32_hex_digits() {
        assert!(valid_id("0123456789abcdef0123456789abcdef"));
        for bad in [
            "",
            "0123456789abcdef0123456789abcde",
            "0123456789ABCDEF0123456789abcdef",
            "../3456789abcdef0123456789abcdef",
            "0123456789abcdef0123456789abcdeg",
        ] {
            assert!(!valid_id(bad), "{bad}");
        }
    }

    #[test]
    fn a_linked_folder_is_refused() {
        let work = tempfile::tempdir().unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(elsewhere.path(), work.path().join(".eyeforge")).unwrap();
        let store = Autosaves::new(Root::new(work.path()).unwrap());
        assert!(store
            .make_folder("0123456789abcdef0123456789abcdef")
            .is_err());
        assert_eq!(std::fs::read_dir(elsewhere.path()).unwrap().count(), 0);
    }
}
