//! The browser test (crates/serve/e2e/run.sh in headless Chromium).

use std::path::Path;

use crate::support::GATE;

/// `EYEFORGE_REQUIRE_E2E=1` runs the browser test (crates/serve/e2e/run.sh); otherwise it is
/// skipped with a message.
#[test]
fn browser_end_to_end() {
    let _alone = GATE.blocking_write();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("e2e/run.sh");
    if std::env::var("EYEFORGE_REQUIRE_E2E").as_deref() != Ok("1") {
        eprintln!(
            "skipped: browser end-to-end test (set EYEFORGE_REQUIRE_E2E=1 to run {})",
            script.display()
        );
        return;
    }
    let st = std::process::Command::new("bash")
        .arg(&script)
        .status()
        .unwrap();
    assert!(st.success(), "{} failed", script.display());
}
