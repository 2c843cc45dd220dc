//! The topic table: every topic's name, message type and iceoryx2 representation, and the one
//! function that builds keys (`vantage/<robot>/<topic>`).
//!
//! A [`Topic<T, R>`] ties a name to its message type `T` at compile time, so a service cannot
//! publish a scan on the map topic. `R` says how the topic travels when the deploy config puts it
//! on iceoryx2: [`Encoded`] (codec bytes in a shared-memory slice) or [`ZeroCopy`] (the fixed-shape
//! `#[repr(C)]` twin from `vantage_bus::fixed`). Over Zenoh and in memory every topic is codec bytes.

use std::marker::PhantomData;

use crate::control::{GainSwapAck, GainSwapRequest, Heartbeat};
use crate::map::{LocalMap, OccupancyGrid, OccupancyGridDelta};
use crate::plan::{ExploreRequest, NextBestView, Path, PlanRequest, PoseArray, TrackerStatus};
use crate::sensor::{Clock, LaserScan, Odometry, PoseStamped, Twist};
use crate::validate::{check_name, InvalidField};

/// First chunk of every key.
pub const KEY_ROOT: &str = "vantage";

/// Marker: over iceoryx2 the topic carries codec bytes in a shared-memory slice.
#[derive(Debug, Clone, Copy)]
pub struct Encoded;

/// Marker: over iceoryx2 the topic carries the fixed-shape `#[repr(C)]` twin of its message.
#[derive(Debug, Clone, Copy)]
pub struct ZeroCopy;

/// How a subscriber's queue treats the messages of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Events (scans, requests, answers): every message, in order, through a bounded queue; one
    /// that finds the queue full is dropped and counted.
    Every,
    /// State (map, odometry, clock, status): only the newest value matters; a new message replaces
    /// an unread older one, so a slow subscriber never works through stale state.
    Latest,
}

/// A typed topic: its name (the last key chunk; on a topic keyed by its sender, the one before the
/// sender's), message type `T`, iceoryx2 representation `R` and how subscribers queue its
/// messages.
pub struct Topic<T, R = Encoded> {
    name: &'static str,
    delivery: Delivery,
    sender: Option<fn(&T) -> &str>,
    _types: PhantomData<fn() -> (T, R)>,
}

impl<T, R> Clone for Topic<T, R> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T, R> Copy for Topic<T, R> {}

impl<T, R> std::fmt::Debug for Topic<T, R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Topic({})", self.name)
    }
}

impl<T, R> Topic<T, R> {
    /// An event topic ([`Delivery::Every`]) with the given name (a key chunk: `[a-z0-9_]`).
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            delivery: Delivery::Every,
            sender: None,
            _types: PhantomData,
        }
    }

    /// A state topic ([`Delivery::Latest`]): subscribers keep only its newest message.
    pub const fn state(name: &'static str) -> Self {
        Self {
            name,
            delivery: Delivery::Latest,
            sender: None,
            _types: PhantomData,
        }
    }

    /// The same topic keyed by its sender: each sender publishes on its own key
    /// `vantage/<robot>/<name>/<sender>` ([`Topic::sender_key`]), where `sender(msg)` names it, so
    /// that an access control between hosts can allow a host one sender's key and not another's.
    /// Subscribers take every sender's key and drop a message whose content names another sender
    /// than its key (one host cannot speak in another's name by the payload alone).
    pub const fn keyed_by_sender(self, sender: fn(&T) -> &str) -> Self {
        Self {
            sender: Some(sender),
            ..self
        }
    }

    /// How a message of this topic names its sender, where the topic is keyed by its sender
    /// ([`Topic::keyed_by_sender`]); `None` for every other topic.
    pub fn sender_fn(&self) -> Option<fn(&T) -> &str> {
        self.sender
    }

    /// The key of one sender of a sender-keyed topic: `vantage/<robot>/<name>/<sender>`; the
    /// sender must be one key chunk (`[A-Za-z0-9_-]`, 1..=32 bytes, as a heartbeat's service name).
    pub fn sender_key(&self, robot_id: &str, sender: &str) -> Result<String, InvalidField> {
        check_name("sender", sender, false)?;
        Ok(topic_key(robot_id, &format!("{}/{sender}", self.name)))
    }

    /// The key expression that takes every sender of this topic: `vantage/<robot>/<name>/*`.
    pub fn every_sender_key(&self, robot_id: &str) -> String {
        topic_key(robot_id, &format!("{}/*", self.name))
    }

    /// How subscribers queue this topic's messages.
    pub fn delivery(&self) -> Delivery {
        self.delivery
    }

    /// The topic's name, e.g. `local_map`; the key in the deploy config's `[bus.topics]` table.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The full key for a robot: `vantage/<robot>/<name>` (a sender-keyed topic's senders add
    /// their own chunk over Zenoh: [`Topic::sender_key`]).
    pub fn key(&self, robot_id: &str) -> String {
        topic_key(robot_id, self.name)
    }
}

