//! `vantage up --record FILE.mcap` and `--view [HOST:PORT]`: what crosses this host's bus, as
//! ROS 2 messages, to `vantage-record`'s recorder (an MCAP file, a Foxglove live view). The
//! recorder has its own thread and a bounded queue: a slow disk drops recorded messages, never a
//! plan, and this task only converts.
//!
//! Stamps are the messages' own (run seconds: simulated time with the sim bridge, the robot's
//! clock behind the ROS 2 bridge). Frames: `map` for the map and every plan, `base_link` for the
//! body (`/tf` `map → base_link` from odometry), `base_scan` for scans (`/tf` `map → base_scan`
//! from each scan's sensor pose).

use std::sync::Arc;

use serde_json::json;
use tokio::task::JoinHandle;
use vantage_bus::{Bus, BusError};
use vantage_msgs::topics;
use vantage_record::{topics as rec, RecordError, RecordStats, Recorder};
use vantage_ros2::convert::{
    header, ros_map, ros_odometry, ros_path, ros_pose, ros_pose_array, ros_scan, ros_tf, ros_twist,
};
use vantage_ros2::msg as ros;

use crate::convert::known_cells;

/// The recording task of a `vantage up` run.
pub struct UpRecorder {
    recorder: Arc<Recorder>,
    task: JoinHandle<()>,
}

impl UpRecorder {
    /// Subscribes to the run's topics and records them; `run_info` (JSON: world, deploy, host,
    /// `explorable_cells` where a ground truth has them) goes first, as `/vantage/run`.
    pub async fn start(
        bus: Bus,
        recorder: Recorder,
        run_info: serde_json::Value,
    ) -> Result<Self, BusError> {
        let explorable = run_info
            .get("explorable_cells")
            .and_then(serde_json::Value::as_u64)
            .filter(|n| *n > 0);
        let mut maps = crate::map_stream::MapStream::subscribe(&bus).await?;
        let mut odoms = bus.subscriber(topics::ODOM).await?;
        let mut scans = bus.subscriber(topics::SCAN).await?;
        let mut cands = bus.subscriber(topics::CANDIDATES).await?;
        let mut nbvs = bus.subscriber(topics::NEXT_BEST_VIEW).await?;
        let mut paths = bus.subscriber(topics::GLOBAL_PATH).await?;
        let mut cmds = bus.subscriber(topics::CMD_VEL).await?;
        let mut statuses = bus.subscriber(topics::TRACKER_STATUS).await?;
        let recorder = Arc::new(recorder);
        recorder.log_text(rec::RUN, 0.0, run_info.to_string());
        let r = recorder.clone();
        let task = tokio::spawn(async move {
            let _bus = bus;
            let mut known = None::<(f64, usize)>;
            let mut exploration = None::<&'static str>;
            loop {
                tokio::select! {
                    m = maps.recv() => {
                        let Some(m) = m else { break };
                        let t = m.header.stamp.time_s;
                        r.log(rec::MAP, t, &ros_map(&m, header(t, rec::MAP_FRAME)));
                        let k = known_cells(&m);
                        if known.is_none_or(|(_, last)| last != k) {
                            known = Some((t, k));
                            let fraction = explorable.map(|e| k as f64 / e as f64);
                            if let Some(f) = fraction {
                                r.log(rec::EXPLORED_FRACTION, t, &ros::Float64 { data: f });
                            }
                            r.log_text(rec::STATUS, t, status(t, exploration, k, explorable, fraction));
                        }
                    }
                    o = odoms.recv() => {
                        let Some(o) = o else { break };
                        let t = o.header.stamp.time_s;
                        r.log(rec::ODOM, t, &ros_odometry(&o, header(t, rec::MAP_FRAME)));
                        r.log(rec::TF, t, &ros_tf(&o.map_from_robot, header(t, rec::MAP_FRAME), rec::BODY_FRAME));
                    }
                    s = scans.recv() => {
                        let Some(s) = s else { break };
                        let t = s.header.stamp.time_s;
                        r.log(rec::TF, t, &ros_tf(&s.map_from_sensor, header(t, rec::MAP_FRAME), rec::SCAN_FRAME));
                        r.log(rec::SCAN, t, &ros_scan(&s, header(t, rec::SCAN_FRAME)));
                    }
                    c = cands.recv() => {
                        let Some(c) = c else { break };
                        let t = c.header.stamp.time_s;
                        r.log(rec::CANDIDATES, t, &ros_pose_array(&c, header(t, rec::MAP_FRAME)));
                    }
                    n = nbvs.recv() => {
                        let Some(n) = n else { break };
                        let t = n.header.stamp.time_s;
                        let goal = ros::PoseStamped { header: header(t, rec::MAP_FRAME), pose: ros_pose(&n.map_from_goal) };
                        r.log(rec::NEXT_BEST_VIEW, t, &goal);
                    }
                    p = paths.recv() => {
                        let Some(p) = p else { break };
                        let t = p.header.stamp.time_s;
                        r.log(rec::GLOBAL_PATH, t, &ros_path(&p, header(t, rec::MAP_FRAME)));
                    }
                    c = cmds.recv() => {
                        let Some(c) = c else { break };
                        let t = c.header.stamp.time_s;
                        r.log(rec::CMD_VEL, t, &ros_twist(&c, header(t, rec::BODY_FRAME)));
                    }
                    s = statuses.recv() => {
                        let Some(s) = s else { break };
                        let word = s.exploration.word();
                        if exploration != Some(word) {
                            exploration = Some(word);
                            let t = s.header.stamp.time_s;
                            let k = known.map_or(0, |(_, k)| k);
                            let fraction = explorable.map(|e| k as f64 / e as f64);
                            r.log_text(rec::STATUS, t, status(t, exploration, k, explorable, fraction));
                        }
                    }
                }
            }
        });
        Ok(Self { recorder, task })
    }

    /// Stops recording: `metrics` (the run's summary, where this host wrote one) goes last, as
    /// `/vantage/metrics` at `end_s`; then the file is closed and the live view stopped.
    pub async fn finish(
        self,
        end_s: f64,
        metrics: Option<&serde_json::Value>,
    ) -> Result<RecordStats, RecordError> {
        self.task.abort();
        let _ = self.task.await;
        if let Some(m) = metrics {
            self.recorder.log_text(rec::METRICS, end_s, m.to_string());
        }
        let recorder = Arc::try_unwrap(self.recorder).map_err(|_| {
            RecordError::Thread("the recording task still holds the recorder".into())
        })?;
        tokio::task::spawn_blocking(move || recorder.finish())
            .await
            .map_err(|e| RecordError::Thread(e.to_string()))?
    }
}

/// The `/vantage/status` JSON of a recording.
fn status(
    t: f64,
    exploration: Option<&str>,
    known: usize,
    explorable: Option<u64>,
    fraction: Option<f64>,
) -> String {
    json!({
        "time_s": t,
        "exploration": exploration,
        "known_cells": known,
        "explorable_cells": explorable,
        "explored_fraction": fraction,
    })
    .to_string()
}
