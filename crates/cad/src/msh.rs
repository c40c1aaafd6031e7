//! Reader of Gmsh MSH 4.1 ASCII files (the format `gmsh -format msh41` writes).
//!
//! Format: Gmsh reference manual, §10.1 "MSH file format" (version 4.1): the sections
//! `$MeshFormat`, `$PhysicalNames`, `$Entities`, `$Nodes` and `$Elements` are read; any other
//! section (`$Periodic`, `$NodeData`, ...) is skipped to its `$End…` line. Nodes are given in
//! entity blocks (`entityDim entityTag parametric numNodesInBlock`, then the node tags one
//! per line, then their coordinates one per line), elements likewise
//! (`entityDim entityTag elementType numElementsInBlock`, then `elementTag nodeTag…` per
//! line). Physical groups are attached to entities in `$Entities`.
//!
//! Kept: every node; tetrahedra (type 4, 4 nodes; type 11, 10 nodes) with the physical volume
//! of their entity; triangles (type 2, 3 nodes; type 9, 6 nodes — corners kept) grouped by the
//! name of each physical surface of their entity. Other element types are skipped.
//!
//! Every malformed input is an error naming its 1-based line ([`CadError::Msh`]); the
//! reader never panics (property-tested) and never allocates from an unchecked count.

use std::collections::{BTreeMap, HashMap};

use crate::CadError;

/// A tetrahedral mesh read from a MSH 4.1 file.
///
/// Node indices in `tets`, `tets10` and `surfaces` are 0-based indices into `nodes`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MshMesh {
    /// Node coordinates.
    pub nodes: Vec<[f64; 3]>,
    /// The file's tag of each node.
    pub node_tags: Vec<usize>,
    /// Names of the physical volumes (dimension 3), in increasing tag order; unnamed groups
    /// are called by their tag.
    pub volume_names: Vec<String>,
    /// Corner nodes of every tetrahedron (for 10-node elements, their first 4 nodes).
    pub tets: Vec<[usize; 4]>,
    /// All 10 nodes of every tetrahedron when the mesh is quadratic (gmsh's node ordering:
    /// corners 0–3, then mid-edge nodes of edges 01, 12, 20, 30, 23, 31), else empty.
    pub tets10: Vec<[usize; 10]>,
    /// Physical volume of every tetrahedron (index into `volume_names`), `None` when its entity
    /// has none.
    pub tet_volume: Vec<Option<usize>>,
    /// Corner nodes of the triangles of every physical surface, by name.
    pub surfaces: BTreeMap<String, Vec<[usize; 3]>>,
}

impl MshMesh {
    /// Number of tetrahedra per physical volume (same order as `volume_names`).
    pub fn tets_per_volume(&self) -> Vec<usize> {
        let mut n = vec![0; self.volume_names.len()];
        for v in self.tet_volume.iter().flatten() {
            n[*v] += 1;
        }
        n
    }
}

/// Longest message kept: a quoted line of a damaged file can be megabytes long.
const MAX_MESSAGE_CHARS: usize = 200;

/// An error at `line`; the file's text it quotes is shortened and its control characters
/// (a lone carriage return, escapes) shown escaped, so that the message stays one line.
fn err(line: usize, message: impl Into<String>) -> CadError {
    let one = eyeforge_core::text::one_line(&message.into());
    let message = match one.char_indices().nth(MAX_MESSAGE_CHARS) {
        Some((cut, _)) => format!("{}…", &one[..cut]),
        None => one,
    };
    CadError::Msh { line, message }
}

struct Lines<'a> {
    lines: Vec<(usize, &'a str)>,
    pos: usize,
}

impl<'a> Lines<'a> {
    /// Next non-empty line (trimmed) and its 1-based number.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        while self.pos < self.lines.len() {
            let (n, l) = self.lines[self.pos];
            self.pos += 1;
            let t = l.trim();
            if !t.is_empty() {
                return Some((n, t));
            }
        }
        None
    }

    fn need(&mut self, what: &str) -> Result<(usize, &'a str), CadError> {
        let last = self.lines.last().map_or(0, |l| l.0);
        self.next()
            .ok_or_else(|| err(last, format!("file ends inside {what}")))
    }

    fn remaining(&self) -> usize {
        self.lines.len().saturating_sub(self.pos)
    }
}

