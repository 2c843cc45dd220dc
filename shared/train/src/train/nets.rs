//! The networks, as burn modules (docs/original-code.md §9): a dense stack with ReLU and dropout (the CVAE's
//! encoder trunk and decoder, G, imitation), the CVAE, and the CNN gain model (§9.5).

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Dropout, DropoutConfig, Linear, LinearConfig, Relu};
use burn::tensor::{Device, Distribution, Tensor};

/// Dense layers `dims[0] → dims[1] → … → dims[n]`, ReLU after each (after the last one too when
/// `activate_last`), dropout after the ReLU of the first `n_dropout` layers.
#[derive(Module, Debug)]
pub struct Stack {
    /// The dense layers.
    pub linears: Vec<Linear>,
    dropout: Dropout,
    relu: Relu,
    n_dropout: usize,
    activate_last: bool,
}

impl Stack {
    /// A stack with the given widths.
    pub fn new(
        dims: &[usize],
        dropout: f64,
        n_dropout: usize,
        activate_last: bool,
        device: &Device,
    ) -> Self {
        Self {
            linears: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
            dropout: DropoutConfig::new(dropout).init(),
            relu: Relu::new(),
            n_dropout,
            activate_last,
        }
    }

    /// Applies the stack.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let n = self.linears.len();
        for (i, l) in self.linears.iter().enumerate() {
            x = l.forward(x);
            if i + 1 < n || self.activate_last {
                x = self.relu.forward(x);
            }
            if i < self.n_dropout {
                x = self.dropout.forward(x);
            }
        }
        x
    }

    /// Whether a ReLU follows the last layer.
    pub fn activates_last(&self) -> bool {
        self.activate_last
    }
}

/// The CVAE (§9.1): encoder trunk 3 × (dense + ReLU) with dropout after the first two, heads μ and
/// log σ²; decoder 3 × (dense + ReLU) with dropout after the first two, then a linear output.
#[derive(Module, Debug)]
pub struct Cvae {
    /// Encoder trunk on `concat(x, y)`.
    pub encoder: Stack,
    /// μ head.
    pub linear_mu: Linear,
    /// log σ² head.
    pub linear_logvar: Linear,
    /// Decoder on `concat(z, y)`.
    pub decoder: Stack,
}

impl Cvae {
    /// A CVAE for `x_dim` targets, `y_dim` conditions, `hidden` units and `latent` dimensions.
    pub fn new(
        x_dim: usize,
        y_dim: usize,
        hidden: usize,
        latent: usize,
        dropout: f64,
        device: &Device,
    ) -> Self {
        Self {
            encoder: Stack::new(
                &[x_dim + y_dim, hidden, hidden, hidden],
                dropout,
                2,
                true,
                device,
            ),
            linear_mu: LinearConfig::new(hidden, latent).init(device),
            linear_logvar: LinearConfig::new(hidden, latent).init(device),
            decoder: Stack::new(
                &[latent + y_dim, hidden, hidden, hidden, x_dim],
                dropout,
                2,
                false,
                device,
            ),
        }
    }

    /// `(μ, log σ², x̂)` for targets `x` and conditions `y`, with `z = μ + σ ε`.
    pub fn forward(&self, x: Tensor<2>, y: Tensor<2>) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let h = self.encoder.forward(Tensor::cat(vec![x, y.clone()], 1));
        let mu = self.linear_mu.forward(h.clone());
        let logvar = self.linear_logvar.forward(h);
        let eps = Tensor::random(mu.shape(), Distribution::Normal(0.0, 1.0), &mu.device());
        let z = mu.clone() + (logvar.clone() * 0.5).exp() * eps;
        let x_hat = self.decoder.forward(Tensor::cat(vec![z, y], 1));
        (mu, logvar, x_hat)
    }
}

/// The CNN gain model (§9.5): map encoder 3 × (5×5 conv + ReLU), 2×2 max-pool, dense 108 → 16 + ReLU;
/// pose encoder 4 → 64 → 64 → 16 with ReLU then BatchNorm; head 32 → 128 → 64 → 1 with ReLU then
/// BatchNorm, ReLU on the output.
#[derive(Module, Debug)]
pub struct CnnGain {
    /// Convolutions.
    pub convs: Vec<Conv2d>,
    pool: MaxPool2d,
    /// Dense layer on the pooled map.
    pub map_fc: Linear,
    /// Pose encoder dense layers (3).
    pub pose: Vec<Linear>,
    /// Pose encoder batch norms (2).
    pub pose_bn: Vec<BatchNorm>,
    /// Head dense layers (3).
    pub head: Vec<Linear>,
    /// Head batch norms (2).
    pub head_bn: Vec<BatchNorm>,
    relu: Relu,
}

/// Map side of the CNN input.
pub const CNN_SIDE: usize = 25;

impl CnnGain {
    /// The original architecture.
    pub fn new(device: &Device) -> Self {
        let conv = |i: usize| Conv2dConfig::new([i, 3], [5, 5]).init(device);
        let lin = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        let bn = |n: usize| BatchNormConfig::new(n).init(device);
        Self {
            convs: vec![conv(1), conv(3), conv(3)],
            pool: MaxPool2dConfig::new([2, 2]).init(),
            map_fc: lin(108, 16),
            pose: vec![lin(4, 64), lin(64, 64), lin(64, 16)],
            pose_bn: vec![bn(64), bn(64)],
            head: vec![lin(32, 128), lin(128, 64), lin(64, 1)],
            head_bn: vec![bn(128), bn(64)],
            relu: Relu::new(),
        }
    }

    fn bn_stack(&self, mut x: Tensor<2>, dense: &[Linear], bns: &[BatchNorm]) -> Tensor<2> {
        for (i, l) in dense.iter().enumerate() {
            x = self.relu.forward(l.forward(x));
            if let Some(bn) = bns.get(i) {
                x = bn.forward(x);
            }
        }
        x
    }

    /// Gains `(B, 1)` for maps `(B, 1, 25, 25)` and poses `(B, 4)`.
    pub fn forward(&self, map: Tensor<4>, pose: Tensor<2>) -> Tensor<2> {
        let mut m = map;
        for c in &self.convs {
            m = self.relu.forward(c.forward(m));
        }
        let m: Tensor<2> = self.pool.forward(m).flatten(1, 3);
        let m = self.relu.forward(self.map_fc.forward(m));
        let p = self.bn_stack(pose, &self.pose, &self.pose_bn);
        self.bn_stack(Tensor::cat(vec![m, p], 1), &self.head, &self.head_bn)
    }
}
