//! SIGTERM and SIGINT trigger the shutdown signal (own test binary: signals are process-wide).

use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_then_sigint_trigger_shutdown() {
    for sig in ["-TERM", "-INT"] {
        let shutdown = vantage_bus::shutdown_on_signals().expect("install handlers");
        assert!(!shutdown.is_triggered());
        let status = std::process::Command::new("kill")
            .args([sig, &std::process::id().to_string()])
            .status()
            .expect("run kill");
        assert!(status.success());
        tokio::time::timeout(Duration::from_secs(5), shutdown.wait())
            .await
            .unwrap_or_else(|_| panic!("{sig} did not trigger shutdown"));
        assert!(shutdown.is_triggered());
    }
}
