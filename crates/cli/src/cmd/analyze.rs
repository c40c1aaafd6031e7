//! `eyeforge analyze iop MODEL.json --out DIR`: the classic eye analyses on the model's own
//! axisymmetric mesh, by eyeforge's solver or an installed CalculiX (results.json, VTU,
//! analysis.inp, figures).

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::analyze::heat::{run_heat_file, HeatSpec};
use eyeforge_pipeline::analyze::iop::{Deck3d, Law};
use eyeforge_pipeline::analyze::{run_iop_file, IopSpec, Solver};
use eyeforge_pipeline::output::OutputRules;
use eyeforge_pipeline::Error;

/// `eyeforge analyze` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    analysis: Analysis,
}

#[derive(clap::Subcommand, Debug)]
enum Analysis {
    /// Intraocular-pressure inflation: linear elastic wall, the pressure on every face the
    /// aqueous and vitreous wet, supported at the posterior pole; apex and equator
    /// displacement per mmHg and Friedenwald's rigidity.
    Iop(IopArgs),
    /// Steady bioheat (Ng & Ooi 2006): conduction in every tissue, film, radiation and tear
    /// evaporation at the cornea, film to the blood at the sclera; the corneal-centre
    /// temperature and its trends beside the published ones.
    Heat(HeatArgs),
}

/// What every analysis takes: the model, the output, the mesh size and who solves.
#[derive(clap::Args, Debug)]
struct Common {
    /// The model (model.json of `eyeforge build` or `eyeforge schematic`).
    model: PathBuf,
    /// Output directory (results.json, the fields as VTU, analysis.inp, figures; calculix/
    /// with --solver calculix).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// Element size of the quadratic axisymmetric mesh, mm.
    #[arg(
        long,
        value_name = "MM",
        allow_negative_numbers = true,
        default_value_t = 0.5
    )]
    size: f64,
    /// `eyeforge` (the built-in P2 solver) or `calculix` (runs ccx on analysis.inp and
    /// compares).
    #[arg(long, default_value = "eyeforge", value_parser = clap::builder::PossibleValuesParser::new(["eyeforge", "calculix"]))]
    solver: String,
    /// The ccx executable (default: EYEFORGE_CCX, else ccx on PATH).
    #[arg(long, value_name = "PATH")]
    ccx: Option<PathBuf>,
    /// Stop CalculiX after this many seconds.
    #[arg(
        long,
        value_name = "S",
        allow_negative_numbers = true,
        default_value_t = 600.0
    )]
    ccx_timeout: f64,
}

impl Common {
    fn solver(&self) -> Result<Solver> {
        Ok(self.solver.parse().map_err(Error::Usage)?)
    }

    fn rules(&self, command: &str) -> OutputRules {
        OutputRules::new(command).force(self.force)
    }
}

/// `eyeforge analyze heat` arguments.
#[derive(clap::Args, Debug)]
struct HeatArgs {
    #[command(flatten)]
    common: Common,
    /// Ambient air temperature, °C.
    #[arg(
        long,
        value_name = "C",
        allow_negative_numbers = true,
        default_value_t = 25.0
    )]
    ambient: f64,
    /// Blood temperature, °C.
    #[arg(
        long,
        value_name = "C",
        allow_negative_numbers = true,
        default_value_t = 37.0
    )]
    blood: f64,
    /// Film coefficient cornea to air, W/(m²·K).
    #[arg(
        long,
        value_name = "W/M2K",
        allow_negative_numbers = true,
        default_value_t = 10.0
    )]
    h_ambient: f64,
    /// Film coefficient sclera to blood, W/(m²·K).
    #[arg(
        long,
        value_name = "W/M2K",
        allow_negative_numbers = true,
        default_value_t = 65.0
    )]
    h_blood: f64,
    /// Emissivity of the cornea (0: no radiation).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.975)]
    emissivity: f64,
    /// Tear evaporation from the cornea, W/m².
    #[arg(
        long,
        value_name = "W/M2",
        allow_negative_numbers = true,
        default_value_t = 40.0
    )]
    evaporation: f64,
}

