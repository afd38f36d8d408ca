//! Runtime CPU dispatch for the BVH's kernels: the one module with `unsafe` outside the FFI
//! layers.
//!
//! The library is built for any x86-64 CPU. The traversal and intersection kernels are generic
//! over a [`Simd`] token and its lane types, and each [`Kernel`] is compiled three times: for
//! AVX-512, for AVX2 with FMA, and for a portable baseline (plain lane loops, SSE2 on x86-64).
//! [`Isa`] says which one a tree runs; [`Isa::configured`] picks the best the CPU has, or the
//! one `CLUSTRAY_ISA` names. Valgrind's virtual CPU has no AVX-512, so under valgrind the best
//! is AVX2.
//!
//! Every path gives the same answers bit for bit: each lane operation is the same IEEE
//! operation on every path, and a fused multiply-add is fused on every path (the baseline
//! computes it exactly, [`fma_lanes`]).
//!
//! Soundness rests on two rules. The AVX tokens ([`x86::Avx2`], [`x86::Avx512`]) are made only in the
//! `#[target_feature]` entry functions below, which [`dispatch`] calls only for an ISA a
//! [`Selected`] confirmed at run time. The AVX lane types have private fields and are made only
//! through a token ([`Make`]), so a lane value exists only on a CPU that runs its instructions.
//! The kernels must be inlined into those entry functions to be compiled with their features:
//! everything a kernel calls is `#[inline(always)]`, and no kernel runs its work inside a
//! closure or a library generic (`array::from_fn`) that may stay out of line: those are
//! compiled without the features, and every lane operation in them becomes a call.
#![allow(unsafe_code)]

use std::fmt;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Not, Sub};

/// The instruction sets the BVH's kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// Plain lane loops: any CPU (SSE2 on x86-64).
    Baseline,
    /// AVX2 with FMA, BMI1/2, LZCNT and POPCNT (x86-64-v3).
    Avx2,
    /// AVX-512 F/VL/BW/DQ/CD on top of AVX2 (x86-64-v4).
    Avx512,
}

/// The environment variable that forces an instruction set: `avx512`, `avx2` or `baseline`.
pub const ISA_ENV: &str = "CLUSTRAY_ISA";

/// A `CLUSTRAY_ISA` value that names no instruction set, or one this CPU lacks.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum IsaError {
    /// Not one of the names.
    #[error("{ISA_ENV}={0:?} is not an instruction set (expected avx512, avx2 or baseline)")]
    Unknown(String),
    /// The CPU cannot run it.
    #[error("{ISA_ENV}={0}: this CPU cannot run it (available: {1})")]
    Unavailable(&'static str, String),
}

impl Isa {
    /// Every instruction set, best first.
    pub const ALL: [Isa; 3] = [Isa::Avx512, Isa::Avx2, Isa::Baseline];

    /// The name `CLUSTRAY_ISA` and reports use.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses a name (case-insensitive).
    pub fn parse(s: &str) -> Option<Isa> {
        Isa::ALL
            .into_iter()
            .find(|i| i.name().eq_ignore_ascii_case(s.trim()))
    }

