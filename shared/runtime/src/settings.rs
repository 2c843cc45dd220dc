//! Settings of the runtime: the built-in defaults of every service section, loading them layered
//! under a deploy file (defaults → file → `VANTAGE_…` environment), and small validators whose errors
//! name the key.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;
use vantage_bus::Settings;
use vantage_core::motion::RobotProfile;

use vantage_msgs::GainEvaluator;

use crate::RuntimeError;

/// Built-in defaults of every runtime section; a deploy file overrides any key.
pub const RUNTIME_DEFAULTS_TOML: &str = r#"
[up]
host = "single"
services = ["sim-bridge", "mapper", "cropper", "sampler", "gain", "frontier", "tracker"]
listen_host = "127.0.0.1"
dial_host = "127.0.0.1"
base_port = 7450
remote_listen_host = ""
remote_base_port = 7460
remote_peers = []
remote_common_names = []
insecure_plain_tcp = false
time_budget_s = 600.0
end_on_complete = true
out = "out/up"
restart_backoff_s = 0.5
max_backoff_s = 8.0
max_restarts = 5
restart_window_s = 60.0
watchdog_s = 30.0

[robot]
profile = "paper"

[sim_bridge]
world = "maze"
seed = 0
size_m = 20.0
start = []
real_time_factor = 20.0
step_s = 0.01
odom_rate_hz = 50.0
clock_rate_hz = 10.0
cmd_timeout_s = 0.25
startup_scan_m = 2.0
paused_publish_period_s = 0.05

[mapper]
resolution_m = 0.2
width_m = 20.0
height_m = 20.0
origin_x_m = 0.0
origin_y_m = 0.0
snapshot_path = "out/mapper-snapshot.bin"
snapshot_period_s = 5.0
fusion = "log_odds"
hit_log_odds = 0.85
miss_log_odds = -0.4
min_log_odds = -2.0
max_log_odds = 3.5
# no_return_clear_m = 3.5   (metres a no-return beam clears; not set: up to each scan's range_max)
zero_is_no_return = false
# A whole map every this many scans; after the others only the changed cells (map_delta).
full_map_every = 25

[cropper]
local_map_cells = 0
min_frontier_cells = 3

[sampler]
kind = "uniform"
model_path = ""
samples = 10
max_tries = 0
seed = 0
latent_scale = 1.0

[gain]
evaluator = "raycast"
model_path = ""
models_dir = "models"

[frontier]
min_frontier_cells = 3

[ros2_bridge]
key_mode = "rmw_zenoh"
domain_id = 0
namespace = "/"
node_name = "vantage_bridge"
connect = ["tcp/127.0.0.1:7447"]
listen = []
scan_topic = "scan"
odom_topic = "odom"
cmd_vel_topic = "cmd_vel"
cmd_vel_stamped = true
base_frame = "base_link"
scan_from_base = [-0.032, 0.0, 0.0]
scan_stamp = "first_beam"
cmd_timeout_s = 0.5
input_timeout_s = 1.0
publish_views = true
view_prefix = "/vantage"
control_topic = "/vantage/control"
view_frame = "odom"
status_period_s = 1.0
map_period_s = 1.0
pose_source = "odometry"
map_topic = "map"
tf_topic = "tf"
map_frame = "map"
odom_frame = "odom"
slam_map_timeout_s = 15.0

[tracker]
goal_tolerance_m = 0.05
yaw_tolerance_rad = 0.05
stuck_threshold = 5
plan_timeout_s = 3.0
move_timeout_factor = 3.0
wait_for = ["sim-bridge", "mapper", "cropper", "sampler", "gain", "frontier"]
wait_for_timeout_s = 60.0
startup_grace_s = 1.0
status_period_s = 0.5
heartbeat_timeout_s = 3.0
autostart = true
return_to_start = false
home = []
"#;

