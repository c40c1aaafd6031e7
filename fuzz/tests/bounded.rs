//! The bounded fuzz run of CI: every parser, a fixed number of mutated cases from a fixed seed
//! (`EYEFORGE_FUZZ_RUNS` to change it), no panic and every refusal on one line.

use eyeforge_fuzz::{fuzz, quiet_panics, table, targets, Budget};

#[test]
fn every_parser_survives_its_mutations() {
    let runs = std::env::var("EYEFORGE_FUZZ_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let targets = targets();
    quiet_panics();
    let rows: Vec<_> = targets
        .iter()
        .map(|t| (t.name, fuzz(t, Budget::Runs(runs), 20261224)))
        .collect();
    let _ = std::panic::take_hook();
    println!("{}", table(&rows));
    for (name, st) in &rows {
        assert!(
            st.bad_seeds.is_empty(),
            "{name}: a seed was refused: {:?}",
            st.bad_seeds
        );
        assert_eq!(
            st.failures, 0,
            "{name}: panics {:?}, multi-line {:?}",
            st.panics, st.multiline
        );
        // The mutations reach past the parser's first check: some inputs still parse.
        assert!(
            st.accepted > st.runs / 50,
            "{name}: only {} of {} accepted",
            st.accepted,
            st.runs
        );
    }
}
