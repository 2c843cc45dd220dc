//! ONNX export: layers held in memory → an ONNX `ModelProto` → a `.onnx` file.
//!
//! Everything that ships a model goes through here: the import of the authors' published weights and
//! the models trained in Rust (`vantage-train`). The graphs use a small, tract-supported operator set (opset
//! [`OPSET_VERSION`]): `Gemm` (with `transB = 1`, so weights keep PyTorch's `out × in` layout), `Relu`,
//! `BatchNormalization` (kept as its own node, in inference form with the running statistics — it can't be
//! folded into the preceding `Gemm` because in these networks a ReLU sits between them), `Conv`
//! (stride 1, no padding), `MaxPool`, `Flatten`, `Concat` and `Identity` for named outputs.
//!
//! Every graph input and output has a symbolic leading batch dimension named [`BATCH_DIM`], so one model
//! runs any batch size N. Dropout is not represented: exports are eval-mode graphs.
//!
//! Serialisation is deterministic (same weights → same bytes), which keeps imports reproducible.

use std::path::{Path, PathBuf};

use prost::Message;
use tract_onnx::pb;

/// The ONNX operator set the graphs are written for.
pub const OPSET_VERSION: i64 = 13;
/// The ONNX IR version written in the model header.
pub const IR_VERSION: i64 = 8;
/// Name of the symbolic batch dimension of every input and output.
pub const BATCH_DIM: &str = "N";
/// Producer name written in the model header.
pub const PRODUCER: &str = "vantage-learn";

/// Why a model could not be built or written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Weights whose sizes don't fit the layer or the layer before them.
    #[error("{what}: {problem}")]
    Weights {
        /// The layer (or tensor) concerned.
        what: String,
        /// What does not fit.
        problem: String,
    },
    /// The file could not be written.
    #[error("{path}: cannot write: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

fn weights_error(what: &str, problem: String) -> ExportError {
    ExportError::Weights {
        what: what.to_string(),
        problem,
    }
}

/// A fully connected layer `y = W x + b` (PyTorch `nn.Linear`: `W` is `out × in`, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    in_dim: usize,
    out_dim: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    /// A dense layer from its `out_dim × in_dim` weight (row-major) and `out_dim` bias.
    pub fn new(
        in_dim: usize,
        out_dim: usize,
        weight: Vec<f32>,
        bias: Vec<f32>,
    ) -> Result<Self, ExportError> {
        if in_dim == 0 || out_dim == 0 {
            return Err(weights_error(
                "dense layer",
                format!("empty layer {out_dim} × {in_dim}"),
            ));
        }
        if weight.len() != in_dim * out_dim {
            return Err(weights_error(
                "dense layer",
                format!(
                    "weight has {} values, {out_dim} × {in_dim} needs {}",
                    weight.len(),
                    in_dim * out_dim
                ),
            ));
        }
        if bias.len() != out_dim {
            return Err(weights_error(
                "dense layer",
                format!("bias has {} values, expected {out_dim}", bias.len()),
            ));
        }
        Ok(Self {
            in_dim,
            out_dim,
            weight,
            bias,
        })
    }
    /// Input features.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }
    /// Output features.
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }
    /// The `out × in` weight, row-major.
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }
    /// The bias.
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }
}

/// Batch normalisation in inference form: `y = γ (x − μ) / √(σ² + ε) + β` per feature/channel.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchNorm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
    running_mean: Vec<f32>,
    running_var: Vec<f32>,
    eps: f32,
}

impl BatchNorm {
    /// PyTorch's `BatchNorm1d` default epsilon.
    pub const TORCH_EPS: f32 = 1e-5;

