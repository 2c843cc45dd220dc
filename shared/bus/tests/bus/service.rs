//! The service lifecycle over the in-memory bus: a service runs, is alive, beats, answers, and
//! stops on the shutdown signal; one that ignores the signal is reported after the grace period.

use std::time::Duration;

use vantage_bus::{
    run_service, shutdown_channel, Bus, MemoryHub, Service, ServiceContext, ServiceError,
    ServicePorts, Settings,
};
use vantage_msgs::{fixtures as fx, topics, Odometry};

/// Turns every velocity command into an odometry message (a toy bridge).
struct Echo;

impl Service for Echo {
    fn name(&self) -> &str {
        "echo"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![topics::CMD_VEL.name()],
            publishes: vec![topics::ODOM.name()],
            waits_for: vec![],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let mut cmd = ctx.bus.subscriber(topics::CMD_VEL).await?;
        let odom = ctx.bus.publisher(topics::ODOM).await?;
        loop {
            tokio::select! {
                _ = ctx.shutdown.wait() => return Ok(()),
                msg = cmd.recv() => {
                    let Some(twist) = msg else { return Ok(()) };
                    let mut o = fx::odometry(ctx.bus.robot_id(), twist.header.seq);
                    o.linear_mps = twist.linear_mps;
                    odom.publish(&o)?;
                }
            }
        }
    }
}

/// Never looks at the shutdown signal.
struct Stubborn;

impl Service for Stubborn {
    fn name(&self) -> &str {
        "stubborn"
    }

    async fn run(self, _ctx: ServiceContext) -> Result<(), ServiceError> {
        tokio::time::sleep(Duration::from_secs(3600)).await;
        Ok(())
    }
}

async fn memory_bus(hub: &MemoryHub, extra: &str) -> Bus {
    let cfg = Settings::builder()
        .toml(&format!("[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"memory\"\nhealth_period_s = 0.05\n{extra}"))
        .without_env()
        .build()
        .and_then(|s| s.bus())
        .expect("config");
    Bus::open_with_hub(cfg, "test", hub.clone())
        .await
        .expect("bus")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_service_runs_beats_answers_and_stops_on_shutdown() {
    let hub = MemoryHub::new();
    let bus = memory_bus(&hub, "").await;
    let probe = memory_bus(&hub, "").await;
    let mut health = probe.subscriber(topics::HEALTH).await.expect("sub");
    let mut odom = probe.subscriber(topics::ODOM).await.expect("sub");
    let cmd = probe.publisher(topics::CMD_VEL).await.expect("pub");

    let (trigger, shutdown) = shutdown_channel();
    let task = tokio::spawn(run_service(Echo, bus, shutdown));

    let beat = health
        .recv_timeout(Duration::from_secs(5))
        .await
        .expect("heartbeat");
    assert_eq!(beat.service, "echo");
    assert_eq!(
        probe.alive_services(Duration::ZERO).await.expect("alive"),
        ["echo"]
    );

    // The echo's subscriber exists once it has beaten at least once and is alive; retry briefly.
    let got: Odometry = loop {
        cmd.publish(&fx::twist("tb3", 7)).expect("publish");
        if let Some(o) = odom.recv_timeout(Duration::from_millis(50)).await {
            break o;
        }
    };
    assert_eq!(
        (got.header.seq, got.linear_mps),
        (7, fx::twist("tb3", 7).linear_mps)
    );

    trigger.trigger();
    let result = tokio::time::timeout(Duration::from_secs(5), task)
        .await
        .expect("stopped in time")
        .expect("join");
    assert!(result.is_ok(), "{result:?}");
    assert!(
        probe
            .alive_services(Duration::ZERO)
            .await
            .expect("alive")
            .is_empty(),
        "token withdrawn on stop"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_service_that_ignores_shutdown_is_reported_after_the_grace_period() {
    let hub = MemoryHub::new();
    let bus = memory_bus(&hub, "stop_grace_s = 0.1\n").await;
    let (trigger, shutdown) = shutdown_channel();
    let task = tokio::spawn(run_service(Stubborn, bus, shutdown));
    tokio::time::sleep(Duration::from_millis(50)).await;
    trigger.trigger();
    let result = tokio::time::timeout(Duration::from_secs(5), task)
        .await
        .expect("returned")
        .expect("join");
    match result {
        Err(ServiceError::StopTimeout { service, grace_s }) => {
            assert_eq!((service.as_str(), grace_s), ("stubborn", 0.1))
        }
        other => panic!("expected StopTimeout, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dropping_the_trigger_counts_as_shutdown() {
    let (trigger, shutdown) = shutdown_channel();
    assert!(!shutdown.is_triggered());
    drop(trigger);
    assert!(shutdown.is_triggered());
    tokio::time::timeout(Duration::from_secs(1), shutdown.wait())
        .await
        .expect("wait returns");
}
