//! A policy's weights as safetensors: `layer{l}.weight` (float32, outputs x inputs, as
//! `policies.json` and PyTorch's `nn.Linear` store it) and `layer{l}.bias` per layer, with the
//! exported policy's metadata in `__metadata__`; a policy that normalises its observations also
//! has `observation.mean` and `observation.std` (and its clip in the metadata).
//!
//! Not here: the activation and action rule as code (they are in the metadata; ONNX carries
//! them as operators).

use std::collections::HashMap;

use safetensors::tensor::{Dtype, TensorView};

use super::ExportedPolicy;
use crate::{Error, Result};

/// The file's bytes.
pub fn tensors(policy: &ExportedPolicy) -> Result<Vec<u8>> {
    let network = &policy.network;
    let bytes = |values: &[f32]| values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>();
    let layers: Vec<(String, Vec<usize>, Vec<u8>)> = (0..network.layer_count())
        .flat_map(|l| {
            let outputs = network.bias(l).len();
            let inputs = network.weights(l).len() / outputs;
            [
                (format!("layer{l}.weight"), vec![outputs, inputs], bytes(network.weights(l))),
                (format!("layer{l}.bias"), vec![outputs], bytes(network.bias(l))),
            ]
        })
        .chain(policy.normaliser.iter().flat_map(|n| {
            let width = vec![n.mean.len()];
            [
                ("observation.mean".to_string(), width.clone(), bytes(&n.mean)),
                ("observation.std".to_string(), width, bytes(&n.std)),
            ]
        }))
        .collect();
    let fault = |e: safetensors::SafeTensorError| Error::InvalidSetting {
        name: "policy",
        value: format!("{} genome {}: {e}", policy.task, policy.genome_id),
        rule: "tensors safetensors can hold",
    };
    let views = layers
        .iter()
        .map(|(name, shape, data)| {
            Ok((name.as_str(), TensorView::new(Dtype::F32, shape.clone(), data).map_err(fault)?))
        })
        .collect::<Result<Vec<_>>>()?;
    let metadata: HashMap<String, String> = policy.metadata().into_iter().collect();
    safetensors::serialize(views, Some(metadata)).map_err(fault)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{ActionRule, Activation, Mlp, NetworkShape};

    #[test]
    fn the_weights_read_back_bit_for_bit_with_their_shapes() {
        let shape = NetworkShape { inputs: 2, hidden: vec![3], outputs: 2, activation: Activation::Tanh };
        let parameters: Vec<f32> =
            (0..shape.layer_params().iter().sum::<usize>()).map(|i| 0.1 * i as f32 - 0.7).collect();
        let network = Mlp::from_parameters(&shape, &parameters).unwrap();
        let policy = ExportedPolicy {
            experiment: "e".into(),
            run: 1,
            task: "cartpole:B".into(),
            env: "cartpole".into(),
            genome_id: 3,
            network: network.clone(),
            normaliser: None,
            action: ActionRule::Argmax,
            action_bounds: None,
            observation: vec!["x".into(), "y".into()],
            actions: vec!["left".into(), "right".into()],
            log_fingerprint: None,
            log_sha256: None,
        };
        let bytes = tensors(&policy).unwrap();
        let read = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let weight = read.tensor("layer0.weight").unwrap();
        assert_eq!(weight.shape(), [3, 2]);
        let values: Vec<f32> =
            weight.data().chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(values, network.weights(0));
        let (_, metadata) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
        assert_eq!(metadata.metadata().as_ref().unwrap()["mfea-rl.task"], "cartpole:B");
    }
}
