//! `mfea-rl verify-math`: the four-lane `sin`, `cos` and `pow(x, 2)` against libm's, bit for
//! bit, over as many random inputs as asked (see `mfea_rl::vecmath::compare`).

use std::time::Instant;

use anyhow::bail;
use clap::Args;
use mfea_rl::vecmath::{Comparison, VectorLibm, compare};
use rayon::prelude::*;

/// Compare the four-lane sin, cos and pow(x, 2) that the physics uses with this machine's libm,
/// bit for bit, on random inputs (physics-sized angles, every exponent the fast paths serve,
/// values next to multiples of pi/2 and to the method's range boundaries, raw bit patterns,
/// and vectors whose four lanes all lie in one path's range).
/// Fails on any difference. Build with --release.
#[derive(Debug, Args)]
pub struct VerifyMathCommand {
    /// Inputs to compare; each goes through all three functions.
    #[arg(long, default_value_t = 10_000_000, value_parser = super::bench::at_least_one_u64)]
    inputs: u64,
    /// Seed of the inputs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Inputs per unit of parallel work: fixed, so the inputs do not depend on the thread count.
const BLOCK: u64 = 1 << 20;

impl VerifyMathCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let Some(lanes) = VectorLibm::detect() else {
            bail!(
                "the four-lane math is off on this machine (it needs AVX2, FMA and glibc's FMA variant \
                 of sin and cos); the physics calls libm one value at a time, so there is nothing to verify"
            );
        };
        let started = Instant::now();
        let blocks = self.inputs.div_ceil(BLOCK);
        let results: Vec<Comparison> = (0..blocks)
            .into_par_iter()
            .map(|b| compare(lanes, self.seed, b * BLOCK, BLOCK.min(self.inputs - b * BLOCK), 5))
            .collect();
        let mismatches: u64 = results.iter().map(|r| r.mismatch_count).sum();
        println!(
            "compared {} inputs through cos, sin and pow(x, 2) ({} values) in {:.1} s: {} differ from libm",
            self.inputs,
            3 * self.inputs,
            started.elapsed().as_secs_f64(),
            mismatches
        );
        for m in results.iter().flat_map(|r| &r.mismatches).take(10) {
            println!(
                "  {}({:e} = {:#018x}): libm {:#018x}, four-lane {:#018x}",
                m.function,
                m.input,
                m.input.to_bits(),
                m.libm.to_bits(),
                m.lanes.to_bits()
            );
        }
        if mismatches > 0 {
            bail!("{mismatches} results differ from libm");
        }
        Ok(())
    }
}