    /// Whether this CPU (and its operating system) runs the instruction set.
    pub fn available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => x86::has_avx2(),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => x86::has_avx2() && x86::has_avx512(),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }

    /// The instruction sets this CPU runs, best first.
    pub fn all_available() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.available()).collect()
    }

    /// The best instruction set this CPU runs.
    pub fn best() -> Isa {
        Isa::ALL
            .into_iter()
            .find(|i| i.available())
            .unwrap_or(Isa::Baseline)
    }

    /// The instruction set `CLUSTRAY_ISA` forces, checked against the CPU; [`Isa::best`] when
    /// it is unset or empty.
    pub fn from_env() -> Result<Isa, IsaError> {
        match std::env::var(ISA_ENV) {
            Ok(v) if !v.trim().is_empty() => Isa::requested(&v),
            _ => Ok(Isa::best()),
        }
    }

    /// The instruction set named `name`, if this CPU runs it.
    pub fn requested(name: &str) -> Result<Isa, IsaError> {
        let isa = Isa::parse(name).ok_or_else(|| IsaError::Unknown(name.to_string()))?;
        if isa.available() {
            Ok(isa)
        } else {
            let names: Vec<&str> = Isa::all_available().iter().map(|i| i.name()).collect();
            Err(IsaError::Unavailable(isa.name(), names.join(", ")))
        }
    }

    /// What new trees run: [`Isa::from_env`], read once per process; the best available when
    /// `CLUSTRAY_ISA` is invalid (the command line and the C ABI's device creation report that
    /// as an error before building anything).
    pub fn configured() -> Isa {
        static CONFIGURED: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *CONFIGURED.get_or_init(|| Isa::from_env().unwrap_or_else(|_| Isa::best()))
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An instruction set confirmed to run on this CPU: the only way to reach [`dispatch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Selected(Isa);

impl Selected {
    /// `isa`, if this CPU runs it.
    pub fn new(isa: Isa) -> Option<Selected> {
        isa.available().then_some(Selected(isa))
    }

    /// [`Isa::configured`] (always available).
    pub fn configured() -> Selected {
        Selected::new(Isa::configured()).unwrap_or(Selected(Isa::Baseline))
    }

    /// The instruction set.
    pub fn isa(self) -> Isa {
        self.0
    }
}

/// Work generic over the instruction set: [`dispatch`] runs it with the token of one.
/// Implementations mark `run` `#[inline(always)]`, and everything it calls too, so the whole
/// kernel is compiled inside the entry function that enables the instruction set's features.
pub(crate) trait Kernel {
    /// What the kernel returns.
    type Output;
    /// Runs the kernel on the lanes of `s`.
    fn run<S: Simd>(self, s: S) -> Self::Output;
}

/// Runs `k` on the instruction set `sel`.
#[inline]
pub(crate) fn dispatch<K: Kernel>(sel: Selected, k: K) -> K::Output {
    match sel.0 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Selected` holds `Avx512` only once `Isa::available` found its features.
        Isa::Avx512 => unsafe { x86::run_avx512(k) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Selected` holds `Avx2` only once `Isa::available` found its features.
        Isa::Avx2 => unsafe { x86::run_avx2(k) },
        _ => k.run(Portable),
    }
}

/// A vector of `f32` lanes. Comparisons return masks (all bits set in a true lane).
pub(crate) trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + Not<Output = Self>
{
    /// The lanes as an array.
    type Array: Copy + AsRef<[f32]> + AsMut<[f32]>;
    /// The lanes as an array.
    fn to_array(self) -> Self::Array;
    /// `minps`: the second operand where either is NaN.
    fn fmin(self, o: Self) -> Self;
    /// `maxps`: the second operand where either is NaN.
    fn fmax(self, o: Self) -> Self;
    /// Ordered `==`.
    fn eq(self, o: Self) -> Self;
    /// Unordered `!=`: true where either is NaN.
    fn ne(self, o: Self) -> Self;
    /// Ordered `<`.
    fn lt(self, o: Self) -> Self;
    /// Ordered `>`.
    fn gt(self, o: Self) -> Self;
    /// Ordered `<=`.
    fn le(self, o: Self) -> Self;
    /// Whether any lane of a mask is set.
    fn any(self) -> bool;
    /// Bit `l` set where lane `l`'s sign bit is (a mask's true lanes).
    fn bitmask(self) -> u32;
    /// `self * a + b`, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `b - self * a`, rounded once.
    fn mul_neg_add(self, a: Self, b: Self) -> Self;
    /// Per lane, `t` where the mask `self` is set, else `f`.
    fn select(self, t: Self, f: Self) -> Self;
}

/// Making lane vectors of type `L`: only tokens do, so a value proves its token was made.
pub(crate) trait Make<L: Lanes>: Copy {
    /// Every lane `x`.
    fn splat(self, x: f32) -> L;
    /// The lanes of `a`.
    fn load(self, a: L::Array) -> L;
}

/// An instruction set's token: its lane types and the operations beyond lane arithmetic.
pub(crate) trait Simd: Copy + Make<Self::F4> + Make<Self::F8> {
    /// Four lanes.
    type F4: Lanes<Array = [f32; 4]>;
    /// Eight lanes.
    type F8: Lanes<Array = [f32; 8]>;
    /// Whether a fused multiply-add is one instruction (else it is exact but slow, and the
    /// slab test takes its subtracting form).
    const FAST_FMA: bool;

    /// Eight lanes, each `x`.
    #[inline(always)]
    fn s8(self, x: f32) -> Self::F8 {
        Make::<Self::F8>::splat(self, x)
    }
    /// The eight lanes of `a`.
    #[inline(always)]
    fn v8(self, a: [f32; 8]) -> Self::F8 {
        Make::<Self::F8>::load(self, a)
    }
    /// The four lanes of `a`.
    #[inline(always)]
    fn v4(self, a: [f32; 4]) -> Self::F4 {
        Make::<Self::F4>::load(self, a)
    }
    /// The 8x8 transpose: lane `j` of output `i` is lane `i` of input `j`.
    fn transpose8(self, rows: [Self::F8; 8]) -> [Self::F8; 8];
    /// Bit `i` set where `x[i] != y` (eight lanes).
    fn ne_u32x8(self, x: &[u32; 8], y: u32) -> u32;
}

/// True where rounding the `f64` value `s` to `f32` may differ from rounding the exact value it
/// was rounded from: `s` halfway between two `f32` values (the 29 bits below `f32` precision
/// are `1000...0`) or nonzero below `f32::MIN_POSITIVE`.
#[inline(always)]
fn needs_fallback(s: f64) -> bool {
    let half = s.to_bits() & 0x1fff_ffff == 0x1000_0000;
    let tiny = s.abs() < f32::MIN_POSITIVE as f64 && s != 0.0;
    half || tiny
}

/// `a * b + c` rounded once, lane by lane, without a fused instruction (where the build's
/// target has one, it is used): the product of two `f32` is exact in `f64` and the sum is
/// rounded to `f64` once, so rounding that to `f32` is correct unless the `f64` sum lies
/// exactly halfway between two `f32` values (the only case where rounding twice differs from
/// rounding once) or in the `f32` subnormal range; those rare lanes take the library's
/// correctly rounded `mul_add`.
#[inline(always)]
fn fma_lanes<const N: usize>(a: [f32; N], b: [f32; N], c: [f32; N]) -> [f32; N] {
    if cfg!(any(target_feature = "fma", target_arch = "aarch64")) {
        return std::array::from_fn(|l| a[l].mul_add(b[l], c[l]));
    }
    let s: [f64; N] = std::array::from_fn(|l| a[l] as f64 * b[l] as f64 + c[l] as f64);
    let mut r: [f32; N] = std::array::from_fn(|l| s[l] as f32);
    if s.iter().any(|&x| needs_fallback(x)) {
        for l in 0..N {
            if needs_fallback(s[l]) {
                r[l] = a[l].mul_add(b[l], c[l]);
            }
        }
    }
    r
}

/// The baseline token: plain lane loops, which the compiler vectorises for the target CPU of
/// the build (SSE2 on x86-64).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable;

/// `N` lanes as a plain array (the baseline).
#[derive(Clone, Copy, Debug)]
pub(crate) struct P<const N: usize>([f32; N]);

const TRUE: f32 = f32::from_bits(u32::MAX);

impl<const N: usize> P<N> {
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        P(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }
    #[inline(always)]
    fn bits2(self, o: Self, f: impl Fn(u32, u32) -> u32) -> Self {
        self.map2(o, |a, b| f32::from_bits(f(a.to_bits(), b.to_bits())))
    }
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f32, f32) -> bool) -> Self {
        self.map2(o, |a, b| if f(a, b) { TRUE } else { 0.0 })
    }
}

