//! A policy as an ONNX model (IR 8, opset 17), built from the types prost generates from the
//! official `onnx.proto`.
//!
//! The graph: input `obs` (float32, `[batch, inputs]`); for a policy that normalises its
//! observations, `Clip(Div(Sub(obs, mean), std), -clip, clip)`; per layer a `Gemm` with the weights as
//! stored (outputs x inputs, `transB = 1`) and its bias, then `Relu` or `Tanh` after every hidden
//! layer; output `output`, the last layer's values (a discrete task's Q-values); output `action`,
//! `ArgMax` over them (int64, ties to the first) for a discrete task, or for a continuous one the
//! output clipped to the action's bounds (`Max(Min(output, high), low)`, float32).
//!
//! Not here: the file writing (see the module above) and the arithmetic of the runtime that
//! runs it (a runtime's `Gemm` may sum in another order than mfea-rl; see the user guide).

use prost::Message;

use super::ExportedPolicy;
use crate::policy::{ActionRule, Activation};

#[allow(clippy::all, missing_docs)]
mod proto {
    include!(concat!(env!("OUT_DIR"), "/onnx.rs"));
}

use proto::tensor_proto::DataType;
use proto::tensor_shape_proto::{Dimension, dimension};
use proto::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto,
    TensorProto, TensorShapeProto, TypeProto, ValueInfoProto, attribute_proto, type_proto,
};

const IR_VERSION: i64 = 8;
const OPSET: i64 = 17;

/// How a layer's sums are laid out in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Arithmetic {
    /// One `Gemm` per layer: the standard form every runtime optimises; it sums in the
    /// runtime's order, so its outputs may differ from mfea-rl's in the last bits.
    #[default]
    Gemm,
    /// mfea-rl's own order as separate `Mul` and `Add` nodes (input by input, from 0, then the
    /// bias): every output equals mfea-rl's bit for bit under any runtime that rounds each
    /// operation (IEEE float32 without fusing), at the cost of a larger graph.
    Sequential,
}

/// The model's bytes.
pub fn model(policy: &ExportedPolicy, arithmetic: Arithmetic) -> Vec<u8> {
    let network = &policy.network;
    let shape = network.shape();
    let mut initializer = Vec::new();
    let mut node = Vec::new();
    let mut current = "obs".to_string();
    if let Some(n) = &policy.normaliser {
        let width = n.mean.len() as i64;
        initializer.push(float_tensor("observation.mean", &[width], &n.mean));
        initializer.push(float_tensor("observation.std", &[width], &n.std));
        initializer.push(float_tensor("observation.clip_low", &[], &[-n.clip]));
        initializer.push(float_tensor("observation.clip_high", &[], &[n.clip]));
        node.push(op("Sub", &["obs", "observation.mean"], "observation.centred", Vec::new()));
        node.push(op("Div", &["observation.centred", "observation.std"], "observation.scaled", Vec::new()));
        node.push(op(
            "Clip",
            &["observation.scaled", "observation.clip_low", "observation.clip_high"],
            "observation.normalised",
            Vec::new(),
        ));
        current = "observation.normalised".to_string();
    }
    let last = network.layer_count() - 1;
    for l in 0..network.layer_count() {
        let bias = network.bias(l);
        let outputs = bias.len();
        let inputs = network.weights(l).len() / outputs;
        let (weight_name, bias_name) = (format!("layer{l}.weight"), format!("layer{l}.bias"));
        initializer.push(float_tensor(&bias_name, &[outputs as i64], bias));
        let sum = if l == last { "output".to_string() } else { format!("layer{l}.sum") };
        match arithmetic {
            Arithmetic::Gemm => {
                initializer.push(float_tensor(
                    &weight_name,
                    &[outputs as i64, inputs as i64],
                    network.weights(l),
                ));
                node.push(op(
                    "Gemm",
                    &[&current, &weight_name, &bias_name],
                    &sum,
                    vec![int_attribute("transB", 1)],
                ));
            }
            Arithmetic::Sequential => sequential_layer(
                l,
                network.weights(l),
                (inputs, outputs),
                &current,
                &sum,
                &mut initializer,
                &mut node,
            ),
        }
        current = sum;
        if l < last {
            let activated = format!("layer{l}.out");
            let activation = match shape.activation {
                Activation::Relu => "Relu",
                Activation::Tanh => "Tanh",
            };
            node.push(op(activation, &[&current], &activated, Vec::new()));
            current = activated;
        }
    }
    let action_output = match (policy.action, &policy.action_bounds) {
        (ActionRule::Argmax, _) => {
            node.push(op(
                "ArgMax",
                &["output"],
                "action",
                vec![int_attribute("axis", 1), int_attribute("keepdims", 0)],
            ));
            value_info("action", DataType::Int64, &[None])
        }
        (ActionRule::Identity, bounds) => {
            let width = shape.outputs;
            let (low, high) =
                bounds.clone().unwrap_or((vec![f64::NEG_INFINITY; width], vec![f64::INFINITY; width]));
            let as_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
            initializer.push(float_tensor("action_high", &[width as i64], &as_f32(&high)));
            initializer.push(float_tensor("action_low", &[width as i64], &as_f32(&low)));
            node.push(op("Min", &["output", "action_high"], "action.upper", Vec::new()));
            node.push(op("Max", &["action.upper", "action_low"], "action", Vec::new()));
            value_info("action", DataType::Float, &[None, Some(width as i64)])
        }
    };
    let graph = GraphProto {
        node,
        name: Some(format!("{} genome {}", policy.task, policy.genome_id)),
        initializer,
        doc_string: Some(doc(policy)),
        input: vec![value_info("obs", DataType::Float, &[None, Some(shape.inputs as i64)])],
        output: vec![
            value_info("output", DataType::Float, &[None, Some(shape.outputs as i64)]),
            action_output,
        ],
        ..GraphProto::default()
    };
    let model = ModelProto {
        ir_version: Some(IR_VERSION),
        opset_import: vec![OperatorSetIdProto { domain: Some(String::new()), version: Some(OPSET) }],
        producer_name: Some("mfea-rl".into()),
        producer_version: Some(env!("CARGO_PKG_VERSION").into()),
        doc_string: Some(doc(policy)),
        graph: Some(graph),
        metadata_props: policy
            .metadata()
            .into_iter()
            .map(|(key, value)| StringStringEntryProto { key: Some(key), value: Some(value) })
            .collect(),
        ..ModelProto::default()
    };
    model.encode_to_vec()
}