/// `eyeforge analyze iop` arguments.
#[derive(clap::Args, Debug)]
struct IopArgs {
    #[command(flatten)]
    common: Common,
    /// Intraocular pressures, mmHg, comma separated (two give Friedenwald's rigidity).
    #[arg(
        long,
        value_name = "MMHG",
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "15,30"
    )]
    pressure: Vec<f64>,
    /// The wall's law: `linear` elastic, or `neo-hookean` at finite strain (CalculiX's NEO
    /// HOOKE with the same small-strain E and nu; the pressures one loading path).
    #[arg(long, default_value = "linear", value_parser = clap::builder::PossibleValuesParser::new(["linear", "neo-hookean"]))]
    material: String,
    /// Also write the problem on the revolved quadratic mesh: analysis3d.inp (C3D10, or with
    /// --elements-3d wedge C3D15 wedges and collapsed-C3D20 pyramids at the axis) and
    /// analysis.feb (FEBio 4.0); with --solver calculix, CalculiX solves the 3D deck too.
    #[arg(long)]
    deck_3d: bool,
    /// Element size of the 3D decks' mesh, mm.
    #[arg(
        long,
        value_name = "MM",
        allow_negative_numbers = true,
        default_value_t = 1.0
    )]
    size_3d: f64,
    /// Elements through the thin layers of the 3D decks' mesh.
    #[arg(long, value_name = "N", default_value_t = 2)]
    layers_3d: usize,
    /// A uniform revolution of N segments for the 3D decks (a coarse check; default: graded
    /// rings, good elements everywhere).
    #[arg(long, value_name = "N")]
    segments_3d: Option<usize>,
    /// Elements of the 3D decks: quadratic tetrahedra, or quadratic wedges through the
    /// layered walls (what an analyst picks for thin shells).
    #[arg(long, default_value = "tet", value_parser = clap::builder::PossibleValuesParser::new(["tet", "wedge"]))]
    elements_3d: String,
}

/// Runs `eyeforge analyze`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    match a.analysis {
        Analysis::Iop(a) => iop(a, quiet),
        Analysis::Heat(a) => heat(a, quiet),
    }
}

fn um(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.3}"))
}

fn iop(a: IopArgs, quiet: bool) -> Result<()> {
    let c = &a.common;
    let spec = IopSpec {
        size: c.size,
        pressures_mmhg: a.pressure.clone(),
        solver: c.solver()?,
        law: if a.material == "neo-hookean" {
            Law::NeoHookean
        } else {
            Law::Linear
        },
        ccx: c.ccx.clone(),
        ccx_timeout_s: c.ccx_timeout,
        deck_3d: a.deck_3d.then(|| Deck3d {
            size: a.size_3d,
            layers: a.layers_3d,
            segments: a.segments_3d,
            wedges: a.elements_3d == "wedge",
        }),
    };
    let out = run_iop_file(&c.model, &c.out, &spec, &c.rules("analyze iop"))?;
    if quiet {
        return Ok(());
    }
    let r = &out.results;
    println!("| IOP mmHg | apex u_z µm | equator u_r µm | cavity ΔV µL | solver |");
    println!("|---|---|---|---|---|");
    for p in &r.pressures {
        println!(
            "| {} | {} | {} | {:.3} | eyeforge |",
            p.pressure_mmhg,
            um(p.apex_uz_mm.map(|v| v * 1e3)),
            um(p.equator_ur_mm.map(|v| v * 1e3)),
            p.cavity_volume_change_ul
        );
    }
    if let Some(c) = &r.calculix {
        for p in &c.pressures {
            println!(
                "| {} | {} | {} | {:.3} | calculix |",
                p.pressure_mmhg,
                um(p.apex_uz_mm.map(|v| v * 1e3)),
                um(p.equator_ur_mm.map(|v| v * 1e3)),
                p.cavity_volume_change_ul
            );
        }
        println!(
            "CalculiX ({:.2} s) against eyeforge: apex {}, equator {}, whole field {:.3} % of the largest displacement",
            c.seconds,
            c.apex_relative_difference
                .map_or("-".into(), |d| format!("{:.3} %", 100.0 * d)),
            c.equator_relative_difference
                .map_or("-".into(), |d| format!("{:.3} %", 100.0 * d)),
            100.0 * c.field_relative_difference
        );
    }
    if let Some(c) = &r.calculix_3d {
        println!(
            "CalculiX on the 3D deck ({} C3D10, {:.1} s): apex {} µm, equator {} µm; eyeforge's axisymmetric solution differs by {} and {}",
            c.elements,
            c.seconds,
            um(c.apex_uz_mm.map(|v| v * 1e3)),
            um(c.equator_ur_mm.map(|v| v * 1e3)),
            c.apex_relative_difference
                .map_or("-".into(), |d| format!("{:.2} %", 100.0 * d)),
            c.equator_relative_difference
                .map_or("-".into(), |d| format!("{:.2} %", 100.0 * d)),
        );
    }
    println!(
        "per mmHg: apex forward {} µm, equator {} µm, volume {:.4} µL; Friedenwald K {}",
        um(r.per_mmhg.apex_forward_um),
        um(r.per_mmhg.equator_um),
        r.per_mmhg.volume_ul,
        r.friedenwald_k_per_ul
            .map_or("-".into(), |k| format!("{k:.4} /µL"))
    );
    for w in &r.warnings {
        println!("warning: {w}");
    }
    println!(
        "{} wall elements of {} ({} unknowns, {} loaded faces), {:.3} s mesh, {:.3} s solve; written to {}: {}",
        r.wall_elements,
        r.elements,
        r.unknowns,
        r.loaded_faces,
        r.seconds_mesh,
        r.seconds_solve,
        out.dir.display(),
        out.files.join(", ")
    );
    Ok(())
}

