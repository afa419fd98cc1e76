//! The real viewer's CLI (`rerun` from `pip install rerun-sdk==0.36.3`, tools/setup.sh) as a
//! test oracle: its version is checked before first use, and `rerun rrd stats` is parsed here
//! only. A missing or different CLI fails the test that needs it (it never skips).

use std::ffi::OsStr;
use std::process::Command;
use std::sync::OnceLock;

/// The rerun CLI version tools/setup.sh installs (and the SDK version we build against).
pub const RERUN_CLI_VERSION: &str = "0.36.3";

/// Panics, saying what to do, unless `rerun --version` is [`RERUN_CLI_VERSION`].
pub fn check_rerun_cli() {
    static CHECKED: OnceLock<Result<(), String>> = OnceLock::new();
    let r = CHECKED.get_or_init(|| {
        let out = Command::new("rerun").arg("--version").output().map_err(|e| format!("the `rerun` CLI does not run ({e})"))?;
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        // "rerun-cli 0.36.3 (features…) [rustc …]"
        let version = text.split_whitespace().nth(1).unwrap_or("");
        if !out.status.success() || version != RERUN_CLI_VERSION {
            return Err(format!("`rerun --version` says {:?}, not rerun-cli {RERUN_CLI_VERSION}", text.trim()));
        }
        Ok(())
    });
    if let Err(e) = r {
        panic!("{e}: run `bash tools/setup.sh` (pip rerun-sdk=={RERUN_CLI_VERSION})");
    }
}

/// Runs `rerun ARGS` (after [`check_rerun_cli`]); returns whether it succeeded and what it
/// printed (stdout, then stderr).
pub fn rerun<S: AsRef<OsStr>>(args: &[S]) -> (bool, String) {
    check_rerun_cli();
    let out = Command::new("rerun").args(args).output().unwrap_or_else(|e| panic!("rerun does not run: {e}"));
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

/// The names listed under a heading of `rerun rrd stats` (`NAME: COUNT` lines after the
/// heading and its rule). The CLI groups a count's digits by thousands with spaces
/// (`seq: 1 267`), so a count is its digits with spaces (and commas) removed.
pub fn section(stats: &str, heading: &str) -> Vec<String> {
    let mut out = Vec::new();
    for l in stats.lines().skip_while(|l| l.trim() != heading).skip(2) {
        let Some((name, count)) = l.rsplit_once(": ") else { break };
        let digits: String = count.chars().filter(|c| !c.is_whitespace() && *c != ',').collect();
        if digits.is_empty() || digits.parse::<u64>().is_err() {
            break;
        }
        out.push(name.trim().to_string());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::section;

    #[test]
    fn counts_grouped_by_thousands_do_not_end_a_section() {
        let stats = "Num chunks per entity\n---------------------\n/world/table: 3\n/events: 1 267\n/world/robot/link_6: 12 345 678\n\nNum chunks per index\n--------------------\nseq: 1 267\n";
        assert_eq!(section(stats, "Num chunks per entity"), ["/world/table", "/events", "/world/robot/link_6"]);
        assert_eq!(section(stats, "Num chunks per index"), ["seq"]);
        assert!(section(stats, "Missing heading").is_empty());
    }
}
