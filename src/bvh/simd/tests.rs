//! Tests of `simd`.

use super::*;
use crate::bvh::test_rng::Lcg;

fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}
fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Lane results of every operation on `a`, `b`, `c` (eight lanes), as bits, each with
/// whether it is arithmetic (a NaN result's payload may then differ between paths: the
/// compiler may swap the operands of `+` and `*`, and of a fused multiply-add).
struct AllOps {
    a: [f32; 8],
    b: [f32; 8],
    c: [f32; 8],
}

type Op<'a, L> = (bool, &'a dyn Fn(L, L, L) -> L);

impl Kernel for &AllOps {
    type Output = Vec<(bool, [u32; 8])>;
    fn run<S: Simd>(self, s: S) -> Vec<(bool, [u32; 8])> {
        let (a, b, c) = (s.v8(self.a), s.v8(self.b), s.v8(self.c));
        let bits = |x: [f32; 8]| x.map(f32::to_bits);
        let mut out = Vec::new();
        let ops8: [Op<'_, S::F8>; 17] = [
            (true, &|x, y, _| x + y),
            (true, &|x, y, _| x - y),
            (true, &|x, y, _| x * y),
            (true, &|x, y, _| x / y),
            (false, &|x, y, _| x.fmin(y)),
            (false, &|x, y, _| x.fmax(y)),
            (false, &|x, y, _| x & y),
            (false, &|x, y, _| x | y),
            (false, &|x, _, _| !x),
            (false, &|x, y, _| x.eq(y)),
            (false, &|x, y, _| x.ne(y)),
            (false, &|x, y, _| x.lt(y)),
            (false, &|x, y, _| x.gt(y)),
            (false, &|x, y, _| x.le(y)),
            (true, &|x, y, z| x.mul_add(y, z)),
            (true, &|x, y, z| x.mul_neg_add(y, z)),
            (false, &|x, y, z| x.lt(z).select(x, y)),
        ];
        for (arith, f) in ops8 {
            out.push((arith, bits(f(a, b, c).to_array())));
        }
        let (m, any) = (a.ne(b).bitmask(), a.lt(b).any());
        out.push((false, [m, any as u32, 0, 0, 0, 0, 0, 0]));
        let ops4: [Op<'_, S::F4>; 9] = [
            (true, &|x, y, _| x + y),
            (true, &|x, y, _| x * y),
            (true, &|x, y, _| x / y),
            (false, &|x, y, _| x.fmin(y)),
            (false, &|x, y, _| x.fmax(y)),
            (false, &|x, y, _| x.le(y) & !x.eq(y)),
            (true, &|x, y, z| x.mul_add(y, z)),
            (true, &|x, y, z| x.mul_neg_add(y, z)),
            (false, &|x, y, z| x.gt(z).select(x, y)),
        ];
        let lo = |x: [f32; 8]| s.v4([x[0], x[1], x[2], x[3]]);
        let hi = |x: [f32; 8]| s.v4([x[4], x[5], x[6], x[7]]);
        for (arith, f) in ops4 {
            let l = f(lo(self.a), lo(self.b), lo(self.c));
            let h = f(hi(self.a), hi(self.b), hi(self.c));
            let (m, l, h) = (l.bitmask() | h.bitmask() << 4, l.to_array(), h.to_array());
            // A NaN's sign may differ between paths: its mask bit is not compared.
            let nan = (0..8).fold(0, |n, i| {
                let x = if i < 4 { l[i] } else { h[i - 4] };
                n | (x.is_nan() as u32) << i
            });
            let m = m & !nan;
            out.push((
                arith,
                bits([l[0], l[1], l[2], l[3], h[0], h[1], h[2], h[3]]),
            ));
            out.push((false, [m, 0, 0, 0, 0, 0, 0, 0]));
        }
        let rows: [S::F8; 8] =
            std::array::from_fn(|i| s.v8(std::array::from_fn(|j| self.a[j] + i as f32)));
        for r in s.transpose8(rows) {
            out.push((false, bits(r.to_array())));
        }
        let u = self.c.map(|x| x.to_bits() % 3);
        out.push((false, [s.ne_u32x8(&u, 1), 0, 0, 0, 0, 0, 0, 0]));
        out
    }
}

