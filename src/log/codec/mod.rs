//! Conversions between our types and the log's protobuf messages, both ways, one file per
//! family of messages: the run's header (`run`), genomes (`genome`), and the events after them
//! (`events`). Each kind of event is an [`Encode`] of the payload the engine reports and a
//! [`Decode`] of the record the reader gives back; a decoder that fails gives the reason as a
//! `String`, which the reader turns into a `Corrupt` error naming the file. The genome encoder
//! alone is written by hand, for speed.
//!
//! Not here: reading or writing files (see `reader` and `recorder`), or which kinds there are
//! (the list in `engine`, from which both dispatch).

mod events;
mod genome;
mod learners;
mod run;

pub(super) use events::update_record;

use super::RunHeader;
use super::genes::HeldGenes;
use crate::config::AlgorithmSettings;

/// An event's payload as the recorder writes it.
pub(super) trait Encode {
    /// Its message's bytes; `held` holds the genes written before where the log writes genes
    /// compactly.
    fn encode(&self, held: Option<&mut HeldGenes>) -> Vec<u8>;

    /// The iteration its message moves the log's logical clock to, for the kinds that open one
    /// (a genome, a training episode, an update).
    fn clock(&self) -> Option<u32> {
        None
    }
}

/// An event's record as the reader decodes it from its message `M`, checked against its run.
pub(super) trait Decode<M>: Sized {
    fn from_message(message: M, run: &mut RunShape) -> Result<Self, String>;

    /// The generation whose messages it belongs to: a log read in progress keeps those up to its
    /// last complete generation. `None`: kept whatever the cut.
    fn generation(&self) -> Option<u32>;

    /// Drops what a summary of the run does not need (see `read_log_summary`).
    fn summarise(&mut self, _run: &RunShape) {}
}

/// The payload of a plain kind of event: its protobuf message itself, built in the list's entry
/// from the event's fields (see `engine::with_events!`). Its record is the message as decoded,
/// so such a kind needs no codec of its own.
#[allow(dead_code, reason = "only a plain kind's entry builds one; today's kinds check their records")]
pub(super) struct Plain<M>(pub M);

impl<M: prost::Message> Encode for Plain<M> {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        self.0.encode_to_vec()
    }
}

/// A plain kind's record: the message, unchecked but for its decoding. Its generation, for the
/// cut of a log in progress, is the field the list's entry names (`by`), not this method's.
impl<M: prost::Message + Default> Decode<M> for M {
    fn from_message(message: M, _: &mut RunShape) -> Result<Self, String> {
        Ok(message)
    }

    fn generation(&self) -> Option<u32> {
        None
    }
}

/// What decoding a run's messages checks them against, read from its `/run` message, and the
/// genes held to rebuild compact genomes.
#[derive(Debug, Default)]
pub(super) struct RunShape {
    pub tasks: usize,
    /// Genes of an evolved genome (0 for a gradient learner).
    pub dimension: usize,
    /// Per task, the weights of a learned network (none for the evolutionary family).
    pub weights: Vec<usize>,
    /// mfea-dql: a genome has genes or a learned network's weights.
    pub mixed: bool,
    pub obs_widths: Vec<usize>,
    pub held: HeldGenes,
}

impl RunShape {
    pub(super) fn of(header: &RunHeader) -> Result<Self, String> {
        let layout = header.experiment().layout().map_err(|e| format!("its /run message: {e}"))?;
        // A learner's genomes are its task network's weights instead of genes.
        let learned = || layout.tasks.iter().map(|t| t.shape.layer_params().iter().sum()).collect();
        let (dimension, weights, mixed) = match &header.settings.algorithm {
            AlgorithmSettings::Gradient(_) => (0, learned(), false),
            AlgorithmSettings::Hybrid { .. } => (layout.dimension, learned(), true),
            AlgorithmSettings::Evolution(_) => (layout.dimension, Vec::new(), false),
        };
        Ok(Self {
            tasks: header.tasks.len(),
            dimension,
            weights,
            mixed,
            obs_widths: header.tasks.iter().map(|t| t.obs_dim()).collect(),
            held: HeldGenes::default(),
        })
    }
}

#[cfg(test)]
mod tests {
    use prost::Message as _;

    use super::*;
    use crate::log::proto;

    #[test]
    fn a_plain_kinds_message_reads_back_as_it_was_written() {
        let message =
            proto::Divergence { iteration: 3, task: 1, update: 9, quantity: "loss".into(), value: f64::NAN };
        let bytes = Plain(message.clone()).encode(None);
        let decoded = proto::Divergence::decode(bytes.as_slice()).unwrap();
        let record =
            <proto::Divergence as Decode<_>>::from_message(decoded, &mut RunShape::default()).unwrap();
        assert_eq!((record.iteration, record.task, record.update), (3, 1, 9));
        assert_eq!((record.quantity.as_str(), record.value.to_bits()), ("loss", f64::NAN.to_bits()));
        assert_eq!(record.generation(), None);
    }
}