macro_rules! portable_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for P<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                self.map2(o, |a, b| a $op b)
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);
portable_op!(Div, div, /);

impl<const N: usize> BitAnd for P<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        self.bits2(o, |a, b| a & b)
    }
}

impl<const N: usize> BitOr for P<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        self.bits2(o, |a, b| a | b)
    }
}

impl<const N: usize> Not for P<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        P(self.0.map(|a| f32::from_bits(!a.to_bits())))
    }
}

impl<const N: usize> Lanes for P<N>
where
    [f32; N]: AsRef<[f32]> + AsMut<[f32]>,
{
    type Array = [f32; N];
    #[inline(always)]
    fn to_array(self) -> [f32; N] {
        self.0
    }
    #[inline(always)]
    fn fmin(self, o: Self) -> Self {
        self.map2(o, |a, b| if a < b { a } else { b })
    }
    #[inline(always)]
    fn fmax(self, o: Self) -> Self {
        self.map2(o, |a, b| if a > b { a } else { b })
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn ne(self, o: Self) -> Self {
        self.cmp(o, |a, b| a != b)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().any(|x| x.to_bits() != 0)
    }
    #[inline(always)]
    fn bitmask(self) -> u32 {
        (0..N).fold(0, |m, l| m | (self.0[l].to_bits() >> 31) << l)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        P(fma_lanes(self.0, a.0, b.0))
    }
    #[inline(always)]
    fn mul_neg_add(self, a: Self, b: Self) -> Self {
        P(fma_lanes(self.0.map(|x| -x), a.0, b.0))
    }
    #[inline(always)]
    fn select(self, t: Self, f: Self) -> Self {
        P(std::array::from_fn(|l| {
            if self.0[l].to_bits() >> 31 != 0 {
                t.0[l]
            } else {
                f.0[l]
            }
        }))
    }
}

impl<const N: usize> Make<P<N>> for Portable
where
    [f32; N]: AsRef<[f32]> + AsMut<[f32]>,
{
    #[inline(always)]
    fn splat(self, x: f32) -> P<N> {
        P([x; N])
    }
    #[inline(always)]
    fn load(self, a: [f32; N]) -> P<N> {
        P(a)
    }
}

impl Simd for Portable {
    type F4 = P<4>;
    type F8 = P<8>;
    const FAST_FMA: bool = false;
    #[inline(always)]
    fn transpose8(self, rows: [P<8>; 8]) -> [P<8>; 8] {
        std::array::from_fn(|i| P(std::array::from_fn(|j| rows[j].0[i])))
    }
    #[inline(always)]
    fn ne_u32x8(self, x: &[u32; 8], y: u32) -> u32 {
        (0..8).fold(0, |m, i| m | ((x[i] != y) as u32) << i)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Kernel, Lanes, Make, Simd};
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Not, Sub};

    pub(super) fn has_avx2() -> bool {
        is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("bmi1")
            && is_x86_feature_detected!("bmi2")
            && is_x86_feature_detected!("lzcnt")
            && is_x86_feature_detected!("popcnt")
    }

    pub(super) fn has_avx512() -> bool {
        is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512vl")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx512cd")
    }

    /// The AVX2 token. Made only in [`run_avx2`].
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx2(());

    /// The AVX-512 token. Made only in [`run_avx512`]. Its eight-lane code is the AVX2 lane
    /// types' compiled with AVX-512 enabled (EVEX encodings, mask-register compares).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx512(());

    /// Runs `k` compiled for the AVX2 path (x86-64-v3 less F16C, MOVBE and XSAVE, which it
    /// does not use).
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    pub(super) fn run_avx2<K: Kernel>(k: K) -> K::Output {
        k.run(Avx2(()))
    }

    /// Runs `k` compiled for the AVX-512 path (x86-64-v4 less the same).
    #[target_feature(
        enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,avx512f,avx512vl,avx512bw,avx512dq,avx512cd"
    )]
    pub(super) fn run_avx512<K: Kernel>(k: K) -> K::Output {
        k.run(Avx512(()))
    }

    /// Four lanes in an SSE register, with the AVX2 path's VEX encodings and FMA. Exists only
    /// on a CPU with AVX2 and FMA (made only through [`Avx2`] or [`Avx512`]).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct A4(__m128);

    /// Eight lanes in an AVX register. Exists only on a CPU with AVX2 and FMA.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct A8(__m256);

    /// Calls an AVX/FMA intrinsic from a lane method. The lane methods carry no target
    /// features themselves; they are inlined into the entry functions that do.
    macro_rules! avx {
        ($e:expr) => {
            // SAFETY: lane values of `A4`/`A8` exist only on CPUs with AVX2 and FMA (they are
            // made only through the `Avx2`/`Avx512` tokens, which exist only inside the entry
            // functions `dispatch` calls after checking the CPU).
            unsafe { $e }
        };
    }

    macro_rules! binop {
        ($t:ident, $tr:ident, $f:ident, $intr:ident) => {
            impl $tr for $t {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    $t(avx!($intr(self.0, o.0)))
                }
            }
        };
    }
    binop!(A4, Add, add, _mm_add_ps);
    binop!(A4, Sub, sub, _mm_sub_ps);
    binop!(A4, Mul, mul, _mm_mul_ps);
    binop!(A4, Div, div, _mm_div_ps);
    binop!(A4, BitAnd, bitand, _mm_and_ps);
    binop!(A4, BitOr, bitor, _mm_or_ps);
    binop!(A8, Add, add, _mm256_add_ps);
    binop!(A8, Sub, sub, _mm256_sub_ps);
    binop!(A8, Mul, mul, _mm256_mul_ps);
    binop!(A8, Div, div, _mm256_div_ps);
    binop!(A8, BitAnd, bitand, _mm256_and_ps);
    binop!(A8, BitOr, bitor, _mm256_or_ps);

    impl Not for A4 {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            A4(avx!(_mm_xor_ps(
                self.0,
                _mm_castsi128_ps(_mm_set1_epi32(-1))
            )))
        }
    }

    impl Not for A8 {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            A8(avx!(_mm256_xor_ps(
                self.0,
                _mm256_castsi256_ps(_mm256_set1_epi32(-1))
            )))
        }
    }

    impl Lanes for A4 {
        type Array = [f32; 4];
        #[inline(always)]
        fn to_array(self) -> [f32; 4] {
            let mut a = [0.0; 4];
            avx!(_mm_storeu_ps(a.as_mut_ptr(), self.0));
            a
        }
        #[inline(always)]
        fn fmin(self, o: Self) -> Self {
            A4(avx!(_mm_min_ps(self.0, o.0)))
        }
        #[inline(always)]
        fn fmax(self, o: Self) -> Self {
            A4(avx!(_mm_max_ps(self.0, o.0)))
        }
        #[inline(always)]
        fn eq(self, o: Self) -> Self {
            A4(avx!(_mm_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn ne(self, o: Self) -> Self {
            A4(avx!(_mm_cmp_ps::<_CMP_NEQ_UQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            A4(avx!(_mm_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self {
            A4(avx!(_mm_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self {
            A4(avx!(_mm_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.bitmask() != 0
        }
        #[inline(always)]
        fn bitmask(self) -> u32 {
            avx!(_mm_movemask_ps(self.0)) as u32
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            A4(avx!(_mm_fmadd_ps(self.0, a.0, b.0)))
        }
        #[inline(always)]
        fn mul_neg_add(self, a: Self, b: Self) -> Self {
            A4(avx!(_mm_fnmadd_ps(self.0, a.0, b.0)))
        }
        #[inline(always)]
        fn select(self, t: Self, f: Self) -> Self {
            A4(avx!(_mm_blendv_ps(f.0, t.0, self.0)))
        }
    }

    impl Lanes for A8 {
        type Array = [f32; 8];
        #[inline(always)]
        fn to_array(self) -> [f32; 8] {
            let mut a = [0.0; 8];
            avx!(_mm256_storeu_ps(a.as_mut_ptr(), self.0));
            a
        }
        #[inline(always)]
        fn fmin(self, o: Self) -> Self {
            A8(avx!(_mm256_min_ps(self.0, o.0)))
        }
        #[inline(always)]
        fn fmax(self, o: Self) -> Self {
            A8(avx!(_mm256_max_ps(self.0, o.0)))
        }
        #[inline(always)]
        fn eq(self, o: Self) -> Self {
            A8(avx!(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn ne(self, o: Self) -> Self {
            A8(avx!(_mm256_cmp_ps::<_CMP_NEQ_UQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            A8(avx!(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self {
            A8(avx!(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self {
            A8(avx!(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)))
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.bitmask() != 0
        }
        #[inline(always)]
        fn bitmask(self) -> u32 {
            avx!(_mm256_movemask_ps(self.0)) as u32
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            A8(avx!(_mm256_fmadd_ps(self.0, a.0, b.0)))
        }
        #[inline(always)]
        fn mul_neg_add(self, a: Self, b: Self) -> Self {
            A8(avx!(_mm256_fnmadd_ps(self.0, a.0, b.0)))
        }
        #[inline(always)]
        fn select(self, t: Self, f: Self) -> Self {
            A8(avx!(_mm256_blendv_ps(f.0, t.0, self.0)))
        }
    }

    /// The 8x8 transpose on AVX registers (unpack, shuffle, then swap 128-bit halves).
    #[inline(always)]
    fn transpose(r: [A8; 8]) -> [A8; 8] {
        avx!({
            let a0 = _mm256_unpacklo_ps(r[0].0, r[1].0);
            let a1 = _mm256_unpackhi_ps(r[0].0, r[1].0);
            let a2 = _mm256_unpacklo_ps(r[2].0, r[3].0);
            let a3 = _mm256_unpackhi_ps(r[2].0, r[3].0);
            let a4 = _mm256_unpacklo_ps(r[4].0, r[5].0);
            let a5 = _mm256_unpackhi_ps(r[4].0, r[5].0);
            let a6 = _mm256_unpacklo_ps(r[6].0, r[7].0);
            let a7 = _mm256_unpackhi_ps(r[6].0, r[7].0);
            let b0 = _mm256_shuffle_ps::<0x44>(a0, a2);
            let b1 = _mm256_shuffle_ps::<0xee>(a0, a2);
            let b2 = _mm256_shuffle_ps::<0x44>(a1, a3);
            let b3 = _mm256_shuffle_ps::<0xee>(a1, a3);
            let b4 = _mm256_shuffle_ps::<0x44>(a4, a6);
            let b5 = _mm256_shuffle_ps::<0xee>(a4, a6);
            let b6 = _mm256_shuffle_ps::<0x44>(a5, a7);
            let b7 = _mm256_shuffle_ps::<0xee>(a5, a7);
            [
                A8(_mm256_permute2f128_ps::<0x20>(b0, b4)),
                A8(_mm256_permute2f128_ps::<0x20>(b1, b5)),
                A8(_mm256_permute2f128_ps::<0x20>(b2, b6)),
                A8(_mm256_permute2f128_ps::<0x20>(b3, b7)),
                A8(_mm256_permute2f128_ps::<0x31>(b0, b4)),
                A8(_mm256_permute2f128_ps::<0x31>(b1, b5)),
                A8(_mm256_permute2f128_ps::<0x31>(b2, b6)),
                A8(_mm256_permute2f128_ps::<0x31>(b3, b7)),
            ]
        })
    }

    #[inline(always)]
    fn ne_u32x8(x: &[u32; 8], y: u32) -> u32 {
        avx!({
            let v = _mm256_loadu_si256(x.as_ptr().cast());
            let eq = _mm256_cmpeq_epi32(v, _mm256_set1_epi32(y as i32));
            !(_mm256_movemask_ps(_mm256_castsi256_ps(eq)) as u32) & 0xff
        })
    }

    /// The lane types and operations both AVX tokens share.
    macro_rules! avx_token {
        ($tok:ident) => {
            impl Make<A4> for $tok {
                #[inline(always)]
                fn splat(self, x: f32) -> A4 {
                    A4(avx!(_mm_set1_ps(x)))
                }
                #[inline(always)]
                fn load(self, a: [f32; 4]) -> A4 {
                    A4(avx!(_mm_loadu_ps(a.as_ptr())))
                }
            }
            impl Make<A8> for $tok {
                #[inline(always)]
                fn splat(self, x: f32) -> A8 {
                    A8(avx!(_mm256_set1_ps(x)))
                }
                #[inline(always)]
                fn load(self, a: [f32; 8]) -> A8 {
                    A8(avx!(_mm256_loadu_ps(a.as_ptr())))
                }
            }
            impl Simd for $tok {
                type F4 = A4;
                type F8 = A8;
                const FAST_FMA: bool = true;
                #[inline(always)]
                fn transpose8(self, rows: [A8; 8]) -> [A8; 8] {
                    transpose(rows)
                }
                #[inline(always)]
                fn ne_u32x8(self, x: &[u32; 8], y: u32) -> u32 {
                    ne_u32x8(x, y)
                }
            }
        };
    }
    avx_token!(Avx2);
    avx_token!(Avx512);
}

#[cfg(test)]
mod tests;
