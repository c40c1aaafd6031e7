//! The inflation problem as a CalculiX (Abaqus-syntax) input deck that runs as written, and
//! the reader of the displacements CalculiX prints (the `.dat` file of `*NODE PRINT`).
//!
//! The deck is the built-in solver's problem, card for card: CAX6 elements of the wall only
//! (the contents are the pressure, [`crate::iop`]), linear `*ELASTIC` per tissue, `u_r = 0`
//! on the axis and `u_z = 0` at the posterior pole, one `*STATIC` step per pressure with the
//! pressure on the wetted faces, and `NLGEOM=NO` stated (CalculiX switches on nonlinear
//! geometry for a whole model as soon as one material is hyperelastic).

use std::io::{self, Write};

use eyeforge_mesh::write::{abaqus_side, abaqus_type, inp_num, write_inp_element, UNITS};

use crate::iop::{Law, Wall, MMHG_MPA};
use crate::neo_hookean::neo_hookean_constants;

/// Node set names the deck defines.
pub const ALL: &str = "NWALL";

/// Node set printed to the `.dat` file: every wall node in 2D; in 3D the read-out nodes
/// (apex, pole, equator ring), so that the file stays small.
pub const READOUT: &str = "READOUT";

/// Writes the inflation deck of `wall` (2D CAX or 3D C3D) with one step per pressure (mmHg).
///
/// # Errors
/// I/O errors of `w`.
pub fn write_inflation_deck(
    wall: &Wall,
    pressures_mmhg: &[f64],
    w: &mut impl Write,
) -> io::Result<()> {
    write_inflation_deck_with(wall, pressures_mmhg, Law::Linear, w)
}

