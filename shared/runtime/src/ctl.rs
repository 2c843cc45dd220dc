//! `vantage-ctl`: talks to a running deployment as one more Zenoh peer (it dials every service the
//! deploy file lists). `swap-gain` asks the gain service to switch evaluators and prints the
//! acknowledgement; `explore` starts, stops or resumes the exploration (acknowledged by the
//! tracker's status); `status` prints where the exploration stands and where the robot is;
//! `inject` publishes malformed bytes on every topic it can (fault injection).

use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vantage_bus::{Bus, BusError, Carrier};
use vantage_msgs::{
    encode, fixtures, frames, topics, ExploreCommand, ExploreRequest, GainSwapAck, GainSwapRequest,
    Header, Odometry, Stamp, SwapOutcome, Topic, TrackerStatus, WireMessage, WIRE_VERSION,
};

use crate::deploy::client_settings;
use crate::settings::parse_evaluator;

/// Opens a client bus for `deploy`.
pub async fn client_bus(deploy: &Path, node: &str) -> anyhow::Result<Bus> {
    let (s, _) = client_settings(deploy)?;
    Ok(Bus::open(crate::access::host_bus(&s)?, node).await?)
}

/// Sends a swap request until it is answered (or `timeout`); the answer.
pub async fn swap_gain(
    bus: &Bus,
    evaluator: &str,
    timeout: Duration,
) -> anyhow::Result<GainSwapAck> {
    let evaluator = parse_evaluator(evaluator, "").map_err(anyhow::Error::msg)?;
    let mut acks = bus.subscriber(topics::GAIN_SWAP_ACK).await?;
    let req_pub = bus.publisher(topics::GAIN_SWAP_REQUEST).await?;
    let id = request_id();
    let req = GainSwapRequest {
        header: Header::new(bus.robot_id(), id, Stamp::wall(0.0), frames::MAP),
        request_id: id,
        evaluator,
    };
    let answer = request_until(&req_pub, &req, &mut acks, |a| a.request_id == id, timeout).await?;
    answer.ok_or_else(|| {
        anyhow::anyhow!(
            "no acknowledgement from the gain service within {:.0} s",
            timeout.as_secs_f64()
        )
    })
}

/// Publishes `req` (after a moment for the subscriptions to match) and again every
/// [`RESEND_PERIOD`] until a message on `answers` satisfies `is_answer`, or `timeout`; that
/// answer, or `None`.
async fn request_until<Q: WireMessage, A: WireMessage>(
    publisher: &vantage_bus::Publisher<Q>,
    req: &Q,
    answers: &mut vantage_bus::Subscriber<A>,
    is_answer: impl Fn(&A) -> bool,
    timeout: Duration,
) -> anyhow::Result<Option<A>> {
    let t0 = Instant::now();
    tokio::time::sleep(Duration::from_millis(400)).await;
    while t0.elapsed() < timeout {
        publisher.publish(req)?;
        let until = Instant::now() + RESEND_PERIOD;
        while Instant::now() < until {
            if let Some(a) = answers.recv_timeout(until - Instant::now()).await {
                if is_answer(&a) {
                    return Ok(Some(a));
                }
            }
        }
    }
    Ok(None)
}

/// How long a client waits for an answer before it sends its request again.
const RESEND_PERIOD: Duration = Duration::from_millis(600);

/// A request id from the wall clock (nanoseconds; never 0).
fn request_id() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(1)
        .max(1)
}

/// Sends an exploration `command` to the tracker until a status of the tracker acknowledges it
/// (its request id), or `timeout`; that status. The tracker takes these requests only from this
/// robot's own host (the access control of a split deployment: see docs/security.md) or from the
/// ROS 2 bridge's control topic.
pub async fn explore(
    bus: &Bus,
    command: ExploreCommand,
    timeout: Duration,
) -> anyhow::Result<TrackerStatus> {
    let mut statuses = bus.subscriber(topics::TRACKER_STATUS).await?;
    let req_pub = bus.publisher(topics::EXPLORE_REQUEST).await?;
    let id = request_id();
    let req = ExploreRequest {
        header: Header::new(bus.robot_id(), id, Stamp::wall(0.0), frames::MAP),
        request_id: id,
        command,
    };
    let answer = request_until(
        &req_pub,
        &req,
        &mut statuses,
        |st| st.request_id == id,
        timeout,
    )
    .await?;
    answer.ok_or_else(|| {
        anyhow::anyhow!(
            "the tracker did not acknowledge the {command:?} request within {:.0} s (is the deployment up, \
             and is this the robot's host? requests from another host are refused)",
            timeout.as_secs_f64()
        )
    })
}

/// The tracker's next status and the latest odometry (if any arrives with it) within `timeout`.
pub async fn status(
    bus: &Bus,
    timeout: Duration,
) -> anyhow::Result<(TrackerStatus, Option<Odometry>)> {
    let mut statuses = bus.subscriber(topics::TRACKER_STATUS).await?;
    let mut odoms = bus.subscriber(topics::ODOM).await?;
    let Some(st) = statuses.recv_timeout(timeout).await else {
        anyhow::bail!(
            "no status from the tracker within {:.0} s (is the deployment up?)",
            timeout.as_secs_f64()
        );
    };
    let odom = odoms.recv_timeout(Duration::from_millis(500)).await;
    Ok((st, odom))
}

