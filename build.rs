//! Build script: make MuJoCo 3.17.0 available without any set-up step.
//!
//! mujoco-rs finds MuJoCo through pkg-config (`third_party/mujoco.pc`, selected by
//! `.cargo/config.toml`) and needs the library file only when a final binary links, which happens
//! after this script. Here we fetch the PyPI wheel `mujoco==3.17.0` with the machine's
//! `python3 -m pip download`, unpack `libmujoco.so.3.17.0` and the headers into the ignored
//! `third_party/mujoco-3.17.0/`, and add an rpath so binaries and tests run without
//! `LD_LIBRARY_PATH`. A user with their own MuJoCo 3.17.0 sets `MUJOCO_DYNAMIC_LINK_DIR`
//! (absolute path of the folder holding `libmujoco.so`); then nothing is fetched.

use std::path::{Path, PathBuf};
use std::process::Command;

const VERSION: &str = "3.17.0";

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        return;
    }
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let prefix = root.join("third_party").join(format!("mujoco-{VERSION}"));
    let libdir = prefix.join("lib");
    let lib = libdir.join(format!("libmujoco.so.{VERSION}"));
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        // First the `mujoco==3.17.0` package where Python has it installed (a build
        // requirement of the Python package: pip's isolated build environment, in which `pip`
        // itself may be missing, holds it); else the wheel, fetched with pip.
        if let Err(msg) = copy_installed(&prefix).or_else(|why| fetch_wheel(&prefix).map_err(|e| format!("{e} (and no installed mujoco {VERSION}: {why})"))) {
            // A build script's panic is how cargo reports a failed build; keep it to one clear message.
            panic!("\n\nquadcpg: could not set up MuJoCo {VERSION}: {msg}\n\n");
        }
    }
    let link = libdir.join("libmujoco.so");
    if std::fs::symlink_metadata(&link).is_err() {
        std::os::unix::fs::symlink(format!("libmujoco.so.{VERSION}"), &link)
            .expect("symlink libmujoco.so");
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", libdir.display());
}

/// Copy `libmujoco.so.3.17.0` and the headers from the `mujoco` package that `python3` finds
/// installed, found without importing it (its bindings need more than the library).
fn copy_installed(prefix: &Path) -> Result<(), String> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = r#"
import importlib.util, os, shutil, sys
out, ver = sys.argv[1], sys.argv[2]
spec = importlib.util.find_spec("mujoco")
if spec is None or not spec.submodule_search_locations: sys.exit("no mujoco package")
pkg = list(spec.submodule_search_locations)[0]
lib = os.path.join(pkg, "libmujoco.so." + ver)
inc = os.path.join(pkg, "include")
if not os.path.isfile(lib) or not os.path.isfile(os.path.join(inc, "mujoco", "mujoco.h")):
    sys.exit("the installed mujoco package at " + pkg + " is not " + ver + " with headers")
os.makedirs(os.path.join(out, "lib"))
shutil.copyfile(lib, os.path.join(out, "lib", "libmujoco.so." + ver))
shutil.copytree(inc, os.path.join(out, "include"))
"#;
    let staging = prefix.with_extension("staging");
    let _ = std::fs::remove_dir_all(&staging);
    let out = Command::new(&python).arg("-c").arg(script).arg(&staging).arg(VERSION).output().map_err(|e| format!("run {python}: {e}"))?;
    if !out.status.success() {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    let _ = std::fs::remove_dir_all(prefix);
    std::fs::rename(&staging, prefix).map_err(|e| format!("rename into {}: {e}", prefix.display()))
}

fn fetch_wheel(prefix: &Path) -> Result<(), String> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&python).args(["-m", "pip", "--version"]).output();
    match probe {
        Err(_) => {
            return Err(format!(
                "`{python}` was not found. Install Python 3 with pip (Debian: `apt-get install python3 python3-pip`), \
                 or set MUJOCO_DYNAMIC_LINK_DIR to a folder holding libmujoco.so {VERSION}."
            ))
        }
        Ok(o) if !o.status.success() => {
            return Err(format!(
                "`{python} -m pip` is not available. Install pip (Debian: `apt-get install python3-pip`), \
                 or set MUJOCO_DYNAMIC_LINK_DIR to a folder holding libmujoco.so {VERSION}."
            ))
        }
        Ok(_) => {}
    }
    let dl = prefix.with_extension("download");
    let _ = std::fs::remove_dir_all(&dl);
    std::fs::create_dir_all(&dl).map_err(|e| format!("create {}: {e}", dl.display()))?;
    let out = Command::new(&python)
        .args(["-m", "pip", "download", "--no-deps", "--disable-pip-version-check", "--only-binary=:all:"])
        .arg(format!("mujoco=={VERSION}"))
        .arg("-d")
        .arg(&dl)
        .output()
        .map_err(|e| format!("run pip: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "`pip download mujoco=={VERSION}` failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    // Unpack only the library and headers, into a temporary folder renamed when complete.
    let staging = prefix.with_extension("staging");
    let _ = std::fs::remove_dir_all(&staging);
    let script = r#"
import glob, os, shutil, sys, zipfile
dl, out, ver = sys.argv[1], sys.argv[2], sys.argv[3]
wheels = glob.glob(os.path.join(dl, "mujoco-*.whl"))
if not wheels: sys.exit("no mujoco wheel in " + dl)
z = zipfile.ZipFile(wheels[0])
lib = "mujoco/libmujoco.so." + ver
os.makedirs(os.path.join(out, "lib"))
with z.open(lib) as src, open(os.path.join(out, "lib", "libmujoco.so." + ver), "wb") as dst:
    shutil.copyfileobj(src, dst)
for name in z.namelist():
    if name.startswith("mujoco/include/") and not name.endswith("/"):
        target = os.path.join(out, "include", name[len("mujoco/include/"):])
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with z.open(name) as src, open(target, "wb") as dst:
            shutil.copyfileobj(src, dst)
"#;
    let out = Command::new(&python)
        .arg("-c")
        .arg(script)
        .arg(&dl)
        .arg(&staging)
        .arg(VERSION)
        .output()
        .map_err(|e| format!("run python: {e}"))?;
    if !out.status.success() {
        return Err(format!("unpacking the wheel failed: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let _ = std::fs::remove_dir_all(prefix);
    std::fs::rename(&staging, prefix).map_err(|e| format!("rename into {}: {e}", prefix.display()))?;
    let _ = std::fs::remove_dir_all(&dl);
    Ok(())
}
