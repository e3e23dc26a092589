mod sim;
mod cli;
mod rerun;
mod mcap;
mod cpg;
mod alloc;
mod sweep;
mod reliability;