    /// A batch norm from its affine parameters (`weight` = γ, `bias` = β) and running statistics.
    pub fn new(
        gamma: Vec<f32>,
        beta: Vec<f32>,
        running_mean: Vec<f32>,
        running_var: Vec<f32>,
        eps: f32,
    ) -> Result<Self, ExportError> {
        let n = gamma.len();
        if n == 0 || beta.len() != n || running_mean.len() != n || running_var.len() != n {
            return Err(weights_error(
                "batch norm",
                format!(
                    "parameter lengths differ or are empty: γ {n}, β {}, mean {}, var {}",
                    beta.len(),
                    running_mean.len(),
                    running_var.len()
                ),
            ));
        }
        let var_ok = running_var.iter().all(|v| v.is_finite() && *v >= 0.0);
        if !var_ok || !eps.is_finite() || eps <= 0.0 {
            return Err(weights_error(
                "batch norm",
                "running variance must be finite and ≥ 0, ε finite and > 0".into(),
            ));
        }
        Ok(Self {
            gamma,
            beta,
            running_mean,
            running_var,
            eps,
        })
    }
    /// Number of features (channels).
    pub fn features(&self) -> usize {
        self.gamma.len()
    }
    /// The same transform as `scale · x + shift` per feature (what a fused inference engine computes).
    pub fn scale_shift(&self) -> (Vec<f32>, Vec<f32>) {
        let scale: Vec<f32> = self
            .gamma
            .iter()
            .zip(&self.running_var)
            .map(|(g, v)| g / (v + self.eps).sqrt())
            .collect();
        let shift = self
            .beta
            .iter()
            .zip(&self.running_mean)
            .zip(&scale)
            .map(|((b, m), s)| b - m * s)
            .collect();
        (scale, shift)
    }
}

/// A 2-D convolution, stride 1, no padding (PyTorch `nn.Conv2d` weight layout `out × in × kh × kw`).
#[derive(Clone, Debug, PartialEq)]
pub struct Conv2d {
    in_channels: usize,
    out_channels: usize,
    kernel: [usize; 2],
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Conv2d {
    /// A convolution from its weight (`out × in × kh × kw`, row-major) and `out` bias.
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        kernel: [usize; 2],
        weight: Vec<f32>,
        bias: Vec<f32>,
    ) -> Result<Self, ExportError> {
        let need = out_channels * in_channels * kernel[0] * kernel[1];
        if need == 0 || weight.len() != need || bias.len() != out_channels {
            return Err(weights_error(
                "convolution",
                format!(
                    "weight has {} values and bias {}, {out_channels} × {in_channels} × {} × {} needs {need} and {out_channels}",
                    weight.len(),
                    bias.len(),
                    kernel[0],
                    kernel[1]
                ),
            ));
        }
        Ok(Self {
            in_channels,
            out_channels,
            kernel,
            weight,
            bias,
        })
    }
    /// Input channels.
    pub fn in_channels(&self) -> usize {
        self.in_channels
    }
    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.out_channels
    }
    /// Kernel height and width.
    pub fn kernel(&self) -> [usize; 2] {
        self.kernel
    }
}

/// One step of a feed-forward stack on `(N, features)` tensors.
#[derive(Clone, Debug, PartialEq)]
pub enum Layer {
    /// Fully connected.
    Dense(Dense),
    /// Rectified linear unit.
    Relu,
    /// Batch normalisation (inference form).
    BatchNorm(BatchNorm),
}

/// Checks a layer stack against its input width and returns the output width.
pub fn stack_out_dim(what: &str, in_dim: usize, layers: &[Layer]) -> Result<usize, ExportError> {
    let mut dim = in_dim;
    for (i, layer) in layers.iter().enumerate() {
        match layer {
            Layer::Dense(d) => {
                if d.in_dim != dim {
                    return Err(weights_error(
                        &format!("{what} layer {i}"),
                        format!("dense layer takes {} features, gets {dim}", d.in_dim),
                    ));
                }
                dim = d.out_dim;
            }
            Layer::Relu => {}
            Layer::BatchNorm(bn) => {
                if bn.features() != dim {
                    return Err(weights_error(
                        &format!("{what} layer {i}"),
                        format!("batch norm has {} features, gets {dim}", bn.features()),
                    ));
                }
            }
        }
    }
    Ok(dim)
}

/// A value (tensor) in a graph under construction, by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Value(String);

