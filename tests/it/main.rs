mod sim;
mod mcap;
mod cpg;
mod rerun;
mod sweep;
