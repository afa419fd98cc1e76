//! The shell kit's loop: a sample published on an inlet's topic wakes the step (whose inlet's
//! wake-ups are consumed, so a quiet inlet does not wake it again), the tick wakes it on its
//! own, and the step ends the loop by saying it is done.

use std::time::Duration;

use tandem_ipc_types::shell::Shell;
use tandem_ipc_types::{IpcError, StateHeader, Topic};

#[test]
fn the_loop_wakes_on_a_sample_and_on_the_tick_and_stops_when_the_step_is_done() {
    let shell = Shell::open(&format!("tandem-test-shell-{}", std::process::id())).expect("shell");
    let inlet = shell.json_inlet::<StateHeader>(Topic::State).expect("inlet");
    let outlet = shell.json_outlet::<StateHeader>(Topic::State).expect("outlet");
    let (mut ticks, mut wakes_with_sample, mut wakes_without) = (0u32, 0u32, 0u32);
    // published before the loop: its wake-up is pending when the loop starts
    outlet.send_slice(StateHeader { seq: 7, ..StateHeader::default() }, b"{}").expect("publish");
    let result = shell.run_until(&[&inlet], Duration::from_millis(5), |wake| -> Result<bool, IpcError> {
        if wake.tick {
            ticks += 1;
        }
        let mut got = false;
        while let Some(s) = inlet.subscriber.receive().map_err(|e| IpcError::other("receiving", e))? {
            assert_eq!(s.user_header().seq, 7);
            got = true;
        }
        if got {
            wakes_with_sample += 1;
        } else if !wake.tick {
            wakes_without += 1;
        }
        // done after a few ticks past the sample
        Ok(ticks >= 20)
    });
    assert_eq!(result.expect("the loop"), None, "the step ended it");
    assert_eq!(wakes_with_sample, 1, "the sample woke the step once");
    assert_eq!(wakes_without, 0, "a consumed wake-up woke the step again");
    assert!(ticks >= 20);
}