impl Value {
    /// The tensor's name in the graph.
    pub fn name(&self) -> &str {
        &self.0
    }
}

/// Builds an ONNX graph node by node; every node and initializer gets a unique, readable name.
#[derive(Debug)]
pub struct GraphBuilder {
    name: String,
    nodes: Vec<pb::NodeProto>,
    initializers: Vec<pb::TensorProto>,
    inputs: Vec<pb::ValueInfoProto>,
    outputs: Vec<pb::ValueInfoProto>,
    metadata: Vec<pb::StringStringEntryProto>,
    doc: String,
    next_id: usize,
}

impl GraphBuilder {
    /// An empty graph called `name`.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            nodes: Vec::new(),
            initializers: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            metadata: Vec::new(),
            doc: String::new(),
            next_id: 0,
        }
    }

    /// Sets the model's doc string.
    pub fn doc(&mut self, doc: &str) {
        self.doc = doc.to_string();
    }

    /// Adds a `key = value` entry to the model's metadata.
    pub fn metadata(&mut self, key: &str, value: &str) {
        self.metadata.push(pb::StringStringEntryProto {
            key: key.to_string(),
            value: value.to_string(),
        });
    }

    /// Declares an `f32` graph input of shape `[N, per_sample_dims...]`.
    pub fn input(&mut self, name: &str, per_sample_dims: &[usize]) -> Value {
        self.inputs.push(value_info(name, per_sample_dims));
        Value(name.to_string())
    }

    /// Declares `x` as a graph output called `name`, of shape `[N, per_sample_dims...]`.
    pub fn output(&mut self, x: &Value, name: &str, per_sample_dims: &[usize]) {
        self.node("Identity", &[x.name()], name, Vec::new());
        self.outputs.push(value_info(name, per_sample_dims));
    }

    fn fresh(&mut self, stem: &str) -> String {
        self.next_id += 1;
        format!("{stem}_{}", self.next_id)
    }

    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        output: &str,
        attribute: Vec<pb::AttributeProto>,
    ) {
        self.nodes.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            name: format!("{output}_{op}").to_lowercase(),
            op_type: op.to_string(),
            attribute,
            ..Default::default()
        });
    }

    fn constant(&mut self, name: &str, dims: &[usize], values: &[f32]) -> String {
        self.initializers.push(pb::TensorProto {
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: pb::tensor_proto::DataType::Float as i32,
            name: name.to_string(),
            raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        });
        name.to_string()
    }

    /// `x · Wᵀ + b` (ONNX `Gemm`, `transB = 1`).
    pub fn dense(&mut self, x: &Value, layer: &Dense) -> Value {
        let out = self.fresh("dense");
        let w = self.constant(
            &format!("{out}.weight"),
            &[layer.out_dim, layer.in_dim],
            &layer.weight,
        );
        let b = self.constant(&format!("{out}.bias"), &[layer.out_dim], &layer.bias);
        self.node(
            "Gemm",
            &[x.name(), &w, &b],
            &out,
            vec![attr_int("transB", 1)],
        );
        Value(out)
    }

    /// `max(x, 0)`.
    pub fn relu(&mut self, x: &Value) -> Value {
        let out = self.fresh("relu");
        self.node("Relu", &[x.name()], &out, Vec::new());
        Value(out)
    }

    /// Batch normalisation over axis 1 (features of `(N, C)` or channels of `(N, C, H, W)`).
    pub fn batch_norm(&mut self, x: &Value, bn: &BatchNorm) -> Value {
        let out = self.fresh("batchnorm");
        let c = bn.features();
        let g = self.constant(&format!("{out}.weight"), &[c], &bn.gamma);
        let b = self.constant(&format!("{out}.bias"), &[c], &bn.beta);
        let m = self.constant(&format!("{out}.running_mean"), &[c], &bn.running_mean);
        let v = self.constant(&format!("{out}.running_var"), &[c], &bn.running_var);
        self.node(
            "BatchNormalization",
            &[x.name(), &g, &b, &m, &v],
            &out,
            vec![attr_float("epsilon", bn.eps)],
        );
        Value(out)
    }

    /// 2-D convolution of an `(N, C, H, W)` tensor, stride 1, no padding.
    pub fn conv2d(&mut self, x: &Value, conv: &Conv2d) -> Value {
        let out = self.fresh("conv");
        let [kh, kw] = conv.kernel;
        let w = self.constant(
            &format!("{out}.weight"),
            &[conv.out_channels, conv.in_channels, kh, kw],
            &conv.weight,
        );
        let b = self.constant(&format!("{out}.bias"), &[conv.out_channels], &conv.bias);
        let attrs = vec![
            attr_ints("kernel_shape", &[kh as i64, kw as i64]),
            attr_ints("strides", &[1, 1]),
            attr_ints("pads", &[0, 0, 0, 0]),
        ];
        self.node("Conv", &[x.name(), &w, &b], &out, attrs);
        Value(out)
    }

    /// Square max-pooling of an `(N, C, H, W)` tensor, no padding (output size rounds down).
    pub fn max_pool2d(&mut self, x: &Value, kernel: usize, stride: usize) -> Value {
        let out = self.fresh("maxpool");
        let attrs = vec![
            attr_ints("kernel_shape", &[kernel as i64, kernel as i64]),
            attr_ints("strides", &[stride as i64, stride as i64]),
        ];
        self.node("MaxPool", &[x.name()], &out, attrs);
        Value(out)
    }

    /// Flattens everything after the batch axis into one (C order).
    pub fn flatten(&mut self, x: &Value) -> Value {
        let out = self.fresh("flatten");
        self.node("Flatten", &[x.name()], &out, vec![attr_int("axis", 1)]);
        Value(out)
    }

    /// Concatenates along axis 1, in the order given.
    pub fn concat(&mut self, xs: &[&Value]) -> Value {
        let out = self.fresh("concat");
        let names: Vec<&str> = xs.iter().map(|v| v.name()).collect();
        self.node("Concat", &names, &out, vec![attr_int("axis", 1)]);
        Value(out)
    }

    /// Applies a stack of layers in order.
    pub fn layers(&mut self, x: &Value, layers: &[Layer]) -> Value {
        let mut x = x.clone();
        for layer in layers {
            x = match layer {
                Layer::Dense(d) => self.dense(&x, d),
                Layer::Relu => self.relu(&x),
                Layer::BatchNorm(bn) => self.batch_norm(&x, bn),
            };
        }
        x
    }

    /// The finished model.
    pub fn finish(self) -> pb::ModelProto {
        pb::ModelProto {
            ir_version: IR_VERSION,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: OPSET_VERSION,
            }],
            producer_name: PRODUCER.to_string(),
            producer_version: env!("CARGO_PKG_VERSION").to_string(),
            doc_string: self.doc,
            metadata_props: self.metadata,
            graph: Some(pb::GraphProto {
                node: self.nodes,
                name: self.name,
                initializer: self.initializers,
                input: self.inputs,
                output: self.outputs,
                ..Default::default()
            }),
            ..Default::default()
        }
    }
}