/// [`write_inflation_deck`] with the wall's law: linear `*ELASTIC` and `NLGEOM=NO`, or
/// `*HYPERELASTIC, NEO HOOKE` (`C10`, `D1` of [`neo_hookean_constants`]) and `NLGEOM`, the
/// steps one loading path.
///
/// # Errors
/// I/O errors of `w`.
pub fn write_inflation_deck_with(
    wall: &Wall,
    pressures_mmhg: &[f64],
    law: Law,
    w: &mut impl Write,
) -> io::Result<()> {
    let law_name = match law {
        Law::Linear => "linear elastic",
        Law::NeoHookean => "neo-Hookean (finite strain)",
    };
    let mut types: Vec<&str> = wall.elements.iter().map(|e| abaqus_type(e.kind)).collect();
    types.sort_unstable();
    types.dedup();
    let et = types.join(", ");
    writeln!(w, "*HEADING")?;
    writeln!(
        w,
        "eyeforge analyze iop: intraocular-pressure inflation, {law_name}, {et}; units {UNITS}"
    )?;
    writeln!(
        w,
        "** The wall's tissues only: the aqueous and vitreous (and the lens floating in them) are a"
    )?;
    writeln!(
        w,
        "** constant-pressure cavity, so the pressure acts on every face of the wall they wet."
    )?;
    if wall.dim == 2 {
        writeln!(
            w,
            "** Supports: u_r = 0 on the axis (symmetry), u_z = 0 at the posterior pole."
        )?;
    } else {
        writeln!(
            w,
            "** Supports: the posterior pole fixed, the corneal apex held on the axis, one equator node held against turning about it."
        )?;
    }
    let used = wall.nodes();
    writeln!(w, "*NODE, NSET={ALL}")?;
    for &n in &used {
        let p = wall.x[n as usize];
        if wall.dim == 2 {
            writeln!(w, "{}, {}, {}", n + 1, inp_num(p[0]), inp_num(p[1]))?;
        } else {
            writeln!(
                w,
                "{}, {}, {}, {}",
                n + 1,
                inp_num(p[0]),
                inp_num(p[1]),
                inp_num(p[2])
            )?;
        }
    }
    // Elements by tissue, then kind: an ELSET collects every *ELEMENT block that names it.
    let mut by_tissue: Vec<(usize, Vec<usize>)> = Vec::new();
    for (k, el) in wall.elements.iter().enumerate() {
        match by_tissue.iter_mut().find(|(t, _)| *t == el.tissue) {
            Some((_, v)) => v.push(k),
            None => by_tissue.push((el.tissue, vec![k])),
        }
    }
    for (t, els) in &by_tissue {
        let mut kinds: Vec<_> = els.iter().map(|&k| wall.elements[k].kind).collect();
        kinds.dedup();
        kinds.sort_by_key(|k| abaqus_type(*k));
        kinds.dedup();
        for kind in kinds {
            writeln!(
                w,
                "*ELEMENT, TYPE={}, ELSET={}",
                abaqus_type(kind),
                wall.tissues[*t]
            )?;
            for &k in els.iter().filter(|&&k| wall.elements[k].kind == kind) {
                write_inp_element(w, k + 1, kind, &wall.elements[k].nodes)?;
            }
        }
    }
    let nset = |w: &mut dyn Write, name: &str, nodes: &[u32]| -> io::Result<()> {
        writeln!(w, "*NSET, NSET={name}")?;
        for chunk in nodes.chunks(8) {
            let s: Vec<String> = chunk.iter().map(|n| (n + 1).to_string()).collect();
            writeln!(w, "{}", s.join(", "))?;
        }
        Ok(())
    };
    let supports = wall.supports();
    for s in &supports {
        nset(w, &s.name, &s.nodes)?;
    }
    if !wall.equator.is_empty() {
        nset(w, "EQUATOR", &wall.equator)?;
    }
    if wall.dim == 3 {
        let mut r: Vec<u32> = wall.equator.clone();
        r.push(wall.pole);
        r.extend(wall.apex);
        r.sort_unstable();
        r.dedup();
        nset(w, READOUT, &r)?;
    }
    for (t, els) in &by_tissue {
        let name = &wall.tissues[*t];
        let m = wall.elements[els[0]].material;
        writeln!(w, "*MATERIAL, NAME=M_{name}")?;
        match law {
            Law::Linear => {
                writeln!(w, "*ELASTIC")?;
                writeln!(w, "{}, {}", inp_num(m.e_mpa), inp_num(m.nu))?;
            }
            Law::NeoHookean => {
                let (c10, d1) = neo_hookean_constants(m);
                writeln!(
                    w,
                    "** C10 = mu/2, D1 = 2/K of E = {} MPa, nu = {}",
                    inp_num(m.e_mpa),
                    inp_num(m.nu)
                )?;
                writeln!(w, "*HYPERELASTIC, NEO HOOKE")?;
                writeln!(w, "{}, {}", inp_num(c10), inp_num(d1))?;
            }
        }
        writeln!(w, "*SOLID SECTION, ELSET={name}, MATERIAL=M_{name}")?;
    }
    writeln!(w, "*SURFACE, NAME=WETTED, TYPE=ELEMENT")?;
    for f in &wall.loaded {
        let side = abaqus_side(wall.elements[f.element].kind, f.side);
        writeln!(w, "{}, S{side}", f.element + 1)?;
    }
    writeln!(w, "*BOUNDARY")?;
    for s in &supports {
        writeln!(w, "{}, {}, {}", s.name, s.dofs.0, s.dofs.1)?;
    }
    let print = if wall.dim == 2 { ALL } else { READOUT };
    for &p in pressures_mmhg {
        writeln!(w, "** IOP {p} mmHg")?;
        match law {
            Law::Linear => {
                writeln!(w, "*STEP, NLGEOM=NO")?;
                writeln!(w, "*STATIC")?;
            }
            Law::NeoHookean => {
                writeln!(w, "*STEP, NLGEOM, INC=1000")?;
                writeln!(w, "*STATIC")?;
                writeln!(w, "0.25, 1.0, 1e-05, 1.0")?;
            }
        }
        writeln!(w, "*DSLOAD, OP=NEW")?;
        writeln!(w, "WETTED, P, {}", inp_num(p * MMHG_MPA))?;
        // Under NLGEOM only each step's final increment (CalculiX always stores the last),
        // so that the .dat holds one block per pressure either way.
        let freq = match law {
            Law::Linear => String::new(),
            Law::NeoHookean => ", FREQUENCY=10000".into(),
        };
        writeln!(w, "*NODE PRINT, NSET={print}{freq}")?;
        writeln!(w, "U")?;
        writeln!(w, "*NODE FILE{freq}")?;
        writeln!(w, "U")?;
        writeln!(w, "*EL FILE{freq}")?;
        writeln!(w, "S")?;
        writeln!(w, "*END STEP")?;
    }
    Ok(())
}

