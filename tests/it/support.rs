//! Helpers shared by the integration tests.

use quadcpg::RunSpec;

/// `text` (a model or a config) written to file `name` in a folder of its own (per test and process).
pub fn model_file(test: &str, name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("quadcpg-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The spec of `gait` (a preset's name) for `duration` s on the built-in model.
pub fn run_args(gait: &str, duration: f64) -> RunSpec {
    RunSpec::for_gait(gait.parse().unwrap(), duration)
}

/// Each spec's run on the built-in model (or its own), one thread each, in order: the summaries.
pub fn simulate_all(specs: Vec<RunSpec>) -> Vec<quadcpg::sim::Summary> {
    std::thread::scope(|sc| {
        let hs: Vec<_> = specs.iter().map(|s| sc.spawn(move || quadcpg::prepare(s).unwrap().simulate(&mut (), &std::sync::atomic::AtomicBool::new(false)).unwrap().0)).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// The repository's top folder (these tests belong to the `cli/` package).
pub fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}