fn value_info(name: &str, per_sample_dims: &[usize]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{dimension::Value as D, Dimension};
    let mut dim = vec![Dimension {
        value: Some(D::DimParam(BATCH_DIM.to_string())),
        ..Default::default()
    }];
    dim.extend(per_sample_dims.iter().map(|&d| Dimension {
        value: Some(D::DimValue(d as i64)),
        ..Default::default()
    }));
    pb::ValueInfoProto {
        name: name.to_string(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: pb::tensor_proto::DataType::Float as i32,
                shape: Some(pb::TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn attr_int(name: &str, i: i64) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.to_string(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i,
        ..Default::default()
    }
}

fn attr_ints(name: &str, ints: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.to_string(),
        r#type: pb::attribute_proto::AttributeType::Ints as i32,
        ints: ints.to_vec(),
        ..Default::default()
    }
}

fn attr_float(name: &str, f: f32) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.to_string(),
        r#type: pb::attribute_proto::AttributeType::Float as i32,
        f,
        ..Default::default()
    }
}

/// A feed-forward network on one `(N, in_dim)` input: input name, layers, output name.
#[derive(Clone, Debug, PartialEq)]
pub struct MlpSpec {
    /// Graph name (shows up in tools such as Netron).
    pub graph_name: String,
    /// Name of the input tensor.
    pub input_name: String,
    /// Input features per sample.
    pub in_dim: usize,
    /// The layers, in order.
    pub layers: Vec<Layer>,
    /// Name of the output tensor.
    pub output_name: String,
}

