//! Continuous benchmark functions as tasks: the nine two-task problems of the CEC 2017
//! multitask single-objective benchmark (`cec17`), whose fitness is the negated objective of a
//! decoded genome. No network and no episodes: task `t` reads the genome's first `dim` genes
//! `y`, maps them to its box (`x = lower + (upper - lower) * y`, in f64), shifts and rotates
//! them (`z = M (x - o)`) and takes the function's value at `z`.
//!
//! The arithmetic is plain f64 in a fixed order (written out on each function), and the
//! elementary functions come from the `libm` crate (a pure-Rust port of musl's libm, with no
//! run-time choice of kernels), so an objective has the same bits on every x86-64 CPU.
//!
//! Pure: the data are compiled in (`data/cec17/`, see `cec17.rs`); nothing here reads a file.
//! Not here: how genomes are evaluated in bulk (see `eval`).

mod cec17;

use std::sync::Arc;

pub use cec17::{CEC17, PROBLEMS, Problem, problem_data};

use crate::{Error, Result};

/// The family name that selects a function task: `cec17:CI-HS:1`.
pub(crate) const FAMILY: &str = "cec17";

/// One of the benchmark's seven base functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Function {
    Sphere,
    Rosenbrock,
    Ackley,
    Rastrigin,
    Griewank,
    Weierstrass,
    Schwefel,
}

impl Function {
    pub const ALL: [Function; 7] = [
        Function::Sphere,
        Function::Rosenbrock,
        Function::Ackley,
        Function::Rastrigin,
        Function::Griewank,
        Function::Weierstrass,
        Function::Schwefel,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Function::Sphere => "Sphere",
            Function::Rosenbrock => "Rosenbrock",
            Function::Ackley => "Ackley",
            Function::Rastrigin => "Rastrigin",
            Function::Griewank => "Griewank",
            Function::Weierstrass => "Weierstrass",
            Function::Schwefel => "Schwefel",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The function at `z`. Sums run over `i` ascending; the order of each term's operations
    /// is as written in the arms below, and a reference must follow it to agree to the last
    /// bits (ours: `tests/python/cec17_reference.py`).
    pub fn value(self, z: &[f64]) -> f64 {
        use std::f64::consts::{E, PI};
        let d = z.len() as f64;
        match self {
            // sum z_i^2
            Function::Sphere => z.iter().fold(0.0, |s, &v| s + v * v),
            // sum_{i < D-1} 100 (z_{i+1} - z_i^2)^2 + (z_i - 1)^2
            Function::Rosenbrock => z.windows(2).fold(0.0, |s, w| {
                let (a, b) = (w[1] - w[0] * w[0], w[0] - 1.0);
                s + (100.0 * (a * a) + b * b)
            }),
            // 20 + e - 20 exp(-0.2 sqrt(sum z_i^2 / D)) - exp(sum cos(2 pi z_i) / D)
            Function::Ackley => {
                let squares = z.iter().fold(0.0, |s, &v| s + v * v);
                let cosines = z.iter().fold(0.0, |s, &v| s + libm::cos(2.0 * PI * v));
                20.0 + E - 20.0 * libm::exp(-0.2 * libm::sqrt(squares / d)) - libm::exp(cosines / d)
            }
            // sum z_i^2 - 10 cos(2 pi z_i) + 10
            Function::Rastrigin => {
                z.iter().fold(0.0, |s, &v| s + (v * v - 10.0 * libm::cos(2.0 * PI * v) + 10.0))
            }
            // 1 + sum z_i^2 / 4000 - prod cos(z_i / sqrt(i)), i from 1
            Function::Griewank => {
                let squares = z.iter().fold(0.0, |s, &v| s + v * v);
                let product = z
                    .iter()
                    .enumerate()
                    .fold(1.0, |p, (i, &v)| p * libm::cos(v / libm::sqrt((i + 1) as f64)));
                1.0 + squares / 4000.0 - product
            }
            // sum_i sum_k a^k cos(2 pi b^k (z_i + 0.5)) - D sum_k a^k cos(pi b^k),
            // a = 0.5, b = 3, k = 0..=20 (a^k and b^k are exact)
            Function::Weierstrass => {
                let terms = |v: f64| {
                    (0..=WEIERSTRASS_K).fold(0.0, |s, k| {
                        let (a, b) = (0.5f64.powi(k), 3f64.powi(k));
                        s + a * libm::cos(2.0 * PI * b * (v + 0.5))
                    })
                };
                let offset =
                    (0..=WEIERSTRASS_K).fold(0.0, |s, k| s + 0.5f64.powi(k) * libm::cos(PI * 3f64.powi(k)));
                z.iter().fold(0.0, |s, &v| s + terms(v)) - d * offset
            }
            // 418.9829 D - sum z_i sin(sqrt(|z_i|))
            Function::Schwefel => {
                418.9829 * d - z.iter().fold(0.0, |s, &v| s + v * libm::sin(libm::sqrt(v.abs())))
            }
        }
    }
}

/// Weierstrass's last power: k = 0..=20.
const WEIERSTRASS_K: i32 = 20;

/// One task of a benchmark problem: its function, its box and the shift and rotation its
/// decoded variables go through.
#[derive(Debug, Clone)]
pub struct FunctionTask {
    pub problem: Problem,
    /// 1 or 2.
    pub index: u32,
    pub function: Function,
    pub dim: usize,
    pub lower: f64,
    pub upper: f64,
    /// Whether the benchmark rotates this task (otherwise `rotation` is the identity and the
    /// product is skipped: the identity gives the same bits).
    pub rotated: bool,
    /// The optimum's offset o, `dim` values.
    pub shift: Arc<[f64]>,
    /// M, `dim` rows of `dim` values, row-major.
    pub rotation: Arc<[f64]>,
}

/// Two tasks are the same when they name the same problem's task: the data are the build's.
impl PartialEq for FunctionTask {
    fn eq(&self, other: &Self) -> bool {
        self.problem == other.problem && self.index == other.index
    }
}

impl FunctionTask {
    /// Task `index` (1 or 2) of `problem`.
    pub fn new(problem: Problem, index: u32) -> Result<Self> {
        let data = problem_data(problem)?;
        let task = usize::try_from(index).ok().and_then(|i| i.checked_sub(1)).and_then(|i| data.get(i));
        task.cloned().ok_or_else(|| Error::TaskSyntax {
            spec: format!("{FAMILY}:{}:{index}", problem.name()),
            reason: "a CEC 2017 problem has the tasks 1 and 2".to_string(),
        })
    }