fn nums<T: std::str::FromStr>(n: usize, line: &str, what: &str) -> Result<Vec<T>, CadError> {
    line.split_whitespace()
        .map(|t| {
            t.parse::<T>()
                .map_err(|_| err(n, format!("{what}: '{t}' is not a valid number")))
        })
        .collect()
}

fn expect_end(lines: &mut Lines, section: &str) -> Result<(), CadError> {
    let (n, l) = lines.need(section)?;
    if l != format!("$End{section}") {
        return Err(err(n, format!("expected $End{section}, found '{l}'")));
    }
    Ok(())
}

/// Checks a count against the lines left (each item takes at least `per` lines), so that a
/// corrupt count cannot trigger a huge allocation.
fn check_count(
    n: usize,
    count: usize,
    per: usize,
    left: usize,
    what: &str,
) -> Result<(), CadError> {
    if count.saturating_mul(per) > left {
        return Err(err(
            n,
            format!("{what} count {count} exceeds the rest of the file"),
        ));
    }
    Ok(())
}

/// Reads a MSH 4.1 ASCII mesh (module documentation).
///
/// # Errors
/// [`CadError::Msh`] with the line of the first problem: not MSH 4.1 ASCII, a section that
/// ends early, a bad number, a count that disagrees with the data, an element that refers to
/// an unknown node, tetrahedra of both orders.
pub fn read_msh41(text: &str) -> Result<MshMesh, CadError> {
    let mut lines = Lines {
        lines: text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect(),
        pos: 0,
    };
    let mut mesh = MshMesh::default();
    let mut seen_format = false;
    let mut phys_names: BTreeMap<(i32, i32), String> = BTreeMap::new();
    // (dim, entity tag) -> physical tags
    let mut entity_phys: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    let mut node_index: HashMap<usize, usize> = HashMap::new();
    let mut raw_tets: Vec<(Vec<usize>, (i32, i32), usize)> = Vec::new();
    let mut raw_tris: Vec<([usize; 3], (i32, i32))> = Vec::new();
    while let Some((n, l)) = lines.next() {
        if !seen_format && l != "$MeshFormat" {
            return Err(err(n, "not a MSH file: it must start with $MeshFormat"));
        }
        let Some(section) = l.strip_prefix('$') else {
            return Err(err(
                n,
                format!("expected a section header ($Name), found '{l}'"),
            ));
        };
        match section {
            "MeshFormat" => {
                let (m, f) = lines.need("$MeshFormat")?;
                let parts: Vec<&str> = f.split_whitespace().collect();
                if parts.len() < 3 {
                    return Err(err(m, "expected 'version file-type data-size'"));
                }
                if parts[0] != "4.1" {
                    return Err(err(
                        m,
                        format!(
                            "MSH version {} (only 4.1 is read; write with -format msh41)",
                            parts[0]
                        ),
                    ));
                }
                if parts[1] != "0" {
                    return Err(err(
                        m,
                        "binary MSH (only ASCII is read; set Mesh.Binary = 0)",
                    ));
                }
                expect_end(&mut lines, "MeshFormat")?;
                seen_format = true;
            }
            "PhysicalNames" => {
                let (m, c) = lines.need("$PhysicalNames")?;
                let count: usize = c
                    .parse()
                    .map_err(|_| err(m, format!("physical name count '{c}' is not a number")))?;
                check_count(m, count, 1, lines.remaining(), "physical name")?;
                for _ in 0..count {
                    let (k, l) = lines.need("$PhysicalNames")?;
                    let q = l
                        .find('"')
                        .ok_or_else(|| err(k, "expected 'dim tag \"name\"'"))?;
                    let head: Vec<i32> = nums(k, &l[..q], "physical name")?;
                    if head.len() != 2 {
                        return Err(err(k, "expected 'dim tag \"name\"'"));
                    }
                    let name = l[q + 1..].trim_end().trim_end_matches('"').to_string();
                    phys_names.insert((head[0], head[1]), name);
                }
                expect_end(&mut lines, "PhysicalNames")?;
            }
            "Entities" => {
                let (m, c) = lines.need("$Entities")?;
                let counts: Vec<usize> = nums(m, c, "entity counts")?;
                if counts.len() != 4 {
                    return Err(err(
                        m,
                        "expected 4 entity counts (points curves surfaces volumes)",
                    ));
                }
                for (dim, &count) in counts.iter().enumerate() {
                    check_count(m, count, 1, lines.remaining(), "entity")?;
                    for _ in 0..count {
                        let (k, l) = lines.need("$Entities")?;
                        let v: Vec<f64> = nums(k, l, "entity")?;
                        // point: tag x y z nphys...; others: tag 6 box values nphys ...
                        let first = if dim == 0 { 4 } else { 7 };
                        if v.len() <= first {
                            return Err(err(k, "entity line too short"));
                        }
                        let np = v[first];
                        if !(np >= 0.0 && np.fract() == 0.0 && (np as usize) < v.len() - first) {
                            return Err(err(k, "bad number of physical tags"));
                        }
                        let tags: Vec<i32> = v[first + 1..first + 1 + np as usize]
                            .iter()
                            .map(|&x| x as i32)
                            .collect();
                        entity_phys.insert((dim as i32, v[0] as i32), tags);
                    }
                }
                expect_end(&mut lines, "Entities")?;
            }
            "Nodes" => {
                let (m, c) = lines.need("$Nodes")?;
                let h: Vec<usize> = nums(m, c, "node header")?;
                if h.len() != 4 {
                    return Err(err(
                        m,
                        "expected 'numEntityBlocks numNodes minNodeTag maxNodeTag'",
                    ));
                }
                check_count(m, h[0], 1, lines.remaining(), "node block")?;
                check_count(m, h[1], 2, lines.remaining(), "node")?;
                let mut total = 0usize;
                for _ in 0..h[0] {
                    let (k, l) = lines.need("$Nodes")?;
                    let b: Vec<i64> = nums(k, l, "node block header")?;
                    if b.len() != 4 || b[3] < 0 {
                        return Err(err(
                            k,
                            "expected 'entityDim entityTag parametric numNodesInBlock'",
                        ));
                    }
                    let count = b[3] as usize;
                    check_count(k, count, 2, lines.remaining(), "node")?;
                    let parametric = b[2] != 0;
                    let mut tags = Vec::with_capacity(count);
                    for _ in 0..count {
                        let (k, l) = lines.need("$Nodes")?;
                        let t: usize = l
                            .parse()
                            .map_err(|_| err(k, format!("node tag '{l}' is not a number")))?;
                        tags.push((k, t));
                    }
                    for (k0, t) in tags {
                        let (k, l) = lines.need("$Nodes")?;
                        let x: Vec<f64> = nums(k, l, "node coordinates")?;
                        if x.len() < 3 || (!parametric && x.len() != 3) {
                            return Err(err(k, "expected x y z"));
                        }
                        if x[..3].iter().any(|v| !v.is_finite()) {
                            return Err(err(k, "non-finite coordinate"));
                        }
                        if node_index.insert(t, mesh.nodes.len()).is_some() {
                            return Err(err(k0, format!("node tag {t} appears twice")));
                        }
                        mesh.nodes.push([x[0], x[1], x[2]]);
                        mesh.node_tags.push(t);
                    }
                    total += count;
                }
                if total != h[1] {
                    return Err(err(
                        m,
                        format!("header says {} nodes, blocks hold {total}", h[1]),
                    ));
                }
                expect_end(&mut lines, "Nodes")?;
            }
            "Elements" => {
                let (m, c) = lines.need("$Elements")?;
                let h: Vec<usize> = nums(m, c, "element header")?;
                if h.len() != 4 {
                    return Err(err(
                        m,
                        "expected 'numEntityBlocks numElements minTag maxTag'",
                    ));
                }
                check_count(m, h[0], 1, lines.remaining(), "element block")?;
                check_count(m, h[1], 1, lines.remaining(), "element")?;
                let mut total = 0usize;
                for _ in 0..h[0] {
                    let (k, l) = lines.need("$Elements")?;
                    let b: Vec<i64> = nums(k, l, "element block header")?;
                    if b.len() != 4 || b[3] < 0 {
                        return Err(err(
                            k,
                            "expected 'entityDim entityTag elementType numElementsInBlock'",
                        ));
                    }
                    let (ent, etype, count) = ((b[0] as i32, b[1] as i32), b[2], b[3] as usize);
                    check_count(k, count, 1, lines.remaining(), "element")?;
                    let want = match etype {
                        4 => Some(4),
                        11 => Some(10),
                        2 => Some(3),
                        9 => Some(6),
                        _ => None,
                    };
                    for _ in 0..count {
                        let (k, l) = lines.need("$Elements")?;
                        let Some(nn) = want else { continue };
                        let v: Vec<usize> = nums(k, l, "element")?;
                        if v.len() != nn + 1 {
                            return Err(err(
                                k,
                                format!(
                                    "element type {etype} needs {nn} nodes, line has {}",
                                    v.len().saturating_sub(1)
                                ),
                            ));
                        }
                        let mut idx = Vec::with_capacity(nn);
                        for t in &v[1..] {
                            idx.push(*node_index.get(t).ok_or_else(|| {
                                err(k, format!("element {} refers to unknown node {t}", v[0]))
                            })?);
                        }
                        if nn >= 4 && nn != 6 {
                            raw_tets.push((idx, ent, k));
                        } else {
                            raw_tris.push(([idx[0], idx[1], idx[2]], ent));
                        }
                    }
                    total += count;
                }
                if total != h[1] {
                    return Err(err(
                        m,
                        format!("header says {} elements, blocks hold {total}", h[1]),
                    ));
                }
                expect_end(&mut lines, "Elements")?;
            }
            other => {
                // Skip an unknown section.
                let end = format!("$End{other}");
                loop {
                    let (_, l) = lines.need(&format!("${other}"))?;
                    if l == end {
                        break;
                    }
                }
            }
        }
    }
    if !seen_format {
        return Err(err(1, "empty file: not a MSH file"));
    }
    // Physical volumes and surfaces.
    let vol_tags: Vec<i32> = {
        let mut v: Vec<i32> = entity_phys
            .iter()
            .filter(|(k, _)| k.0 == 3)
            .flat_map(|(_, t)| t.iter().copied())
            .chain(phys_names.keys().filter(|k| k.0 == 3).map(|k| k.1))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let name_of = |dim: i32, tag: i32| {
        phys_names
            .get(&(dim, tag))
            .cloned()
            .unwrap_or_else(|| tag.to_string())
    };
    mesh.volume_names = vol_tags.iter().map(|&t| name_of(3, t)).collect();
    let quadratic = raw_tets.first().is_some_and(|t| t.0.len() == 10);
    for (idx, ent, k) in raw_tets {
        if (idx.len() == 10) != quadratic {
            return Err(err(k, "linear and quadratic tetrahedra mixed"));
        }
        mesh.tets.push([idx[0], idx[1], idx[2], idx[3]]);
        if quadratic {
            let mut a = [0; 10];
            a.copy_from_slice(&idx);
            mesh.tets10.push(a);
        }
        let group = entity_phys
            .get(&ent)
            .and_then(|t| t.first())
            .and_then(|t| vol_tags.iter().position(|v| v == t));
        mesh.tet_volume.push(group);
    }
    for (tri, ent) in raw_tris {
        if let Some(tags) = entity_phys.get(&ent) {
            for &t in tags {
                mesh.surfaces.entry(name_of(2, t)).or_default().push(tri);
            }
        }
    }
    Ok(mesh)
}

/// Reads the MSH 4.1 ASCII file at `path` ([`read_msh41`]); errors name the file and line.
///
/// # Errors
/// The file cannot be read (I/O), or [`CadError::MshFile`].
pub fn read_msh41_file(path: &std::path::Path) -> Result<MshMesh, CadError> {
    let text = std::fs::read_to_string(path)?;
    read_msh41(&text).map_err(|e| match e {
        CadError::Msh { line, message } => CadError::MshFile {
            file: path.to_path_buf(),
            line,
            message,
        },
        other => other,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const SMALL: &str = "$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
2
2 10 \"lens_outside\"
3 1 \"lens\"
$EndPhysicalNames
$Entities
0 0 1 1
5 0 0 0 1 1 1 1 10 0
7 0 0 0 1 1 1 1 1 1 5
$EndEntities
$Nodes
2 5 1 5
3 7 0 1
5
0 0 1
2 5 0 4
1
2
3
4
0 0 0
1 0 0
0 1 0
0 0 1
$EndNodes
$Comments
anything here
$EndComments
$Elements
2 3 1 3
2 5 2 1
1 1 2 3
3 7 4 2
2 1 2 3 4
3 1 2 4 5
$EndElements
";

    #[test]
    fn file_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("eyeforge-msh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.msh");
        std::fs::write(&p, SMALL.replace("3 1 2 4 5", "3 1 2 4 9")).unwrap();
        let e = read_msh41_file(&p).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}:38: ", p.display())), "{e}");
        assert!(e.contains("unknown node 9"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_a_small_file() {
        let m = read_msh41(SMALL).unwrap();
        assert_eq!(m.nodes.len(), 5);
        assert_eq!(m.node_tags, vec![5, 1, 2, 3, 4]);
        assert_eq!(m.volume_names, vec!["lens"]);
        assert_eq!(m.tets, vec![[1, 2, 3, 4], [1, 2, 4, 0]]);
        assert!(m.tets10.is_empty());
        assert_eq!(m.tet_volume, vec![Some(0), Some(0)]);
        assert_eq!(m.surfaces["lens_outside"], vec![[1, 2, 3]]);
        assert_eq!(m.tets_per_volume(), vec![2]);
    }

    #[test]
    fn a_quoted_line_stays_one_short_line() {
        let text = format!(
            "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 1 1 1\n2 1 0 1\nx\ry{}\n",
            "z".repeat(5000)
        );
        let e = read_msh41(&text).unwrap_err().to_string();
        assert!(
            !e.contains('\r') && !e.contains('\n') && e.len() < 400,
            "{e}"
        );
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            (SMALL.replace("4.1 0 8", "2.2 0 8"), 2, "version"),
            (SMALL.replace("4.1 0 8", "4.1 1 8"), 2, "binary"),
            (
                SMALL.replace("1 0 0\n", "1 x 0\n"),
                25,
                "not a valid number",
            ),
            (
                SMALL.replace("3 1 2 4 5", "3 1 2 4 9"),
                38,
                "unknown node 9",
            ),
            (SMALL.replace("3 1 2 4 5", "3 1 2 4"), 38, "needs 4 nodes"),
            (
                SMALL.replace("2 5 1 5", "2 6 1 5"),
                15,
                "header says 6 nodes",
            ),
            (
                SMALL.replace("$EndNodes", "$EndNode"),
                28,
                "expected $EndNodes",
            ),
            ("hello".to_string(), 1, "must start with $MeshFormat"),
            (SMALL[..200].to_string(), 15, "exceeds the rest of the file"),
            (
                SMALL[..SMALL.find("$Elements").unwrap() + 9].to_string(),
                32,
                "file ends inside $Elements",
            ),
        ];
        for (text, line, what) in cases {
            match read_msh41(&text) {
                Err(CadError::Msh { line: l, message }) => {
                    assert_eq!(l, line, "{what}: {message}");
                    assert!(message.contains(what), "{what}: {message}");
                }
                other => panic!("{what}: {other:?}"),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        #[test]
        fn never_panics_on_arbitrary_text(s in "\\PC{0,400}") {
            let _ = read_msh41(&s);
        }

        #[test]
        fn never_panics_on_mutated_files(pos in 0usize..SMALL.len(), len in 0usize..12, ins in "[-0-9 .$a-z\"\n]{0,8}") {
            let mut t = SMALL.to_string();
            // SMALL and the insertions are ASCII: every index is a char boundary.
            t.replace_range(pos..(pos + len).min(t.len()), &ins);
            if let Err(e) = read_msh41(&t) {
                let ok = matches!(e, CadError::Msh { line, .. } if line >= 1);
                prop_assert!(ok, "{}", e);
            }
        }

        #[test]
        fn huge_counts_are_errors_not_allocations(c in 1_000_000usize..usize::MAX) {
            let t = SMALL.replace("2 5 1 5", &format!("2 {c} 1 5"));
            prop_assert!(read_msh41(&t).is_err());
            let t = SMALL.replace("2 3 1 3", &format!("{c} 3 1 3"));
            prop_assert!(read_msh41(&t).is_err());
        }
    }
}
