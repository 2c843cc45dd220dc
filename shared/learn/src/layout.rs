//! Input layouts: how a local map and a candidate view become the numbers a network takes.
//!
//! A card's `input_layout_version` names one of these. [`LAYOUT_ORIGINAL_V1`] is the convention of the
//! authors' Python code (docs/original-code.md §8.1), which their published weights were trained on:
//!
//! * positions are robot-relative offsets `(dx, dy)` in **voxels** (0.2 m), in the map's index frame
//!   (x = first index); yaw is the **absolute** target yaw in radians (world frame, 0 along +x);
//! * the *condition* is 200 values: the 50×50 local map max-pooled to 10×10 blocks (occupied > unknown >
//!   free), row-major (block `k = 10·ii + jj`, ii = x block), one-hot as `[free flags (100), occupied
//!   flags (100)]` (unknown = both 0);
//! * G takes `concat([r, θ, ψ], condition)` ([`coord_transform`]);
//! * the CNN takes the 25×25 down-sampled map (2×2 blocks, same priority, raw values 0 free / 1
//!   occupied / 2 unknown, rows = x) as `(N, 1, 25, 25)` and the pose `[dx, dy, cos yaw, sin yaw]`
//!   ([`cnn_pose_features`]);
//! * imitation takes the condition alone and returns `(dx, dy, yaw)`.
//!
//! Nothing is normalised. The map encodings themselves live in the core crate (they need the grid);
//! this module holds the per-candidate parts and the sizes.

/// The original Python code's input convention (see the module doc).
pub const LAYOUT_ORIGINAL_V1: &str = "original-v1";

/// Values in the one-hot map condition.
pub const CONDITION_LEN: usize = 200;
/// Values of G's pose part `(r, θ, ψ)`.
pub const GAIN_MLP_POSE_LEN: usize = 3;
/// Values per sample of G's input.
pub const GAIN_MLP_INPUT_LEN: usize = GAIN_MLP_POSE_LEN + CONDITION_LEN;
/// Side of the CNN's down-sampled map, in blocks.
pub const CNN_MAP_SIDE: usize = 25;
/// Values of the CNN's pose input.
pub const CNN_POSE_LEN: usize = 4;
/// Values of an imitation output `(dx, dy, yaw)`.
pub const VIEW_LEN: usize = 3;

/// The original `coord_transform`: `(r, θ, ψ)` with `r = √(dx² + dy²)` (voxels), `θ = atan2(dy, dx)`
/// (rad, in (−π, π]) and `ψ = yaw − θ`, reduced by 2π once if ≥ 2π and not otherwise wrapped
/// (so ψ ∈ (−π, 3π), as the network was trained).
pub fn coord_transform(dx_vox: f64, dy_vox: f64, yaw_rad: f64) -> [f64; 3] {
    vantage_core::encoding::gain_mlp_pose(dx_vox, dy_vox, yaw_rad)
}

/// Appends one G input row (`[r, θ, ψ]` then the condition) to `out`.
///
/// `condition` must hold [`CONDITION_LEN`] values; a shorter or longer one gives a row of another
/// length, which [`crate::LearnedModel::run`] then refuses.
pub fn push_gain_mlp_row(
    out: &mut Vec<f32>,
    dx_vox: f64,
    dy_vox: f64,
    yaw_rad: f64,
    condition: &[f32],
) {
    out.extend(
        coord_transform(dx_vox, dy_vox, yaw_rad)
            .iter()
            .map(|&v| v as f32),
    );
    out.extend_from_slice(condition);
}

/// The CNN's pose input `[dx, dy, cos yaw, sin yaw]` (voxels, voxels, −, −).
pub fn cnn_pose_features(dx_vox: f64, dy_vox: f64, yaw_rad: f64) -> [f32; CNN_POSE_LEN] {
    [
        dx_vox as f32,
        dy_vox as f32,
        yaw_rad.cos() as f32,
        yaw_rad.sin() as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn coord_transform_wraps_psi_once_from_above() {
        let [r, theta, psi] = coord_transform(3.0, 4.0, 1.0);
        assert!((r - 5.0).abs() < 1e-12);
        assert!((theta - 4f64.atan2(3.0)).abs() < 1e-12);
        assert!((psi - (1.0 - theta)).abs() < 1e-12);
        // yaw 6.2 at θ = −π/2: ψ = 6.2 + π/2 ≥ 2π → reduced once.
        let [_, _, psi] = coord_transform(0.0, -1.0, 6.2);
        assert!((psi - (6.2 + PI / 2.0 - TAU)).abs() < 1e-12);
        // Negative ψ is left alone.
        let [_, _, psi] = coord_transform(-1.0, 0.0, 0.0);
        assert!((psi + PI).abs() < 1e-12);
    }
}
