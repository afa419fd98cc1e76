//! Adds the directory of libmujoco (MUJOCO_DYNAMIC_LINK_DIR, set by `.cargo/config.toml`) as a
//! run-time search path (rpath) of this crate's tests and binaries, then `$ORIGIN` and
//! `$ORIGIN/../lib`.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    // and the binary's own folder and ../lib: an installed or copied binary finds the libmujoco
    // put next to it or in PREFIX/lib (README.md, "Install")
    println!("cargo::rustc-link-arg=-Wl,-rpath,$ORIGIN:$ORIGIN/../lib");
}
