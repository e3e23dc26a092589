//! `quadcpg eval --spec PATH|-`: one run from a JSON run specification (the library's
//! [`RunSpec`]: the `run` flags' fields, `overrides` for config fields), one JSON line of its
//! summary out: the shape an ask-and-tell optimiser (Optuna, CMA-ES) calls as a subprocess. On
//! bad input or a failed run the line is `{"error": …, "exit_code": …}` (the message also on
//! stderr, and the exit code the CLI's).

use clap::Args;
use std::io::Read;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use quadcpg::error::{Error, Result};
use quadcpg::spec::RunSpec;

#[derive(Args, Debug, Clone)]
pub struct EvalArgs {
    /// The run specification as JSON, from a file or `-` for standard input (required).
    #[arg(long, value_name = "PATH|-")]
    pub spec: Option<PathBuf>,
}

fn read_spec(args: &EvalArgs) -> Result<RunSpec> {
    let p = args.spec.as_ref().ok_or_else(|| Error::input("--spec PATH|- is required"))?;
    let text = if p.as_os_str() == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).map_err(|e| Error::input(format!("cannot read the spec from standard input: {e}")))?;
        s
    } else {
        std::fs::read_to_string(p).map_err(|e| Error::input(format!("cannot read the spec {}: {e}", p.display())))?
    };
    let name = if p.as_os_str() == "-" { "standard input".to_string() } else { p.display().to_string() };
    serde_json::from_str(&text).map_err(|e| Error::input(format!("the spec ({name}) at line {} column {}: {e}", e.line(), e.column())))
}

pub fn execute(args: &EvalArgs) -> Result<()> {
    let result = read_spec(args).and_then(|spec| {
        let p = quadcpg::plan::prepare(&spec)?;
        let (s, _) = p.simulate(&mut (), &AtomicBool::new(false))?;
        serde_json::to_string(&s).map_err(|e| Error::runtime(e.to_string()))
    });
    match result {
        Ok(line) => {
            out!("{line}");
            Ok(())
        }
        Err(e) => {
            let line = serde_json::json!({ "error": e.to_string(), "exit_code": e.exit_code() });
            out!("{line}");
            Err(e)
        }
    }
}