/// Loads defaults → `deploy_file` → environment.
pub fn load(deploy_file: Option<&Path>) -> Result<Settings, RuntimeError> {
    let mut b = Settings::builder().defaults_toml(RUNTIME_DEFAULTS_TOML);
    if let Some(p) = deploy_file {
        b = b.file(p);
    }
    Ok(b.build()?)
}

/// Settings from TOML text only (tests): defaults → `toml`, no environment.
pub fn from_toml(toml: &str) -> Result<Settings, RuntimeError> {
    Ok(Settings::builder()
        .defaults_toml(RUNTIME_DEFAULTS_TOML)
        .toml(toml)
        .without_env()
        .build()?)
}

/// Reads section `key` into `T` (errors name the key).
pub fn section<T: DeserializeOwned>(settings: &Settings, key: &str) -> Result<T, RuntimeError> {
    Ok(settings.section(key)?)
}

/// Checks that `v` is finite and > 0.
pub fn positive(key: &str, v: f64) -> Result<f64, RuntimeError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(RuntimeError::config(
            key,
            format!("{v} is not a finite positive number"),
        ))
    }
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotSection {
    profile: String,
}

/// The robot profile named by `robot.profile`.
pub fn robot_profile(settings: &Settings) -> Result<RobotProfile, RuntimeError> {
    let r: RobotSection = section(settings, "robot")?;
    RobotProfile::by_name(&r.profile).ok_or_else(|| {
        RuntimeError::config(
            "robot.profile",
            format!("unknown profile {:?} ({})", r.profile, RobotProfile::NAMES),
        )
    })
}

/// What a deployment's planners see, from its settings: the mapper's resolution (m), the
/// cropper's L_t edge (cells; `cropper.local_map_cells`, 0 = twice the profile's range, at most
/// 100), and the profile's sensor (field of view in degrees, range in m). A service that loads a
/// learned model checks the model's card against it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanningGeometry {
    /// Map resolution (m per cell).
    pub resolution_m: f64,
    /// L_t edge (cells).
    pub local_map_cells: usize,
    /// Sensor field of view (degrees).
    pub fov_deg: f64,
    /// Sensor range (m).
    pub range_m: f64,
}

/// [`PlanningGeometry`] of `settings`.
pub fn planning_geometry(settings: &Settings) -> Result<PlanningGeometry, RuntimeError> {
    #[derive(Deserialize)]
    struct Mapper {
        resolution_m: f64,
    }
    #[derive(Deserialize)]
    struct Cropper {
        local_map_cells: usize,
    }
    let profile = robot_profile(settings)?;
    let m: Mapper = section(settings, "mapper")?;
    let c: Cropper = section(settings, "cropper")?;
    let res = positive("mapper.resolution_m", m.resolution_m)?;
    let cells = if c.local_map_cells == 0 {
        vantage_core::episode::local_map_cells(&profile, res).min(100)
    } else {
        c.local_map_cells
    };
    Ok(PlanningGeometry {
        resolution_m: res,
        local_map_cells: cells,
        fov_deg: profile.fov_deg,
        range_m: profile.range_m,
    })
}

/// The gain evaluator a user names (`gain.evaluator`, `vantage-ctl swap-gain`): `raycast`,
/// `gain_mlp:PATH` / `gain_cnn:PATH`, or a kind with a separate `model_path`.
pub fn parse_evaluator(kind: &str, model_path: &str) -> Result<GainEvaluator, String> {
    let (kind, inline) = kind
        .split_once(':')
        .map_or((kind, None), |(k, p)| (k, Some(p)));
    let path = inline.unwrap_or(model_path).to_string();
    match kind {
        "raycast" => Ok(GainEvaluator::RayCast),
        "gain_mlp" | "gain_cnn" if path.is_empty() => Err(format!("{kind} needs a model path")),
        "gain_mlp" => Ok(GainEvaluator::LearnedMlp { model_path: path }),
        "gain_cnn" => Ok(GainEvaluator::LearnedCnn { model_path: path }),
        other => Err(format!(
            "unknown evaluator {other:?} (raycast, gain_mlp, gain_cnn)"
        )),
    }
}