fn heat(a: HeatArgs, quiet: bool) -> Result<()> {
    let c = &a.common;
    let mut spec = HeatSpec {
        size: c.size,
        solver: c.solver()?,
        ccx: c.ccx.clone(),
        ccx_timeout_s: c.ccx_timeout,
        ..Default::default()
    };
    spec.cornea.sink_c = a.ambient;
    spec.cornea.h = a.h_ambient;
    spec.cornea.emissivity = a.emissivity;
    spec.cornea.outward_flux = a.evaporation;
    spec.sclera.sink_c = a.blood;
    spec.sclera.h = a.h_blood;
    let out = run_heat_file(&c.model, &c.out, &spec, &c.rules("analyze heat"))?;
    if quiet {
        return Ok(());
    }
    let r = &out.results;
    println!(
        "corneal centre {:.3} °C (Ng & Ooi 2007: {:.2} °C, {:+.3} K); anterior cornea mean {:.3} °C; posterior pole {:.3} °C",
        r.corneal_centre_c,
        r.published_corneal_centre_c,
        r.corneal_centre_c - r.published_corneal_centre_c,
        r.anterior_cornea_mean_c,
        r.posterior_pole_c
    );
    if let Some(c) = &r.calculix {
        println!(
            "CalculiX ({:.2} s): corneal centre {:.3} °C, largest nodal difference {:.2e} K",
            c.seconds, c.corneal_centre_c, c.max_difference_k
        );
    }
    println!("| trend | computed | Ng & Ooi 2006 | difference |");
    println!("|---|---|---|---|");
    for t in &r.trends {
        println!(
            "| {} | {:.4} | {} | {:+.1} % |",
            t.change,
            t.computed,
            t.published,
            100.0 * t.relative_difference
        );
    }
    let pl = &r.planar_section;
    println!(
        "the same section as a planar 2D body (Ng & Ooi 2006's setting): corneal centre {:.3} °C (theirs {:.2} °C)",
        pl.corneal_centre_c, pl.published_corneal_centre_c
    );
    for t in &pl.trends {
        println!(
            "| {} (planar) | {:.4} | {} | {:+.1} % |",
            t.change,
            t.computed,
            t.published,
            100.0 * t.relative_difference
        );
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
    println!(
        "{} elements, {} nodes, {} Newton steps, {:.3} s mesh, {:.3} s solve; written to {}: {}",
        r.elements,
        r.nodes,
        r.newton_iterations,
        r.seconds_mesh,
        r.seconds_solve,
        out.dir.display(),
        out.files.join(", ")
    );
    Ok(())
}
