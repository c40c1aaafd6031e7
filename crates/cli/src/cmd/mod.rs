//! One module per subcommand: `Args` (clap) and `execute`.

pub mod analyze;
pub mod build;
pub mod demo;
pub mod init;
pub mod mesh;
pub mod phantom;
pub mod schematic;
pub mod segment;
pub mod serve;
pub mod simulate;