/// The ONNX model of an MLP (checks that the layer sizes chain).
pub fn mlp_model(spec: &MlpSpec) -> Result<pb::ModelProto, ExportError> {
    let out_dim = stack_out_dim(&spec.graph_name, spec.in_dim, &spec.layers)?;
    let mut g = GraphBuilder::new(&spec.graph_name);
    let x = g.input(&spec.input_name, &[spec.in_dim]);
    let y = g.layers(&x, &spec.layers);
    g.output(&y, &spec.output_name, &[out_dim]);
    Ok(g.finish())
}

/// Weights of the CNN gain model (docs/original-code.md §9.5): a map encoder (convolutions + ReLU, one max-pool,
/// flatten, dense + ReLU), a pose encoder stack and a head stack on `concat(map code, pose code)`.
#[derive(Clone, Debug, PartialEq)]
pub struct CnnGainWeights {
    /// Side of the square map input, in cells (25 in the original).
    pub map_side: usize,
    /// Features of the pose input (4 in the original).
    pub pose_dim: usize,
    /// Convolutions, each followed by a ReLU.
    pub convs: Vec<Conv2d>,
    /// Kernel and stride of the max-pool after the last convolution.
    pub pool: usize,
    /// Dense layer on the flattened pooled map, followed by a ReLU.
    pub map_fc: Dense,
    /// Pose encoder layers.
    pub pose_layers: Vec<Layer>,
    /// Head layers on `concat(map code, pose code)`; the last one gives the single output.
    pub head_layers: Vec<Layer>,
}

/// Input and output tensor names of the CNN gain model.
pub mod cnn_names {
    /// The `(N, 1, side, side)` map input.
    pub const MAP: &str = "map";
    /// The `(N, pose_dim)` pose input.
    pub const POSE: &str = "pose";
    /// The `(N, 1)` output.
    pub const GAIN: &str = "gain";
}

/// The ONNX model of the CNN gain model (checks that all sizes chain).
pub fn cnn_gain_model(graph_name: &str, w: &CnnGainWeights) -> Result<pb::ModelProto, ExportError> {
    let mut channels = 1usize;
    let mut side = w.map_side;
    for (i, conv) in w.convs.iter().enumerate() {
        let what = format!("{graph_name} conv {i}");
        if conv.in_channels != channels {
            return Err(weights_error(
                &what,
                format!("takes {} channels, gets {channels}", conv.in_channels),
            ));
        }
        if conv.kernel[0] != conv.kernel[1] || conv.kernel[0] > side {
            return Err(weights_error(
                &what,
                format!("kernel {:?} does not fit a {side}² map", conv.kernel),
            ));
        }
        side = side - conv.kernel[0] + 1;
        channels = conv.out_channels;
    }
    if w.pool == 0 || w.pool > side {
        return Err(weights_error(
            graph_name,
            format!("max-pool {} does not fit a {side}² map", w.pool),
        ));
    }
    side = (side - w.pool) / w.pool + 1;
    let flat = channels * side * side;
    if w.map_fc.in_dim != flat {
        return Err(weights_error(
            &format!("{graph_name} map fc"),
            format!(
                "takes {} features, the pooled map has {channels} × {side} × {side} = {flat}",
                w.map_fc.in_dim
            ),
        ));
    }
    let pose_out = stack_out_dim(
        &format!("{graph_name} pose encoder"),
        w.pose_dim,
        &w.pose_layers,
    )?;
    let head_in = w.map_fc.out_dim + pose_out;
    let out = stack_out_dim(&format!("{graph_name} head"), head_in, &w.head_layers)?;
    if out != 1 {
        return Err(weights_error(
            &format!("{graph_name} head"),
            format!("gives {out} outputs, expected 1"),
        ));
    }

    let mut g = GraphBuilder::new(graph_name);
    let map = g.input(cnn_names::MAP, &[1, w.map_side, w.map_side]);
    let pose = g.input(cnn_names::POSE, &[w.pose_dim]);
    let mut x = map;
    for conv in &w.convs {
        x = g.conv2d(&x, conv);
        x = g.relu(&x);
    }
    x = g.max_pool2d(&x, w.pool, w.pool);
    x = g.flatten(&x);
    x = g.dense(&x, &w.map_fc);
    let map_code = g.relu(&x);
    let pose_code = g.layers(&pose, &w.pose_layers);
    let joint = g.concat(&[&map_code, &pose_code]);
    let y = g.layers(&joint, &w.head_layers);
    g.output(&y, cnn_names::GAIN, &[1]);
    Ok(g.finish())
}

