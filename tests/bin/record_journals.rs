//! Re-records `tests/journals/<scene>.mcap` and `<scene>.hash` for every bundled scene.
//! Run it only when the journal format or a session changes on purpose:
//! `cargo run -p tandem-tests --bin record-journals`.

fn main() -> std::process::ExitCode {
    let dir = tandem_tests::journals_dir();
    for name in tandem_tests::SCENES {
        let path = dir.join(format!("{name}.mcap"));
        match tandem_tests::record(name, &path) {
            Ok(hash) => {
                if let Err(e) = std::fs::write(dir.join(format!("{name}.hash")), format!("{hash}\n")) {
                    eprintln!("error: writing the golden hash of {name}: {e}");
                    return std::process::ExitCode::FAILURE;
                }
                println!("{name}: {hash}");
            }
            Err(e) => {
                eprintln!("error: recording {name}: {e}");
                return std::process::ExitCode::FAILURE;
            }
        }
    }
    std::process::ExitCode::SUCCESS
}
