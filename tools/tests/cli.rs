//! The command line as a new user meets it: `--help` says what the tool does and lists the
//! subcommands in the order of a session, failures exit with the documented codes (docs/cli.md,
//! "Exit codes"), messages write numbers the way people read them, and long work shows
//! progress on a terminal.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tandem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn help_says_what_the_tool_does_and_lists_the_subcommands_in_session_order() {
    let out = tandem().arg("--help").output().expect("runs");
    assert_eq!(out.status.code(), Some(0));
    let help = String::from_utf8_lossy(&out.stdout);
    let first = help.lines().next().expect("a first line");
    assert!(
        first.contains("XR") && first.contains("plan") && first.contains("UR5"),
        "{first}"
    );
    assert!(!help.contains("bench-viz"), "{help}");
    let listed: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(
        listed,
        [
            "demo",
            "run",
            "up",
            "inspect",
            "journal",
            "hull",
            "plan",
            "replay",
            "render",
            "stats",
            "xr-session",
            "help"
        ],
        "{help}"
    );
    assert!(help.contains("Exit codes"), "{help}");
}

#[test]
fn every_failure_exits_with_its_documented_code() {
    // 2: clap's usage errors
    for args in [
        &["frobnicate"][..],
        &["inspect"],
        &["hull", "x.xyz", "--padding", "many"],
        &["demo", "--no-such-flag"],
    ] {
        let out = tandem().args(args).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
    }
    // 1: what the command could not do (here: a file that is not there)
    let missing = Path::new("/nonexistent/tandem/journal.mcap");
    for sub in [
        &["inspect"][..],
        &["journal", "verify"],
        &["journal", "log"],
        &["plan"],
    ] {
        let out = tandem().args(sub).arg(missing).output().expect("runs");
        assert_eq!(out.status.code(), Some(1), "{sub:?}: {}", text(&out));
        assert!(text(&out).starts_with("error: "), "{}", text(&out));
    }
    // 4: the check failed: a damaged journal
    let dir = tempfile::tempdir().expect("dir");
    let bytes = std::fs::read(repo("tests/journals/gear-train.mcap")).expect("journal");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let out = tandem()
        .args(["journal", "verify"])
        .arg(&cut)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(4), "{}", text(&out));
    let out = tandem()
        .args(["journal", "verify"])
        .arg(repo("tests/journals/gear-train.mcap"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    // 1: a damaged journal is bad input to the planner, not a failed plan
    let out = tandem().arg("plan").arg(&cut).output().expect("runs");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
}

#[test]
fn a_coordinate_beyond_the_tables_reach_is_refused_in_plain_numbers() {
    let dir = tempfile::tempdir().expect("dir");
    let cases = [
        (
            "scene gear-train\nleft [1e308, 0, 0]\n0.5 left trigger shaft_in\n",
            "left hand position [1e308, 0.000, 0.000] m is 1e308 m from the table",
        ),
        (
            "scene gear-train\n0.5 right move to [0.4, 0.1, -40]\n",
            "hand position [0.400, 0.100, -40.000] m is 40.000 m from the table",
        ),
        (
            "scene gear-train\n0.5 right move by [3e9, 0, 0]\n",
            "the right hand's position [3e9, ",
        ),
    ];
    for (k, (script, want)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("far-{k}.script"));
        std::fs::write(&path, script).expect("write");
        let out = tandem()
            .args(["run", "--script"])
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join(format!("out-{k}")))
            .output()
            .expect("runs");
        let msg = text(&out);
        assert_eq!(out.status.code(), Some(1), "{msg}");
        assert!(
            msg.contains(want) && msg.contains("within 2 m"),
            "wanted {want:?} in:\n{msg}"
        );
        assert!(
            msg.len() < 400 && !msg.contains("0000000000"),
            "a number written out in full:\n{msg}"
        );
    }
}

/// Runs `tandem ARGS` on a pseudo-terminal (util-linux `script`), returning all it wrote.
fn on_a_terminal(args: &str) -> String {
    let cmd = format!("{} {args}", env!("CARGO_BIN_EXE_tandem"));
    let out = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .output()
        .unwrap_or_else(|e| panic!("cannot run script (util-linux): {e}"));
    assert!(out.status.success(), "{cmd}: {}", text(&out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn long_work_shows_progress_on_a_terminal_and_none_when_piped() {
    let journal = repo("tests/journals/gear-train.mcap");
    let shown = on_a_terminal(&format!("plan {}", journal.display()));
    assert!(
        shown.contains("planning "),
        "no progress on a terminal:\n{shown}"
    );
    let piped = tandem().arg("plan").arg(&journal).output().expect("runs");
    assert!(piped.status.success(), "{}", text(&piped));
    assert!(
        !text(&piped).contains("planning "),
        "progress written to a pipe:\n{}",
        text(&piped)
    );
}
