//! The `quadcpg` command line as a library: one module per subcommand, each holding its clap
//! arguments and an `execute` function (`main.rs` dispatches to them). The Python package reads
//! the arguments' help texts from here, so its docstrings and the CLI's `--help` are one text.

#[macro_use]
pub mod commands;
