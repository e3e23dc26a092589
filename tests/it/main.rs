mod sim;
mod mcap;
mod cpg;