/// Writes the steady heat problem of [`crate::heat`] as a CalculiX deck in the mm, tonne, s
/// system (power in mW: conductivity W/(m·K) = mW/(mm·K) keeps its number, a film
/// coefficient W/(m²·K) and a flux W/m² are divided by 1000, the Stefan–Boltzmann constant is
/// 5.67e-11 mW/(mm²·K⁴)): CAX6 elements of every tissue, `*CONDUCTIVITY`, per surface a
/// `*FILM`, a `*RADIATE` and a `*DFLUX` for the evaporation, one `*HEAT TRANSFER, STEADY
/// STATE` step and `*NODE PRINT` of the temperatures.
///
/// # Errors
/// I/O errors of `w`; an `InvalidInput` error for a mesh that is not 2D quadratic or a
/// surface it does not have.
pub fn write_heat_deck(
    mesh: &eyeforge_mesh::Mesh,
    conductivity: impl Fn(&str) -> f64,
    conditions: &[(&str, crate::heat::SurfaceCondition)],
    w: &mut impl Write,
) -> io::Result<()> {
    let invalid = |m: String| io::Error::new(io::ErrorKind::InvalidInput, m);
    if mesh.dim != 2
        || mesh
            .blocks
            .iter()
            .any(|b| b.kind() != eyeforge_mesh::CellKind::Tri6)
    {
        return Err(invalid("the heat deck needs the 2D quadratic mesh".into()));
    }
    writeln!(w, "*HEADING")?;
    writeln!(
        w,
        "eyeforge analyze heat: steady conduction, axisymmetric CAX6; units mm, tonne, s, mW, degC"
    )?;
    writeln!(w, "*NODE, NSET={ALL}")?;
    for (n, p) in mesh.nodes.iter().enumerate() {
        writeln!(w, "{}, {}, {}", n + 1, inp_num(p[0]), inp_num(p[1]))?;
    }
    let offsets = mesh.block_offsets();
    let mut tissues: Vec<usize> = Vec::new();
    for t in 0..mesh.tissues.len() {
        let mut first = true;
        for (b, blk) in mesh.blocks.iter().enumerate() {
            for e in 0..blk.len() {
                if blk.tissue[e] as usize != t {
                    continue;
                }
                if first {
                    writeln!(w, "*ELEMENT, TYPE=CAX6, ELSET={}", mesh.tissues[t])?;
                    tissues.push(t);
                    first = false;
                }
                let el = blk.element(e);
                let ids: Vec<String> = el.iter().map(|n| (n + 1).to_string()).collect();
                writeln!(w, "{}, {}", offsets[b] + e + 1, ids.join(", "))?;
            }
        }
    }
    for &t in &tissues {
        let name = &mesh.tissues[t];
        writeln!(w, "*MATERIAL, NAME=M_{name}")?;
        writeln!(w, "*CONDUCTIVITY")?;
        writeln!(w, "{}", inp_num(conductivity(name)))?;
        writeln!(w, "*SOLID SECTION, ELSET={name}, MATERIAL=M_{name}")?;
    }
    writeln!(
        w,
        "*PHYSICAL CONSTANTS, ABSOLUTE ZERO={}, STEFAN BOLTZMANN={}",
        inp_num(-crate::heat::ZERO_CELSIUS),
        inp_num(crate::heat::STEFAN_BOLTZMANN * 1e-3)
    )?;
    let start = conditions.iter().map(|c| c.1.sink_c).sum::<f64>() / conditions.len().max(1) as f64;
    writeln!(w, "*INITIAL CONDITIONS, TYPE=TEMPERATURE")?;
    writeln!(w, "{ALL}, {}", inp_num(start))?;
    writeln!(w, "*STEP")?;
    writeln!(w, "*HEAT TRANSFER, STEADY STATE")?;
    let mut faces = Vec::new();
    for (name, c) in conditions {
        let b = mesh
            .boundary(name)
            .ok_or_else(|| invalid(format!("the mesh has no `{name}` surface")))?;
        faces.push((b, *c));
    }
    if faces.iter().any(|(_, c)| c.h > 0.0) {
        writeln!(w, "*FILM")?;
        for (b, c) in faces.iter().filter(|(_, c)| c.h > 0.0) {
            for f in &b.faces {
                writeln!(
                    w,
                    "{}, F{}, {}, {}",
                    f.element + 1,
                    f.side + 1,
                    inp_num(c.sink_c),
                    inp_num(c.h * 1e-3)
                )?;
            }
        }
    }
    if faces.iter().any(|(_, c)| c.emissivity > 0.0) {
        writeln!(w, "*RADIATE")?;
        for (b, c) in faces.iter().filter(|(_, c)| c.emissivity > 0.0) {
            for f in &b.faces {
                writeln!(
                    w,
                    "{}, R{}, {}, {}",
                    f.element + 1,
                    f.side + 1,
                    inp_num(c.sink_c),
                    inp_num(c.emissivity)
                )?;
            }
        }
    }
    if faces.iter().any(|(_, c)| c.outward_flux != 0.0) {
        writeln!(w, "*DFLUX")?;
        for (b, c) in faces.iter().filter(|(_, c)| c.outward_flux != 0.0) {
            for f in &b.faces {
                // CalculiX's flux is positive into the body.
                writeln!(
                    w,
                    "{}, S{}, {}",
                    f.element + 1,
                    f.side + 1,
                    inp_num(-c.outward_flux * 1e-3)
                )?;
            }
        }
    }
    writeln!(w, "*NODE PRINT, NSET={ALL}")?;
    writeln!(w, "NT")?;
    writeln!(w, "*NODE FILE")?;
    writeln!(w, "NT")?;
    writeln!(w, "*END STEP")?;
    Ok(())
}

