//! Sixteen f32 lanes as one value, on whatever vector unit the CPU has: the batched network's
//! only arithmetic is lane-wise IEEE multiply, add and `max(y, 0)`, each rounded exactly once,
//! so every implementation here gives the same bits; they differ in speed only.

#![allow(unsafe_op_in_unsafe_fn)]

/// Inputs evaluated together by [`Mlp::forward_lanes`](super::Mlp::forward_lanes): one episode
/// per lane.
pub const LANES: usize = 16;
/// One value per lane.
pub type Lanes = [f32; LANES];

/// Lane-wise operations on 16 f32 values. Implementations are `unsafe` to call because the
/// caller must run on a CPU with the instructions they use.
pub(super) trait Vec16: Copy {
    /// Vector registers one value takes.
    const REGISTERS: usize;
    unsafe fn load(lanes: &Lanes) -> Self;
    unsafe fn store(self, lanes: &mut Lanes);
    unsafe fn splat(value: f32) -> Self;
    unsafe fn add(self, other: Self) -> Self;
    unsafe fn mul(self, other: Self) -> Self;
    /// `if y > 0 { y } else { 0 }` per lane (so -0.0 and NaN become +0.0).
    unsafe fn relu(self) -> Self;
}

#[derive(Clone, Copy)]
pub(super) struct Portable(Lanes);

