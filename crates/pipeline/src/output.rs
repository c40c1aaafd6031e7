//! Writing results: an output directory that appears whole or not at all, and the files in it.
//!
//! Every command writes into a hidden sibling directory (`.DIR.tmp-PID-N`) and renames it onto
//! `DIR` only when everything succeeded, so a failed run leaves no partial output behind. An
//! existing `DIR` is replaced only at that final step. A run that is killed (or aborts) leaves
//! its hidden directory; the next run into `DIR` removes it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use eyeforge_core::Grid2;

use crate::error::{Error, Result};
use crate::segment::Segmentation;

/// An output directory under construction.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Removes the staging directories (`.NAME.tmp-PID-N`, and their `.old` twins) that runs into
/// `parent/NAME` left behind when they were killed or aborted: those whose process no longer
/// exists. Only where that can be told (Linux's `/proc`); elsewhere they stay. Failures are
/// ignored: a leftover directory is untidy, not wrong.
fn remove_stale_staging(parent: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{name}.tmp-");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(rest) = file_name.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if !alive && entry.file_type().is_ok_and(|t| t.is_dir()) {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

impl OutputDir {
    /// Starts building the directory `target` (created or replaced on [`OutputDir::commit`]).
    pub fn create(target: &Path) -> Result<Self> {
        if target.as_os_str().is_empty() {
            return Err(Error::Usage("the output directory name is empty".into()));
        }
        if target.exists() && !target.is_dir() {
            return Err(Error::Usage(format!(
                "{}: exists and is not a directory",
                target.display()
            )));
        }
        let parent = match target.parent() {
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
                "{}: {} is a file, not a directory",
                target.display(),
                file.display()
            )));
        }
        if !parent.is_dir() {
            std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        }
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        remove_stale_staging(&parent, &name);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = parent.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
        std::fs::create_dir(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
            committed: false,
        })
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
        let p = self.tmp.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        Ok(p)
    }

    /// Writes `bytes` to `name`.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.file(name)?;
        std::fs::write(&p, bytes).map_err(|e| Error::io(self.target.join(name), e))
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

    /// Moves the finished directory into place, replacing an existing one.
    pub fn commit(mut self) -> Result<PathBuf> {
        let old = self.tmp.with_extension("old");
        let had_old = self.target.is_dir();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        if let Err(e) = std::fs::rename(&self.tmp, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(Error::io(&self.target, e));
        }
        self.committed = true;
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(self.target.clone())
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Colour of the `index`-th structure in overlays; the model's known structures keep fixed colours.
pub fn structure_colour(name: &str, index: usize) -> [u8; 3] {
    match name {
        "globe_outer" => [255, 140, 0],
        "globe_inner" => [0, 200, 255],
        "lens" => [50, 230, 50],
        "iris" => [255, 0, 200],
        "ciliary_body" => [255, 235, 0],
        _ => {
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

/// Draws every structure's contours over the image (Figure 5 of Dai et al. 2010), returns RGB8.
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
            let mut pb = tiny_skia::PathBuilder::new();
            for (k, p) in c.points.iter().enumerate() {
                // Pixel centre (i, j) is at (i + 0.5, j + 0.5) in tiny-skia's continuous frame.
                let (x, y) = (p.x as f32 + 0.5, p.y as f32 + 0.5);
                if k == 0 {
                    pb.move_to(x, y);
                } else {
                    pb.line_to(x, y);
                }
            }
            pb.close();
            if let Some(path) = pb.finish() {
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
            let o = OutputDir::create(&target).unwrap();
            o.write("a.txt", b"x").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn commit_replaces_an_existing_directory() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("stale.txt"), b"old").unwrap();
        let o = OutputDir::create(&target).unwrap();
        o.write("sub/a.txt", b"new").unwrap();
        o.commit().unwrap();
        assert_eq!(std::fs::read(target.join("sub/a.txt")).unwrap(), b"new");
        assert!(!target.join("stale.txt").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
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

    /// A staging directory left by a run that died (a pid that no longer exists) is removed by
    /// the next run into the same directory; one of a live process, or of another name, stays.
    #[cfg(target_os = "linux")]
    #[test]
    fn stale_staging_directories_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        // A pid above the kernel's pid_max (4 194 304 at most) belongs to no process.
        let dead = dir.path().join(".out.tmp-4999999-0");
        let live = dir
            .path()
            .join(format!(".out.tmp-{}-99", std::process::id()));
        let other = dir.path().join(".other.tmp-4999999-0");
        for d in [&dead, &live, &other] {
            std::fs::create_dir(d).unwrap();
            std::fs::write(d.join("f"), "x").unwrap();
        }
        let out = OutputDir::create(&dir.path().join("out")).unwrap();
        out.commit().unwrap();
        assert!(!dead.exists());
        assert!(live.exists());
        assert!(other.exists());
    }
}