/// Every lane operation gives the same bits on every available instruction set (a NaN
/// result of arithmetic may differ in payload, never in being NaN), and `fmin`/`fmax`
/// follow `minps`/`maxps` (the second operand where either is NaN), which the box and
/// triangle tests rely on.
#[test]
fn every_isa_gives_the_same_lanes() {
    let special = [
        f32::NAN,
        -f32::NAN,
        0.0,
        -0.0,
        1.0,
        -1.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e-40,
        3.4e38,
        f32::MIN_POSITIVE,
    ];
    let mut g = Lcg(3);
    let pick = |g: &mut Lcg| {
        if g.f() < 0.3 {
            special[(g.f() * special.len() as f32) as usize % special.len()]
        } else {
            g.r(-4.0, 4.0) * [1.0, 1e-20, 1e20][(g.f() * 3.0) as usize % 3]
        }
    };
    let isas = Isa::all_available();
    eprintln!("instruction sets: {isas:?}");
    for case in 0..2000 {
        let ops = AllOps {
            a: std::array::from_fn(|_| pick(&mut g)),
            b: std::array::from_fn(|_| pick(&mut g)),
            c: std::array::from_fn(|_| pick(&mut g)),
        };
        let want = dispatch(Selected(Isa::Baseline), &ops);
        for &isa in &isas {
            let got = dispatch(Selected::new(isa).expect("available"), &ops);
            assert_eq!(got.len(), want.len());
            for (k, ((arith, w), (_, x))) in want.iter().zip(&got).enumerate() {
                for l in 0..8 {
                    let (p, q) = (f32::from_bits(w[l]), f32::from_bits(x[l]));
                    assert!(
                        w[l] == x[l] || (*arith && p.is_nan() && q.is_nan()),
                        "case {case}, {isa}, op {k}, lane {l}: {:#x} vs {:#x}",
                        w[l],
                        x[l]
                    );
                }
            }
        }
        for l in 0..8 {
            let (p, q) = (ops.a[l], ops.b[l]);
            assert_eq!(want[4].1[l], fmin(p, q).to_bits());
            assert_eq!(want[5].1[l], fmax(p, q).to_bits());
        }
    }
}

/// The baseline's fused multiply-add is correctly rounded: against the library's
/// `mul_add`, on random operands and on operands built so that the `f64` sum often lands
/// exactly halfway between two `f32` values, where rounding twice goes wrong (the test
/// checks that it does go wrong there without the fallback).
#[test]
fn fma_lanes_are_correctly_rounded() {
    let mut g = Lcg(17);
    let (mut fallback, mut wrong) = (0, 0);
    for case in 0..400_000 {
        let (a, b, c) = if case % 2 == 0 {
            let e = |g: &mut Lcg| 2f32.powi((g.f() * 60.0) as i32 - 30);
            (
                g.r(-2.0, 2.0) * e(&mut g),
                g.r(-2.0, 2.0) * e(&mut g),
                g.r(-2.0, 2.0) * e(&mut g),
            )
        } else {
            // a * b within 2^-24 of half an ulp of c.
            let c = g.r(1.0, 2.0) * 2f32.powi((g.f() * 40.0) as i32 - 20);
            let half = (c.next_up() - c) * 0.5;
            let a = g.r(1.0, 2.0);
            let sign = if case % 4 == 1 { 1.0 } else { -1.0 };
            (a, sign * half / a, c)
        };
        let want = a.mul_add(b, c);
        let s = a as f64 * b as f64 + c as f64;
        fallback += needs_fallback(s) as usize;
        wrong += ((s as f32).to_bits() != want.to_bits()) as usize;
        let lanes = fma_lanes([a, b, c, 1.0], [b, a, a, 2.0], [c, c, b, 3.0]);
        assert_eq!(lanes[0].to_bits(), want.to_bits(), "{a} * {b} + {c}");
        assert_eq!(lanes[1].to_bits(), want.to_bits(), "{b} * {a} + {c}");
        assert_eq!(lanes[2].to_bits(), c.mul_add(a, b).to_bits());
        assert_eq!(lanes[3], 5.0);
    }
    assert!(
        cfg!(target_feature = "fma") || (fallback > 100 && wrong > 10),
        "fallback {fallback}, double-rounding errors {wrong}"
    );
}

#[test]
fn names_parse_and_the_baseline_is_always_there() {
    for isa in Isa::ALL {
        assert_eq!(Isa::parse(isa.name()), Some(isa));
        assert_eq!(Isa::parse(&isa.name().to_uppercase()), Some(isa));
    }
    assert_eq!(Isa::parse("sse9"), None);
    assert!(matches!(Isa::requested("sse9"), Err(IsaError::Unknown(_))));
    assert_eq!(Isa::requested("baseline"), Ok(Isa::Baseline));
    assert!(Isa::best().available());
    assert!(Isa::all_available().contains(&Isa::Baseline));
    for isa in Isa::ALL {
        if !isa.available() {
            let e = Isa::requested(isa.name()).expect_err("not available");
            assert!(e.to_string().contains("cannot run"), "{e}");
        }
    }
}