/// Layer `l` as `bias + (... ((0 + x0 * w0) + x1 * w1) ...)` over the columns of `weights`
/// (outputs x inputs), each product and sum its own node, into `sum` (the bias is added by an
/// `Add` node after the chain, as mfea-rl adds it after the sum).
fn sequential_layer(
    l: usize,
    weights: &[f32],
    (inputs, outputs): (usize, usize),
    input: &str,
    sum: &str,
    initializer: &mut Vec<TensorProto>,
    node: &mut Vec<NodeProto>,
) {
    let name = |what: &str| format!("layer{l}.{what}");
    let columns: Vec<String> = (0..inputs).map(|i| name(&format!("x{i}"))).collect();
    let split = name("split");
    initializer.push(int_tensor(&split, &[inputs as i64], &vec![1; inputs]));
    node.push(NodeProto {
        output: columns.clone(),
        ..op("Split", &[input, &split], &split, vec![int_attribute("axis", 1)])
    });
    let mut acc = name("zero");
    initializer.push(float_tensor(&acc, &[outputs as i64], &vec![0.0; outputs]));
    for (i, column) in columns.iter().enumerate() {
        let w: Vec<f32> = (0..outputs).map(|o| weights[o * inputs + i]).collect();
        let (weight, product, next) =
            (name(&format!("weight.col{i}")), name(&format!("product{i}")), name(&format!("acc{i}")));
        initializer.push(float_tensor(&weight, &[outputs as i64], &w));
        node.push(op("Mul", &[column, &weight], &product, Vec::new()));
        node.push(op("Add", &[&acc, &product], &next, Vec::new()));
        acc = next;
    }
    node.push(op("Add", &[&acc, &name("bias")], sum, Vec::new()));
}

fn int_tensor(name: &str, dims: &[i64], values: &[i64]) -> TensorProto {
    TensorProto {
        dims: dims.to_vec(),
        data_type: Some(DataType::Int64 as i32),
        name: Some(name.into()),
        raw_data: Some(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ..TensorProto::default()
    }
}

fn doc(policy: &ExportedPolicy) -> String {
    let action = match policy.action {
        ActionRule::Argmax => "`action` is the index of the largest output (ties to the first)".to_string(),
        ActionRule::Identity => "`action` is the output clipped to the action's bounds".to_string(),
    };
    format!(
        "mfea-rl policy: {} (experiment {}, run {}), genome {}. Input `obs`: {}. `output`: the network's outputs; {action}.",
        policy.task,
        policy.experiment,
        policy.run,
        policy.genome_id,
        policy.observation.join(", ")
    )
}

fn float_tensor(name: &str, dims: &[i64], values: &[f32]) -> TensorProto {
    TensorProto {
        dims: dims.to_vec(),
        data_type: Some(DataType::Float as i32),
        name: Some(name.into()),
        raw_data: Some(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ..TensorProto::default()
    }
}

fn int_attribute(name: &str, value: i64) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        r#type: Some(attribute_proto::AttributeType::Int as i32),
        i: Some(value),
        ..AttributeProto::default()
    }
}

/// A tensor's name, element type and shape; `None` is the batch dimension.
fn value_info(name: &str, element: DataType, dims: &[Option<i64>]) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| Dimension {
            value: Some(match d {
                Some(size) => dimension::Value::DimValue(*size),
                None => dimension::Value::DimParam("batch".into()),
            }),
            ..Dimension::default()
        })
        .collect();
    ValueInfoProto {
        name: Some(name.into()),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: Some(element as i32),
                shape: Some(TensorShapeProto { dim }),
            })),
            ..TypeProto::default()
        }),
        ..ValueInfoProto::default()
    }
}

