//! Prints what a journal holds (events, frames, final state hash) and checks that its frames
//! reproduce its events: `cargo run -p tandem-xr --example journal_summary -- JOURNAL.mcap`.

fn main() -> anyhow::Result<()> {
    let Some(path) = std::env::args_os().nth(1) else {
        anyhow::bail!("usage: journal_summary JOURNAL.mcap");
    };
    let j = tandem_journal::Journal::open(std::path::Path::new(&path))?;
    j.verify()?;
    let report = tandem_xr::replay::check_frames(&j)?;
    println!("events {} frames {} final {}", j.len(), report.frames, j.replay()?.hash_hex());
    Ok(())
}
