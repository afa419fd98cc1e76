//! Adds the directory of libmujoco (MUJOCO_DYNAMIC_LINK_DIR, set by `.cargo/config.toml`) as a
//! run-time search path (rpath) of this crate's tests and binaries.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