    /// `cec17:CI-HS:1`.
    pub fn name(&self) -> String {
        format!("{FAMILY}:{}:{}", self.problem.name(), self.index)
    }

    /// The objective of the genome whose first `dim` genes are `genes` (each in [0, 1]);
    /// `scratch` holds the decoded and rotated variables between calls.
    pub fn objective(&self, genes: &[f64], scratch: &mut Vec<f64>) -> f64 {
        let dim = self.dim;
        scratch.clear();
        scratch.extend(
            genes[..dim]
                .iter()
                .zip(self.shift.iter())
                .map(|(&y, &o)| (self.lower + (self.upper - self.lower) * y) - o),
        );
        self.value_of_shifted(scratch)
    }

    /// The objective at a point `x` of the task's own box (not the unified space).
    pub fn objective_at(&self, x: &[f64]) -> f64 {
        let mut scratch: Vec<f64> = x.iter().zip(self.shift.iter()).map(|(&v, &o)| v - o).collect();
        self.value_of_shifted(&mut scratch)
    }

    /// The function at `M s`, where `scratch` holds `s = x - o` (`dim` values).
    fn value_of_shifted(&self, scratch: &mut Vec<f64>) -> f64 {
        let dim = self.dim;
        if !self.rotated {
            return self.function.value(scratch);
        }
        // z_r = sum_c M[r][c] s_c, c ascending.
        for r in 0..dim {
            let row = &self.rotation[r * dim..(r + 1) * dim];
            let z = row.iter().zip(&scratch[..dim]).fold(0.0, |s, (&m, &v)| s + m * v);
            scratch.push(z);
        }
        self.function.value(&scratch[dim..])
    }
}