/// One block of a CalculiX `.dat` file: its `(node id, values)` rows in the file's order.
pub type DatBlock<V> = Vec<(u32, V)>;

/// Displacement blocks of a CalculiX `.dat` file, in order: per block the `(node id, u)`
/// rows of `displacements (vx,vy,vz) for set …`.
///
/// # Errors
/// A message naming the line when a row of a displacement block is not `id ux uy uz`.
pub fn read_dat_displacements(text: &str) -> Result<Vec<DatBlock<[f64; 3]>>, String> {
    let blocks = read_dat_blocks(text, "displacements (vx,vy,vz)", 3)?;
    Ok(blocks
        .into_iter()
        .map(|b| {
            b.into_iter()
                .map(|(id, v)| (id, [v[0], v[1], v[2]]))
                .collect()
        })
        .collect())
}

/// Temperature blocks of a CalculiX `.dat` file (`temperatures for set …`): `(node id, °C)`.
///
/// # Errors
/// As [`read_dat_displacements`].
pub fn read_dat_temperatures(text: &str) -> Result<Vec<DatBlock<f64>>, String> {
    let blocks = read_dat_blocks(text, "temperatures for set", 1)?;
    Ok(blocks
        .into_iter()
        .map(|b| b.into_iter().map(|(id, v)| (id, v[0])).collect())
        .collect())
}

/// The blocks of a `.dat` file whose heading starts with `heading`: rows of a node id and
/// `columns` finite numbers, up to the next blank line after the first row.
fn read_dat_blocks(
    text: &str,
    heading: &str,
    columns: usize,
) -> Result<Vec<DatBlock<Vec<f64>>>, String> {
    let mut blocks = Vec::new();
    let mut current: Option<DatBlock<Vec<f64>>> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with(heading) {
            if let Some(b) = current.take() {
                blocks.push(b);
            }
            current = Some(Vec::new());
            continue;
        }
        let Some(b) = current.as_mut() else { continue };
        if t.is_empty() {
            if !b.is_empty() {
                blocks.push(current.take().unwrap());
            }
            continue;
        }
        let f: Vec<&str> = t.split_whitespace().collect();
        let row = (f.len() == columns + 1)
            .then(|| {
                let id = f[0].parse::<u32>().ok()?;
                let v: Vec<f64> = f[1..].iter().filter_map(|s| s.parse().ok()).collect();
                (v.len() == columns && v.iter().all(|x| x.is_finite())).then_some((id, v))
            })
            .flatten();
        match row {
            Some(r) => b.push(r),
            None if b.is_empty() => {
                // Not a block of this kind after all (another section's heading).
                current = None;
            }
            None => {
                // Quoted with its control characters escaped, and cut short: one line.
                let shown: String = t.chars().take(60).collect();
                return Err(format!(
                    "line {}: {shown:?} is not a node id and {columns} number(s)",
                    i + 1
                ));
            }
        }
    }
    if let Some(b) = current {
        if !b.is_empty() {
            blocks.push(b);
        }
    }
    Ok(blocks)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dat_blocks_are_read_in_order() {
        let text = "\n displacements (vx,vy,vz) for set NWALL and time  0.1000000E+01\n\n         1  1.000000E-03 -2.000000E-03  0.000000E+00\n         2  3.0E-03 4.0E-03 0.0\n\n displacements (vx,vy,vz) for set NWALL and time  0.2000000E+01\n\n         1  2.0E-03 -4.0E-03 0.0\n";
        let b = read_dat_displacements(text).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].len(), 2);
        assert_eq!(b[0][1], (2, [3.0e-3, 4.0e-3, 0.0]));
        assert_eq!(b[1][0].1[1], -4.0e-3);
        let bad =
            " displacements (vx,vy,vz) for set NWALL and time 1\n\n 1 1.0 2.0 0.0\n 2 x 1 2\n";
        assert!(read_dat_displacements(bad).unwrap_err().contains("line 4"));
        let t = " temperatures for set NALL and time  0.1000000E+01\n\n         7  3.448000E+01\n";
        assert_eq!(read_dat_temperatures(t).unwrap(), vec![vec![(7, 34.48)]]);
    }
}