/// One line for a person: `<exploration> plan=<seq> state=<state> distance_to_goal_m=<m>
/// stuck_moves=<n> request=<id>`, then ` pose=<x>,<y>,<yaw> sim_time_s=<t>` where an odometry
/// came (map frame, metres and radians).
pub fn status_line(st: &TrackerStatus, odom: Option<&Odometry>) -> String {
    let mut line = format!(
        "{} plan={} state={:?} distance_to_goal_m={:.2} stuck_moves={} request={}",
        st.exploration.word(),
        st.plan_seq,
        st.state,
        st.distance_to_goal_m,
        st.stuck_moves,
        st.request_id
    );
    if let Some(o) = odom {
        let p = &o.map_from_robot;
        line.push_str(&format!(
            " pose={:.3},{:.3},{:.3} sim_time_s={:.2}",
            p.translation.x,
            p.translation.y,
            p.rotation.angle(),
            o.header.stamp.time_s
        ));
    }
    line
}

/// Whether an acknowledgement accepted the swap.
pub fn accepted(a: &GainSwapAck) -> bool {
    matches!(a.outcome, SwapOutcome::Accepted { .. })
}

/// Malformed variants of a valid encoding `good` of type id `id`.
fn bad_payloads(good: &[u8], rng: &mut ChaCha8Rng) -> Vec<Vec<u8>> {
    let mut v: Vec<Vec<u8>> = vec![Vec::new(), vec![b'V'], b"VT".to_vec()];
    for len in [1usize, 3, 4, 17, 200, 5000] {
        v.push((0..len).map(|_| rng.gen()).collect());
    }
    let mut wrong_version = good.to_vec();
    wrong_version[2] = WIRE_VERSION.wrapping_add(1);
    v.push(wrong_version);
    let mut wrong_type = good.to_vec();
    wrong_type[3] = wrong_type[3].wrapping_add(1);
    v.push(wrong_type);
    for cut in [good.len() / 2, good.len().saturating_sub(1), 5] {
        if cut < good.len() {
            v.push(good[..cut].to_vec());
        }
    }
    let mut random_body = good[..4].to_vec();
    random_body.extend((0..good.len().max(8)).map(|_| rng.gen::<u8>()));
    v.push(random_body);
    let mut trailing = good.to_vec();
    trailing.extend_from_slice(&[0xde, 0xad]);
    v.push(trailing);
    v
}

async fn inject_topic<T: WireMessage, R: Carrier<T>>(
    bus: &Bus,
    topic: Topic<T, R>,
    sample: T,
    rounds: usize,
    rng: &mut ChaCha8Rng,
    report: &mut Vec<String>,
) -> anyhow::Result<usize> {
    let raw = match bus.raw_publisher(topic).await {
        Ok(r) => r,
        Err(BusError::RawNotSupported { key }) => {
            report.push(format!("{key}: skipped (iceoryx2 fixed-shape payload)"));
            return Ok(0);
        }
        Err(e) => return Err(e.into()),
    };
    tokio::time::sleep(Duration::from_millis(300)).await;
    let good = encode(&sample);
    let mut n = 0;
    for _ in 0..rounds {
        for p in bad_payloads(&good, rng) {
            raw.publish_bytes(&p)?;
            n += 1;
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    report.push(format!(
        "{}: {n} malformed messages over {}",
        raw.key(),
        bus.transport_of(topic)
    ));
    Ok(n)
}

/// Publishes `rounds` rounds of malformed messages on every topic; returns one line per topic.
pub async fn inject(bus: &Bus, rounds: usize, seed: u64) -> anyhow::Result<Vec<String>> {
    let r = bus.robot_id().to_string();
    let r = r.as_str();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut report = Vec::new();
    inject_topic(
        bus,
        topics::SCAN,
        fixtures::laser_scan(r, 0, 59),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::ODOM,
        fixtures::odometry(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::CLOCK,
        fixtures::clock(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::MAP,
        fixtures::occupancy_grid(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::MAP_DELTA,
        fixtures::occupancy_grid_delta(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::LOCAL_MAP,
        fixtures::local_map(r, 0, 50, 50),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::CANDIDATES,
        fixtures::pose_array(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::NEXT_BEST_VIEW,
        fixtures::next_best_view(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::GLOBAL_PATH,
        fixtures::path(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::CMD_VEL,
        fixtures::twist(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::CMD_POSE,
        fixtures::pose_stamped(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::EXPLORE_REQUEST,
        fixtures::explore_request(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::PLAN_REQUEST,
        fixtures::plan_request(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::GAIN_SWAP_REQUEST,
        fixtures::gain_swap_request(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::GAIN_SWAP_ACK,
        fixtures::gain_swap_ack(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::TRACKER_STATUS,
        fixtures::tracker_status(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    inject_topic(
        bus,
        topics::HEALTH,
        fixtures::heartbeat(r, 0),
        rounds,
        &mut rng,
        &mut report,
    )
    .await?;
    Ok(report)
}