/// The bytes of `model` with the metadata every Vantage model carries (`vantage.kind` and
/// `vantage.input_layout_version` = `original-v1`) and `doc` as its doc string: how the import of
/// the published weights and the training code both finish a model.
pub fn with_vantage_metadata(
    mut model: pb::ModelProto,
    kind: crate::card::ModelKind,
    doc: &str,
) -> Vec<u8> {
    for (key, value) in [
        ("vantage.kind", kind.as_str()),
        (
            "vantage.input_layout_version",
            crate::layout::LAYOUT_ORIGINAL_V1,
        ),
    ] {
        model.metadata_props.push(pb::StringStringEntryProto {
            key: key.into(),
            value: value.into(),
        });
    }
    model.doc_string = doc.to_string();
    encode_model(&model)
}

/// The model's bytes (deterministic).
pub fn encode_model(model: &pb::ModelProto) -> Vec<u8> {
    model.encode_to_vec()
}

/// Writes the model to `path`.
pub fn write_model(model: &pb::ModelProto, path: &Path) -> Result<(), ExportError> {
    std::fs::write(path, encode_model(model)).map_err(|source| ExportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(i: usize, o: usize) -> Dense {
        Dense::new(i, o, vec![0.5; i * o], vec![0.0; o]).expect("valid")
    }

    #[test]
    fn layer_constructors_check_sizes() {
        assert!(Dense::new(3, 2, vec![0.0; 5], vec![0.0; 2]).is_err());
        assert!(Dense::new(3, 2, vec![0.0; 6], vec![0.0; 3]).is_err());
        assert!(BatchNorm::new(
            vec![1.0; 2],
            vec![0.0; 2],
            vec![0.0; 2],
            vec![-1.0, 1.0],
            1e-5
        )
        .is_err());
        assert!(Conv2d::new(1, 3, [5, 5], vec![0.0; 75], vec![0.0; 2]).is_err());
    }

    #[test]
    fn mlp_checks_that_layers_chain() {
        let spec = MlpSpec {
            graph_name: "t".into(),
            input_name: "x".into(),
            in_dim: 4,
            layers: vec![
                Layer::Dense(dense(4, 8)),
                Layer::Relu,
                Layer::Dense(dense(7, 1)),
            ],
            output_name: "y".into(),
        };
        let err = mlp_model(&spec).expect_err("7 ≠ 8");
        assert!(
            err.to_string().contains("takes 7 features, gets 8"),
            "{err}"
        );
    }

    #[test]
    fn encoding_is_deterministic() {
        let spec = MlpSpec {
            graph_name: "t".into(),
            input_name: "x".into(),
            in_dim: 4,
            layers: vec![Layer::Dense(dense(4, 2))],
            output_name: "y".into(),
        };
        let a = encode_model(&mlp_model(&spec).expect("builds"));
        let b = encode_model(&mlp_model(&spec).expect("builds"));
        assert_eq!(a, b);
    }
}
