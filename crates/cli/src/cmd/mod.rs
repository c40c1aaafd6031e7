//! One module per subcommand: `Args` (clap) and `execute`.

pub mod bench;
pub mod demo;
pub mod phantom;
pub mod segment;
