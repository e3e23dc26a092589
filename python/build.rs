//! The extension module finds MuJoCo where the simulator's build put it: the clone's
//! `third_party/mujoco-3.17.0/lib` (fetched from the PyPI wheel `mujoco==3.17.0` by the
//! simulator's build script), or `MUJOCO_DYNAMIC_LINK_DIR` when set. A dependency's link
//! arguments do not reach this crate, hence this rpath of its own.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let dir = match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(d) => d,
        Err(_) => {
            let root = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
            root.join("..").join("third_party").join("mujoco-3.17.0").join("lib").display().to_string()
        }
    };
    // The path is absolute: a clone moved or cloned elsewhere (sharing a target directory)
    // must not keep the old one. Watching the library under it reruns this script when the
    // path no longer holds it.
    println!("cargo::rerun-if-changed={dir}/libmujoco.so.3.17.0");
    println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
}
