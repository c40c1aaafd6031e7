//! Running the external `gmsh` program on a .geo script and reading its mesh back.
//!
//! gmsh is used only as an external program (it is GPL): found through the environment
//! variable `EYEFORGE_GMSH`, else as `gmsh` on `PATH`. The pip package (`pip install gmsh`)
//! installs `bin/gmsh` as a Python script (`#!/usr/bin/env python`); such a script is run
//! with the `python` next to it, so a virtual environment's gmsh works without activating it.
//!
//! The command line is that of the Gmsh reference manual, §3.3 "Command-line options":
//! `gmsh -3 FILE.geo -o OUT.msh -format msh41 [-nt N]` (3D mesh, output file, MSH 4.1).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use eyeforge_model::Model;

use crate::geo::{write_geo, GeoOptions};
use crate::msh::{read_msh41_file, MshMesh};
use crate::CadError;

/// How to start gmsh.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GmshCommand {
    /// The program to run (gmsh itself, or the Python that runs the gmsh script).
    pub program: PathBuf,
    /// Arguments before gmsh's own (the script, for a Python gmsh).
    pub prefix: Vec<PathBuf>,
    /// The gmsh executable or script that was found.
    pub gmsh: PathBuf,
}

impl GmshCommand {
    /// The command for the gmsh executable or pip script at `path`.
    ///
    /// # Errors
    /// [`CadError::GmshNotFound`] when `path` is not a file.
    pub fn at(path: &Path) -> Result<Self, CadError> {
        if !path.is_file() {
            return Err(CadError::GmshNotFound {
                searched: format!("{} is not a file", path.display()),
            });
        }
        let mut head = [0u8; 128];
        let n = std::fs::File::open(path)
            .and_then(|mut f| f.read(&mut head))
            .unwrap_or(0);
        let head = String::from_utf8_lossy(&head[..n]);
        let first = head.lines().next().unwrap_or("");
        if first.starts_with("#!") && first.contains("python") {
            let py = path.with_file_name("python");
            let program = if py.is_file() {
                py
            } else {
                PathBuf::from("python3")
            };
            return Ok(Self {
                program,
                prefix: vec![path.to_path_buf()],
                gmsh: path.to_path_buf(),
            });
        }
        Ok(Self {
            program: path.to_path_buf(),
            prefix: Vec::new(),
            gmsh: path.to_path_buf(),
        })
    }

    /// gmsh from `EYEFORGE_GMSH`, else `gmsh` on `PATH`.
    ///
    /// # Errors
    /// [`CadError::GmshNotFound`] (the message says how to install it).
    pub fn find() -> Result<Self, CadError> {
        if let Some(p) = std::env::var_os("EYEFORGE_GMSH") {
            return Self::at(Path::new(&p)).map_err(|_| CadError::GmshNotFound {
                searched: format!("EYEFORGE_GMSH={} is not a file", PathBuf::from(p).display()),
            });
        }
        let path = std::env::var_os("PATH").unwrap_or_default();
        for dir in std::env::split_paths(&path) {
            let cand = dir.join("gmsh");
            if cand.is_file() {
                return Self::at(&cand);
            }
        }
        Err(CadError::GmshNotFound {
            searched: "EYEFORGE_GMSH is not set and there is no gmsh on PATH".into(),
        })
    }

    fn command(&self) -> Command {
        let mut c = Command::new(&self.program);
        c.args(&self.prefix);
        c
    }

    /// gmsh's version (`gmsh --version`).
    ///
    /// # Errors
    /// gmsh does not start.
    pub fn version(&self) -> Result<String, CadError> {
        let out = self.command().arg("--version").output()?;
        let s = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        Ok(s.trim().to_string())
    }
}

/// Options of a gmsh run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Kill gmsh after this long.
    pub timeout: Duration,
    /// `-nt N` (threads), `None` = gmsh's default.
    pub threads: Option<usize>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(600),
            threads: None,
        }
    }
}

/// What a gmsh run did.
#[derive(Clone, Debug, PartialEq)]
pub struct GmshRun {
    /// The gmsh that ran.
    pub gmsh: PathBuf,
    /// Its stdout and stderr.
    pub log: String,
    /// Wall time of the process, s.
    pub wall_s: f64,
}

impl GmshRun {
    /// gmsh's own `(wall, CPU)` seconds from its last log line
    /// (`Stopped on … (From start: Wall 19.6s, CPU 7.6s)`), when present.
    pub fn reported_times(&self) -> Option<(f64, f64)> {
        let l = self
            .log
            .lines()
            .rev()
            .find(|l| l.contains("From start: Wall"))?;
        let num = |key: &str| -> Option<f64> {
            let i = l.find(key)? + key.len();
            let rest = &l[i..];
            let end = rest.find('s')?;
            rest[..end].trim().parse().ok()
        };
        Some((num("Wall ")?, num("CPU ")?))
    }
}

fn last_lines(log: &str) -> String {
    let errors: Vec<&str> = log.lines().filter(|l| l.starts_with("Error")).collect();
    let pick: Vec<&str> = if errors.is_empty() {
        log.lines()
            .rev()
            .take(5)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect()
    } else {
        errors.into_iter().take(5).collect()
    };
    pick.join(" | ")
}

