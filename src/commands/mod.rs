//! One module per subcommand: each holds its clap arguments and an `execute` function that
//! validates them into a plan, calls the library and prints the result.

pub mod bench;
pub mod cpg;
pub mod design;
pub mod mcap_tools;
pub mod run;
pub mod sweep;
pub mod tune;
