//! The unified search space against hand computations: |X^U| for every experiment of the paper,
//! and which gene becomes which weight.

use mfea_rl::env::TaskSpec;
use mfea_rl::policy::{Activation, UnifiedLayout};

fn layout(tasks: &[&str]) -> UnifiedLayout {
    let specs: Vec<TaskSpec> = tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
    UnifiedLayout::for_tasks(&specs, &[16, 16, 16], Activation::Relu, 3, (-1.0, 1.0)).unwrap()
}

fn names(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn all_of(env: &str) -> Vec<String> {
    ["A", "B", "C", "D"].iter().map(|p| format!("{env}:{p}")).collect()
}

#[test]
fn the_dimensions_match_the_paper_for_every_experiment() {
    let abc = |env: &str| ["A", "B", "C"].map(|p| format!("{env}:{p}")).to_vec();
    let nine: Vec<String> = [abc("cartpole"), abc("acrobot"), abc("pendulum")].concat();
    let twelve: Vec<String> = [all_of("cartpole"), all_of("acrobot"), all_of("pendulum")].concat();
    // Hand computation: shared slots are max over tasks of 4*16+16=80, 6*16+16=112, 3*16+16=64,
    // then 272 and 272; the last layers are 16*2+2=34, 16*3+3=51, 16*1+1=17.
    assert_eq!(layout(&names(&nine)).dimension, 112 + 272 + 272 + 3 * (34 + 51 + 17));
    assert_eq!(layout(&names(&nine)).dimension, 962);
    assert_eq!(layout(&names(&all_of("cartpole"))).dimension, 760);
    assert_eq!(layout(&names(&all_of("acrobot"))).dimension, 860);
    assert_eq!(layout(&names(&all_of("pendulum"))).dimension, 676);
    assert_eq!(layout(&["cartpole:A", "acrobot:A", "pendulum:A"]).dimension, 758);
    assert_eq!(layout(&names(&twelve)).dimension, 1064);
    // K = 1: a plain network.
    assert_eq!(layout(&["cartpole:A"]).dimension, 80 + 272 + 272 + 34);
    assert_eq!(layout(&["acrobot:A"]).dimension, 112 + 272 + 272 + 51);
    assert_eq!(layout(&["pendulum:A"]).dimension, 64 + 272 + 272 + 17);
}

#[test]
fn shared_layers_change_what_is_shared() {
    let tasks = [TaskSpec::parse("cartpole:A").unwrap(), TaskSpec::parse("acrobot:A").unwrap()];
    let dim = |l_sh| {
        UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, l_sh, (-1.0, 1.0))
            .unwrap()
            .dimension
    };
    assert_eq!(dim(0), (80 + 272 + 272 + 34) + (112 + 272 + 272 + 51));
    assert_eq!(dim(1), 112 + (272 + 272 + 34) + (272 + 272 + 51));
    assert_eq!(dim(4), 112 + 272 + 272 + 51);
    let error =
        UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, 5, (-1.0, 1.0)).unwrap_err();
    assert!(
        error.to_string().contains("setting `shared_layers` must be at most the number of layers"),
        "{error}"
    );
}

#[test]
fn decoding_reads_the_genes_a_hand_computation_predicts() {
    let abc = [
        "cartpole:A",
        "cartpole:B",
        "cartpole:C",
        "acrobot:A",
        "acrobot:B",
        "acrobot:C",
        "pendulum:A",
        "pendulum:B",
        "pendulum:C",
    ];
    let layout = layout(&abc);
    let d = layout.dimension;
    // Gene j = j / d: every weight reveals which gene it came from.
    let genome: Vec<f64> = (0..d).map(|j| j as f64 / d as f64).collect();
    let weight_of_gene = |j: usize| (-1.0 + 2.0 * (j as f64 / d as f64)) as f32;

    // cartpole:B (task 1), layer 0: kernel 4 x 16 at genes [0, 64), bias at [64, 80).
    let mlp = layout.decode(&genome, 1);
    assert_eq!(mlp.weights(0)[3 * 4 + 2], weight_of_gene(2 * 16 + 3)); // input 2 -> unit 3
    assert_eq!(mlp.bias(0)[5], weight_of_gene(64 + 5));
    // Layer 1 reads the second slot, which starts after the first slot's 112 genes.
    assert_eq!(mlp.weights(1)[7 * 16 + 9], weight_of_gene(112 + 9 * 16 + 7));
    assert_eq!(mlp.bias(2)[15], weight_of_gene(112 + 272 + 256 + 15));
    // Its own output layer: segment 1 of 34 genes after the 656 shared ones.
    assert_eq!(mlp.weights(3)[16 + 4], weight_of_gene(656 + 34 + 4 * 2 + 1)); // input 4 -> unit 1
    assert_eq!(mlp.bias(3)[1], weight_of_gene(656 + 34 + 32 + 1));

    // acrobot:A (task 3) reads all 112 genes of slot 0: kernel 6 x 16 then 16 biases.
    let mlp = layout.decode(&genome, 3);
    assert_eq!(mlp.weights(0)[15 * 6 + 5], weight_of_gene(5 * 16 + 15));
    assert_eq!(mlp.bias(0)[0], weight_of_gene(96));
    assert_eq!(mlp.weights(3)[2 * 16 + 15], weight_of_gene(656 + 3 * 34 + 15 * 3 + 2));
    assert_eq!(mlp.bias(3)[2], weight_of_gene(656 + 3 * 34 + 48 + 2));

    // pendulum:C (task 8) is the last segment, ending exactly at the dimension.
    let mlp = layout.decode(&genome, 8);
    assert_eq!(mlp.bias(3)[0], weight_of_gene(d - 1));
    assert_eq!(mlp.weights(0)[0], weight_of_gene(0));
}

#[test]
fn the_weight_range_maps_gene_zero_and_one_to_its_ends() {
    let tasks = [TaskSpec::parse("pendulum:A").unwrap()];
    let layout = UnifiedLayout::for_tasks(&tasks, &[4], Activation::Tanh, 1, (-0.5, 2.0)).unwrap();
    let mut genome = vec![0.0; layout.dimension];
    genome[1] = 1.0;
    genome[2] = 0.5;
    let mlp = layout.decode(&genome, 0);
    // Kernel 3 x 4: gene 1 is input 0 -> unit 1, gene 2 is input 0 -> unit 2.
    assert_eq!(mlp.weights(0)[0], -0.5);
    assert_eq!(mlp.weights(0)[3], 2.0);
    assert_eq!(mlp.weights(0)[2 * 3], 0.75);
}

#[test]
fn the_report_names_every_tasks_gene_ranges() {
    let layout = layout(&["cartpole:A", "acrobot:A"]);
    let report = layout.report(&["cartpole:A".into(), "acrobot:A".into()]);
    assert!(report.contains("unified dimension |X^U| = 741"), "{report}");
    assert!(report.contains("shared slot 0: genes [0, 112) (112 genes)"), "{report}");
    assert!(report.contains("layer 0   4 -> 16  weights [0, 64) bias [64, 80) (shared)"), "{report}");
    assert!(report.contains("layer 3  16 -> 3   weights [690, 738) bias [738, 741) (own)"), "{report}");
}

#[test]
fn a_task_listed_twice_is_refused_by_the_layout_command_as_by_pipelines() {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["layout", "cartpole:A", "acrobot:A", "cartpole:A"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let text = String::from_utf8_lossy(&output.stderr);
    assert!(
        text.contains(
            "setting `tasks` must be a list of distinct tasks, got `cartpole:A` (listed at positions 1 and 3)"
        ),
        "{text}"
    );
    assert!(output.stdout.is_empty());
}