/// Runs `gmsh -3 geo -o msh -format msh41` with a timeout; the mesh is written to a temporary
/// sibling of `msh` and renamed at the end, so `msh` is never partial.
///
/// # Errors
/// gmsh does not start, exits with an error, prints an `Error` line, times out, or writes no
/// mesh ([`CadError::GmshFailed`] with the last lines of its log).
pub fn run_gmsh(
    cmd: &GmshCommand,
    geo: &Path,
    msh: &Path,
    opt: &RunOptions,
) -> Result<GmshRun, CadError> {
    let tmp = msh.with_extension(format!("tmp{}.msh", std::process::id()));
    let mut c = cmd.command();
    c.arg("-3")
        .arg(geo)
        .arg("-o")
        .arg(&tmp)
        .arg("-format")
        .arg("msh41");
    if let Some(n) = opt.threads {
        c.arg("-nt").arg(n.to_string());
    }
    c.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let start = Instant::now();
    let mut child = c.spawn().map_err(|e| CadError::GmshFailed {
        exe: cmd.gmsh.clone(),
        input: geo.to_path_buf(),
        status: format!("could not start {}", cmd.program.display()),
        last_lines: e.to_string(),
    })?;
    let mut so = child.stdout.take();
    let mut se = child.stderr.take();
    let t1 = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(o) = so.as_mut() {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let t2 = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(o) = se.as_mut() {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let status = loop {
        if let Some(st) = child.try_wait()? {
            break Ok(st);
        }
        if start.elapsed() > opt.timeout {
            let _ = child.kill();
            let _ = child.wait();
            break Err(format!("timeout after {} s", opt.timeout.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let wall_s = start.elapsed().as_secs_f64();
    let log = t1.join().unwrap_or_default() + &t2.join().unwrap_or_default();
    let fail = |status: String, log: &str| {
        let _ = std::fs::remove_file(&tmp);
        CadError::GmshFailed {
            exe: cmd.gmsh.clone(),
            input: geo.to_path_buf(),
            status,
            last_lines: last_lines(log),
        }
    };
    let status = status.map_err(|s| fail(s, &log))?;
    if !status.success() {
        return Err(fail(status.to_string(), &log));
    }
    if log.lines().any(|l| l.starts_with("Error")) {
        return Err(fail("errors in its log".into(), &log));
    }
    if !tmp.is_file() {
        return Err(fail("no mesh written".into(), &log));
    }
    std::fs::rename(&tmp, msh)?;
    Ok(GmshRun {
        gmsh: cmd.gmsh.clone(),
        log,
        wall_s,
    })
}

/// Writes the .geo of `model` into `dir` (`eye.geo`), meshes it with gmsh (`eye.msh`) and reads
/// the mesh back.
///
/// # Errors
/// As [`write_geo`], [`run_gmsh`] and [`read_msh41_file`].
pub fn mesh_with_gmsh(
    model: &Model,
    geo_opt: &GeoOptions,
    cmd: &GmshCommand,
    run_opt: &RunOptions,
    dir: &Path,
) -> Result<(MshMesh, GmshRun), CadError> {
    let geo = dir.join("eye.geo");
    let msh = dir.join("eye.msh");
    let mut buf = Vec::new();
    write_geo(model, geo_opt, &mut buf)?;
    std::fs::write(&geo, buf)?;
    let run = run_gmsh(cmd, &geo, &msh, run_opt)?;
    let mesh = read_msh41_file(&msh)?;
    Ok((mesh, run))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_gmsh_says_how_to_install() {
        let e = GmshCommand::at(Path::new("/nonexistent/gmsh")).unwrap_err();
        assert!(matches!(e, CadError::GmshNotFound { .. }));
        let msg = e.to_string();
        assert!(
            msg.contains("pip install gmsh") && msg.contains("apt install gmsh"),
            "{msg}"
        );
        assert!(!e.is_bad_input());
    }

    #[test]
    fn python_scripts_run_with_their_python() {
        let dir = std::env::temp_dir().join(format!("eyeforge-cad-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let script = dir.join("gmsh");
        std::fs::write(&script, "#!/usr/bin/env python\nimport gmsh\n").unwrap();
        std::fs::write(dir.join("python"), "").unwrap();
        let c = GmshCommand::at(&script).unwrap();
        assert_eq!(c.program, dir.join("python"));
        assert_eq!(c.prefix, vec![script.clone()]);
        std::fs::write(&script, "\x7fELF binary").unwrap();
        let c = GmshCommand::at(&script).unwrap();
        assert_eq!(c.program, script);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn failing_gmsh_is_reported_with_its_log() {
        let dir = std::env::temp_dir().join(format!("eyeforge-cad-fail-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fake = dir.join("fakegmsh");
        std::fs::write(
            &fake,
            "#!/bin/sh\necho 'Error   : something broke'\nexit 1\n",
        )
        .unwrap();
        let st = Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
        assert!(st.success());
        let c = GmshCommand::at(&fake).unwrap();
        let msh = dir.join("out.msh");
        let e = run_gmsh(&c, &dir.join("x.geo"), &msh, &RunOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("something broke") && msg.contains("exit status"),
            "{msg}"
        );
        assert!(!msh.exists());
        let slow = dir.join("slowgmsh");
        std::fs::write(&slow, "#!/bin/sh\nexec sleep 5\n").unwrap();
        Command::new("chmod").arg("+x").arg(&slow).status().unwrap();
        let c = GmshCommand::at(&slow).unwrap();
        let opt = RunOptions {
            timeout: Duration::from_millis(200),
            threads: None,
        };
        let e = run_gmsh(&c, &dir.join("x.geo"), &msh, &opt).unwrap_err();
        assert!(e.to_string().contains("timeout"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