impl Vec16 for Portable {
    const REGISTERS: usize = 4;
    #[inline(always)]
    unsafe fn load(lanes: &Lanes) -> Self {
        Portable(*lanes)
    }
    #[inline(always)]
    unsafe fn store(self, lanes: &mut Lanes) {
        *lanes = self.0;
    }
    #[inline(always)]
    unsafe fn splat(value: f32) -> Self {
        Portable([value; LANES])
    }
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l] + other.0[l]))
    }
    #[inline(always)]
    unsafe fn mul(self, other: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l] * other.0[l]))
    }
    #[inline(always)]
    unsafe fn relu(self) -> Self {
        Portable(self.0.map(|y| if y > 0.0 { y } else { 0.0 }))
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::{Avx2, Avx2First8, Avx512, Sse2, Sse2First4};

#[cfg(target_arch = "x86_64")]
mod x86 {
    #![allow(unsafe_op_in_unsafe_fn)]

    use std::arch::x86_64::*;

    use super::{Lanes, Vec16};

    // `max_ps(y, 0)` returns its second operand when the lanes compare unordered or equal, so
    // NaN and -0.0 give +0.0, exactly as `if y > 0 { y } else { 0 }`.

    #[derive(Clone, Copy)]
    pub struct Sse2([__m128; 4]);

    impl Vec16 for Sse2 {
        const REGISTERS: usize = 4;
        #[inline(always)]
        unsafe fn load(lanes: &Lanes) -> Self {
            let p = lanes.as_ptr();
            Sse2([_mm_loadu_ps(p), _mm_loadu_ps(p.add(4)), _mm_loadu_ps(p.add(8)), _mm_loadu_ps(p.add(12))])
        }
        #[inline(always)]
        unsafe fn store(self, lanes: &mut Lanes) {
            let p = lanes.as_mut_ptr();
            for (k, v) in self.0.into_iter().enumerate() {
                _mm_storeu_ps(p.add(4 * k), v);
            }
        }
        #[inline(always)]
        unsafe fn splat(value: f32) -> Self {
            Sse2([_mm_set1_ps(value); 4])
        }
        #[inline(always)]
        unsafe fn add(self, o: Self) -> Self {
            Sse2(std::array::from_fn(|k| _mm_add_ps(self.0[k], o.0[k])))
        }
        #[inline(always)]
        unsafe fn mul(self, o: Self) -> Self {
            Sse2(std::array::from_fn(|k| _mm_mul_ps(self.0[k], o.0[k])))
        }
        #[inline(always)]
        unsafe fn relu(self) -> Self {
            Sse2(self.0.map(|v| _mm_max_ps(v, _mm_setzero_ps())))
        }
    }

    #[derive(Clone, Copy)]
    pub struct Avx2([__m256; 2]);

    impl Vec16 for Avx2 {
        const REGISTERS: usize = 2;
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn load(lanes: &Lanes) -> Self {
            let p = lanes.as_ptr();
            Avx2([_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8))])
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn store(self, lanes: &mut Lanes) {
            let p = lanes.as_mut_ptr();
            _mm256_storeu_ps(p, self.0[0]);
            _mm256_storeu_ps(p.add(8), self.0[1]);
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn splat(value: f32) -> Self {
            Avx2([_mm256_set1_ps(value); 2])
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn add(self, o: Self) -> Self {
            Avx2([_mm256_add_ps(self.0[0], o.0[0]), _mm256_add_ps(self.0[1], o.0[1])])
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn mul(self, o: Self) -> Self {
            Avx2([_mm256_mul_ps(self.0[0], o.0[0]), _mm256_mul_ps(self.0[1], o.0[1])])
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn relu(self) -> Self {
            let zero = _mm256_setzero_ps();
            Avx2([_mm256_max_ps(self.0[0], zero), _mm256_max_ps(self.0[1], zero)])
        }
    }

    /// Lanes 0 to 3 only, for blocks with few episodes left: the others are neither read nor
    /// written (a store leaves them as they were).
    #[derive(Clone, Copy)]
    pub struct Sse2First4(__m128);

    impl Vec16 for Sse2First4 {
        const REGISTERS: usize = 1;
        #[inline(always)]
        unsafe fn load(lanes: &Lanes) -> Self {
            Sse2First4(_mm_loadu_ps(lanes.as_ptr()))
        }
        #[inline(always)]
        unsafe fn store(self, lanes: &mut Lanes) {
            _mm_storeu_ps(lanes.as_mut_ptr(), self.0);
        }
        #[inline(always)]
        unsafe fn splat(value: f32) -> Self {
            Sse2First4(_mm_set1_ps(value))
        }
        #[inline(always)]
        unsafe fn add(self, o: Self) -> Self {
            Sse2First4(_mm_add_ps(self.0, o.0))
        }
        #[inline(always)]
        unsafe fn mul(self, o: Self) -> Self {
            Sse2First4(_mm_mul_ps(self.0, o.0))
        }
        #[inline(always)]
        unsafe fn relu(self) -> Self {
            Sse2First4(_mm_max_ps(self.0, _mm_setzero_ps()))
        }
    }

    /// Lanes 0 to 7 only (see [`Sse2First4`]).
    #[derive(Clone, Copy)]
    pub struct Avx2First8(__m256);

    impl Vec16 for Avx2First8 {
        const REGISTERS: usize = 1;
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn load(lanes: &Lanes) -> Self {
            Avx2First8(_mm256_loadu_ps(lanes.as_ptr()))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn store(self, lanes: &mut Lanes) {
            _mm256_storeu_ps(lanes.as_mut_ptr(), self.0);
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn splat(value: f32) -> Self {
            Avx2First8(_mm256_set1_ps(value))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn add(self, o: Self) -> Self {
            Avx2First8(_mm256_add_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn mul(self, o: Self) -> Self {
            Avx2First8(_mm256_mul_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn relu(self) -> Self {
            Avx2First8(_mm256_max_ps(self.0, _mm256_setzero_ps()))
        }
    }

    #[derive(Clone, Copy)]
    pub struct Avx512(__m512);

    impl Vec16 for Avx512 {
        const REGISTERS: usize = 1;
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn load(lanes: &Lanes) -> Self {
            Avx512(_mm512_loadu_ps(lanes.as_ptr()))
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn store(self, lanes: &mut Lanes) {
            _mm512_storeu_ps(lanes.as_mut_ptr(), self.0);
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn splat(value: f32) -> Self {
            Avx512(_mm512_set1_ps(value))
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn add(self, o: Self) -> Self {
            Avx512(_mm512_add_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn mul(self, o: Self) -> Self {
            Avx512(_mm512_mul_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn relu(self) -> Self {
            Avx512(_mm512_max_ps(self.0, _mm512_setzero_ps()))
        }
    }
}