/// Node `op` of `inputs` into `output`, named after its output (unique in the graph).
fn op(op: &str, inputs: &[&str], output: &str, attribute: Vec<AttributeProto>) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|i| i.to_string()).collect(),
        output: vec![output.to_string()],
        name: Some(output.to_string()),
        op_type: Some(op.to_string()),
        attribute,
        ..NodeProto::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{InputNormaliser, Mlp, NetworkShape};

    fn policy(action: ActionRule) -> ExportedPolicy {
        let shape = NetworkShape { inputs: 3, hidden: vec![4], outputs: 2, activation: Activation::Relu };
        let parameters: Vec<f32> =
            (0..shape.layer_params().iter().sum::<usize>()).map(|i| i as f32 * 0.25).collect();
        ExportedPolicy {
            experiment: "e".into(),
            run: 0,
            task: "pendulum:A".into(),
            env: "pendulum".into(),
            genome_id: 7,
            network: Mlp::from_parameters(&shape, &parameters).unwrap(),
            normaliser: None,
            action,
            action_bounds: (action == ActionRule::Identity).then(|| (vec![-2.0, -1.0], vec![2.0, 1.0])),
            observation: vec!["a".into(), "b".into(), "c".into()],
            actions: Vec::new(),
            log_fingerprint: Some("abc".into()),
            log_sha256: None,
        }
    }

    #[test]
    fn a_model_holds_every_weight_once_and_its_metadata() {
        let model =
            ModelProto::decode(model(&policy(ActionRule::Argmax), Arithmetic::Gemm).as_slice()).unwrap();
        let graph = model.graph.unwrap();
        let stored: usize = graph.initializer.iter().map(|t| t.raw_data().len() / 4).sum();
        assert_eq!(stored, 3 * 4 + 4 + 4 * 2 + 2);
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type()).collect();
        assert_eq!(ops, ["Gemm", "Relu", "Gemm", "ArgMax"]);
        let meta =
            |key: &str| model.metadata_props.iter().find(|p| p.key() == key).map(|p| p.value().to_string());
        assert_eq!(meta("mfea-rl.genome_id").as_deref(), Some("7"));
        assert_eq!(meta("mfea-rl.log_fingerprint").as_deref(), Some("abc"));
    }

    #[test]
    fn a_continuous_policy_clips_its_output_to_the_bounds() {
        let model =
            ModelProto::decode(model(&policy(ActionRule::Identity), Arithmetic::Gemm).as_slice()).unwrap();
        let graph = model.graph.unwrap();
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type()).collect();
        assert_eq!(ops, ["Gemm", "Relu", "Gemm", "Min", "Max"]);
        let high = graph.initializer.iter().find(|t| t.name() == "action_high").unwrap();
        assert_eq!(high.raw_data(), [2.0f32, 1.0].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>());
    }

    #[test]
    fn a_normalising_policy_centres_scales_and_clips_its_observation_first() {
        let normaliser = InputNormaliser { mean: vec![0.5, 0.0, -1.0], std: vec![2.0, 1.0, 0.25], clip: 5.0 };
        let normalising = ExportedPolicy { normaliser: Some(normaliser), ..policy(ActionRule::Argmax) };
        let model = ModelProto::decode(model(&normalising, Arithmetic::Gemm).as_slice()).unwrap();
        let graph = model.graph.unwrap();
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type()).collect();
        assert_eq!(ops, ["Sub", "Div", "Clip", "Gemm", "Relu", "Gemm", "ArgMax"]);
        assert_eq!(graph.node[3].input[0], "observation.normalised");
        let std = graph.initializer.iter().find(|t| t.name() == "observation.std").unwrap();
        assert_eq!(
            std.raw_data(),
            [2.0f32, 1.0, 0.25].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>()
        );
        let meta =
            |key: &str| model.metadata_props.iter().find(|p| p.key() == key).map(|p| p.value().to_string());
        assert_eq!(meta("mfea-rl.observation_clip").as_deref(), Some("5.0"));
    }

    #[test]
    fn the_sequential_form_has_a_product_and_a_sum_per_input_then_the_bias() {
        let model = ModelProto::decode(model(&policy(ActionRule::Argmax), Arithmetic::Sequential).as_slice())
            .unwrap();
        let graph = model.graph.unwrap();
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type()).collect();
        let layer = |inputs: usize| {
            let mut ops = vec!["Split"];
            ops.extend(std::iter::repeat_n(["Mul", "Add"], inputs).flatten());
            ops.push("Add");
            ops
        };
        let expected: Vec<&str> = [layer(3), vec!["Relu"], layer(4), vec!["ArgMax"]].concat();
        assert_eq!(ops, expected);
    }
}