/// Builds `vantage/<robot>/<topic>`: the only place keys are made.
pub fn topic_key(robot_id: &str, topic: &str) -> String {
    format!("{KEY_ROOT}/{robot_id}/{topic}")
}

/// Builds the liveliness key of a service: `vantage/<robot>/alive/<service>`.
pub fn liveliness_key(robot_id: &str, service: &str) -> String {
    format!("{KEY_ROOT}/{robot_id}/alive/{service}")
}

/// Builds the key of a follower's liveliness token on a topic:
/// `vantage/<robot>/follows/<topic>/<follower>` (a map subscriber declares one once it listens, so
/// that the mapper sends it the whole map at once); `follower` must be one key chunk.
pub fn follower_key(robot_id: &str, topic: &str, follower: &str) -> Result<String, InvalidField> {
    check_name("follower", follower, false)?;
    Ok(format!("{}{follower}", followers_prefix(robot_id, topic)))
}

/// What every follower key of a topic starts with: `vantage/<robot>/follows/<topic>/`.
pub fn followers_prefix(robot_id: &str, topic: &str) -> String {
    format!("{KEY_ROOT}/{robot_id}/follows/{topic}/")
}

/// Checks a robot id: `[A-Za-z0-9_-]`, 1..=32 bytes, so it is one key chunk and fits a fixed header.
pub fn validate_robot_id(robot_id: &str) -> Result<(), InvalidField> {
    check_name("robot_id", robot_id, false)
}

/// Scans from the sim bridge (or robot bridge) to the mapper.
pub const SCAN: Topic<LaserScan, ZeroCopy> = Topic::new("scan");
/// Robot pose + velocity.
pub const ODOM: Topic<Odometry> = Topic::state("odom");
/// Simulated time.
pub const CLOCK: Topic<Clock> = Topic::state("clock");
/// The full occupancy map.
pub const MAP: Topic<OccupancyGrid> = Topic::state("map");
/// Map deltas between full maps.
pub const MAP_DELTA: Topic<OccupancyGridDelta> = Topic::new("map_delta");
/// The local map L_t, cropper → sampler / gain.
pub const LOCAL_MAP: Topic<LocalMap, ZeroCopy> = Topic::new("local_map");
/// Candidate poses, sampler → gain.
pub const CANDIDATES: Topic<PoseArray> = Topic::new("candidates");
/// The chosen next-best view, gain → tracker.
pub const NEXT_BEST_VIEW: Topic<NextBestView> = Topic::new("next_best_view");
/// Frontier path, frontier planner → tracker.
pub const GLOBAL_PATH: Topic<Path> = Topic::new("global_path");
/// Velocity commands, tracker → bridge.
pub const CMD_VEL: Topic<Twist> = Topic::state("cmd_vel");
/// Pose commands (teleport in the paper preset), tracker → bridge.
pub const CMD_POSE: Topic<PoseStamped> = Topic::new("cmd_pose");
/// Plan triggers, tracker / cropper → sampler, frontier.
pub const PLAN_REQUEST: Topic<PlanRequest> = Topic::new("plan_request");
/// Gain evaluator swap requests → gain.
pub const GAIN_SWAP_REQUEST: Topic<GainSwapRequest> = Topic::new("gain_swap_request");
/// Gain evaluator swap answers, gain →.
pub const GAIN_SWAP_ACK: Topic<GainSwapAck> = Topic::new("gain_swap_ack");
/// Tracker progress.
pub const TRACKER_STATUS: Topic<TrackerStatus> = Topic::state("tracker_status");
/// Operators' start / stop / resume requests (`vantage-ctl explore`, the ROS 2 bridge's control
/// topic) to the tracker.
pub const EXPLORE_REQUEST: Topic<ExploreRequest> = Topic::new("explore_request");
/// Heartbeats of every service, each on its own key `vantage/<robot>/health/<service>` (so that
/// the robot's access control accepts from the laptop only the laptop's services' heartbeats).
pub const HEALTH: Topic<Heartbeat> = Topic::new("health").keyed_by_sender(heartbeat_sender);

