//! Writes the OpenXR session file of a script, for the OpenXR test runtime
//! (`TANDEM_XR_TEST_SESSION`; docs/xr.md, "Checking a runtime without a headset"):
//! `cargo run -p tandem-xr --example record_openxr_session -- SCRIPT OUT.json`.

use anyhow::Context;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args_os().skip(1);
    let (Some(script), Some(out)) = (args.next(), args.next()) else {
        anyhow::bail!("usage: record_openxr_session SCRIPT OUT.json");
    };
    let script = tandem_xr::script::Script::try_load(std::path::Path::new(&script))?;
    let dir = tempfile::tempdir().context("a temporary folder")?;
    let (_, session) = tandem_xr::session::record_openxr_session(&script, &dir.path().join("journal.mcap"))?;
    session.write(std::path::Path::new(&out)).with_context(|| format!("writing {}", std::path::Path::new(&out).display()))?;
    println!("{} frames of {:?} written to {}", session.frames.len(), script.name, std::path::Path::new(&out).display());
    Ok(())
}
