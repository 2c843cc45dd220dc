//! Control-plane messages: runtime swap of the gain evaluator, and service heartbeats.

use serde::{Deserialize, Serialize};

use crate::header::Header;
use crate::sensor::wire_message;
use crate::validate::{check_finite, check_name, InvalidField};

/// A gain evaluator the gain service can run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum GainEvaluator {
    /// Ray casting on the local map (needs no model).
    RayCast,
    /// Learned gain MLP on the pooled map; `model_path` is an ONNX file on the gain service's host.
    LearnedMlp {
        /// Path of the ONNX model.
        model_path: String,
    },
    /// Learned gain CNN; `model_path` is an ONNX file on the gain service's host.
    LearnedCnn {
        /// Path of the ONNX model.
        model_path: String,
    },
}

impl GainEvaluator {
    pub(crate) fn check(&self, field: &str) -> Result<(), InvalidField> {
        match self {
            Self::RayCast => Ok(()),
            Self::LearnedMlp { model_path } | Self::LearnedCnn { model_path }
                if model_path.is_empty() =>
            {
                Err(InvalidField::new(format!("{field}.model_path"), "empty"))
            }
            _ => Ok(()),
        }
    }
}

/// Asks the gain service to switch evaluators; answered by a [`GainSwapAck`] with the same id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainSwapRequest {
    /// Sender's header.
    pub header: Header,
    /// Chosen by the sender; echoed in the acknowledgement.
    pub request_id: u64,
    /// The evaluator to switch to.
    pub evaluator: GainEvaluator,
}

impl GainSwapRequest {
    fn check(&self) -> Result<(), InvalidField> {
        self.evaluator.check("evaluator")
    }
}
wire_message!(GainSwapRequest, 30);

/// The answer to a swap request.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum SwapOutcome {
    /// The new evaluator scores every plan from `effective_from_plan_seq` on.
    Accepted {
        /// First plan scored by the new evaluator.
        effective_from_plan_seq: u64,
    },
    /// Not switched; the previous evaluator stays active.
    Refused {
        /// Why, e.g. "model file models/gain_cnn.onnx not found".
        reason: String,
    },
}

/// The gain service's acknowledgement of a [`GainSwapRequest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainSwapAck {
    /// The gain service's header.
    pub header: Header,
    /// The request answered.
    pub request_id: u64,
    /// Accepted or refused.
    pub outcome: SwapOutcome,
    /// The evaluator active after this answer.
    pub active: GainEvaluator,
}

impl GainSwapAck {
    fn check(&self) -> Result<(), InvalidField> {
        self.active.check("active")
    }
}
wire_message!(GainSwapAck, 31);

/// Life-cycle state in a [`Heartbeat`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum ServiceState {
    /// Started, waiting for its inputs.
    Starting,
    /// Working.
    Running,
    /// Working, but something is wrong.
    Degraded {
        /// What.
        reason: String,
    },
    /// Shutting down.
    Stopping,
}

/// A service's periodic health report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// Stamp = wall time.
    pub header: Header,
    /// The service's name, e.g. `mapper`.
    pub service: String,
    /// Its state.
    pub state: ServiceState,
    /// Seconds since the service started (wall clock).
    pub uptime_s: f64,
    /// Messages it received and decoded.
    pub messages_in: u64,
    /// Messages it published.
    pub messages_out: u64,
    /// Received messages dropped because they did not decode.
    pub decode_errors: u64,
}

impl Heartbeat {
    fn check(&self) -> Result<(), InvalidField> {
        check_name("service", &self.service, false)?;
        check_finite("uptime_s", self.uptime_s)
    }
}
wire_message!(Heartbeat, 40);