/// The service a heartbeat speaks for: the sender of [`HEALTH`].
fn heartbeat_sender(h: &Heartbeat) -> &str {
    &h.service
}

/// Names of every topic above, for validating the deploy config's `[bus.topics]` table.
pub const ALL_TOPIC_NAMES: &[&str] = &[
    "scan",
    "odom",
    "clock",
    "map",
    "map_delta",
    "local_map",
    "candidates",
    "next_best_view",
    "global_path",
    "cmd_vel",
    "cmd_pose",
    "plan_request",
    "gain_swap_request",
    "gain_swap_ack",
    "tracker_status",
    "explore_request",
    "health",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_namespaced_per_robot() {
        assert_eq!(LOCAL_MAP.key("tb3_1"), "vantage/tb3_1/local_map");
        assert_eq!(liveliness_key("r", "mapper"), "vantage/r/alive/mapper");
    }

    #[test]
    fn state_topics_keep_the_latest_value_and_events_every_message() {
        for latest in [
            MAP.delivery(),
            ODOM.delivery(),
            CLOCK.delivery(),
            CMD_VEL.delivery(),
            TRACKER_STATUS.delivery(),
        ] {
            assert_eq!(latest, Delivery::Latest);
        }
        for every in [
            SCAN.delivery(),
            PLAN_REQUEST.delivery(),
            NEXT_BEST_VIEW.delivery(),
            MAP_DELTA.delivery(),
            CMD_POSE.delivery(),
        ] {
            assert_eq!(every, Delivery::Every);
        }
    }

    #[test]
    fn topic_names_are_unique_and_listed() {
        let mut names = ALL_TOPIC_NAMES.to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ALL_TOPIC_NAMES.len());
        for t in [
            SCAN.name(),
            LOCAL_MAP.name(),
            MAP.name(),
            HEALTH.name(),
            CMD_VEL.name(),
        ] {
            assert!(
                ALL_TOPIC_NAMES.contains(&t),
                "{t} missing from ALL_TOPIC_NAMES"
            );
        }
    }

    #[test]
    fn heartbeats_are_keyed_by_their_service_and_nothing_else_is() {
        let beat = crate::fixtures::heartbeat("tb3", 1);
        let named = HEALTH.sender_fn().expect("health is keyed by its sender");
        assert_eq!(named(&beat), "mapper");
        assert_eq!(
            HEALTH.sender_key("tb3", "mapper").expect("key"),
            "vantage/tb3/health/mapper"
        );
        assert_eq!(HEALTH.every_sender_key("tb3"), "vantage/tb3/health/*");
        for bad in ["", "a/b", "*", "**", "$*", &"x".repeat(33)] {
            let err = HEALTH.sender_key("tb3", bad).expect_err(bad);
            assert_eq!(err.field, "sender");
        }
        assert!(SCAN.sender_fn().is_none() && CMD_VEL.sender_fn().is_none());
        assert!(MAP.sender_fn().is_none() && NEXT_BEST_VIEW.sender_fn().is_none());
    }

    #[test]
    fn robot_ids_that_would_break_keys_are_refused() {
        assert!(validate_robot_id("tb3-1_a").is_ok());
        for bad in ["", "a/b", "r*", "r$", "r?", "r#", &"x".repeat(33)] {
            let err = validate_robot_id(bad).expect_err(bad);
            assert_eq!(err.field, "robot_id");
        }
    }
}
