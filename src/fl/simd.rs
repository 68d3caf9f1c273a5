//! The element-wise part of the fused LSTM cell ([`super::cell`]): gate activations, the cell
//! update and its derivative, over whole rows at a time so that the compiler vectorises them.
//!
//! `exp` is Cephes' `expf` (Cody–Waite range reduction and a degree-5 polynomial, ≤ 2 ulp) and
//! `tanh` Cephes' `tanhf` (an odd polynomial below 0.625, `exp` above), written without
//! branches or library calls so that loops over them vectorise; libm's scalar `expf`/`tanhf`
//! were a fifth of the training time. The kernels are compiled three times, for AVX-512, for
//! AVX2 + FMA (the widest the CPU has is chosen at run time) and for the x86-64 baseline. All
//! give the same bits: Rust never contracts `a · b + c` into a fused multiply-add, so the wider
//! instructions compute the same IEEE operations in the same order.

/// `f32` rounding constant 1.5 · 2²³: adding and subtracting it rounds to the nearest integer.
const ROUND: f32 = 12_582_912.0;

#[inline(always)]
fn exp(x: f32) -> f32 {
    // Above 88 the result is not representable once scaled by 2¹²⁸; below −87.3 it underflows.
    let x = x.clamp(-87.336_54, 88.0);
    let shifted = x * std::f32::consts::LOG2_E + ROUND;
    let n = shifted - ROUND;
    // ln 2 split in two so that n · C1 is exact.
    let r = (x - n * 0.693_359_4) - n * -2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 5e-1;
    let y = p * (r * r) + r + 1.0;
    // 2ⁿ from the integer held in the low mantissa bits of `shifted`: integer operations only.
    let two_n = f32::from_bits(shifted.to_bits().wrapping_sub(0x4B40_0000 - 127) << 23);
    y * two_n
}

#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let z = x * x;
    let small =
        ((((-5.704_988_7e-3 * z + 2.063_909e-2) * z - 5.373_971_6e-2) * z + 1.333_144_2e-1) * z
            - 3.333_328e-1)
            * z
            * x
            + x;
    let e = exp(-2.0 * a);
    let large = ((1.0 - e) / (1.0 + e)).copysign(x);
    if a < 0.625 { small } else { large }
}

/// The instruction sets a kernel is compiled for, widest first.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum Isa {
    Avx512,
    Avx2Fma,
    Baseline,
}

impl Isa {
    /// The widest set this CPU has (std caches the detection: a load per call).
    fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return match has!("avx512f") {
                    true => Self::Avx512,
                    false => Self::Avx2Fma,
                };
            }
        }
        Self::Baseline
    }

    /// Every set this CPU has, widest first.
    #[cfg(test)]
    fn available() -> Vec<Self> {
        let all = [Self::Avx512, Self::Avx2Fma, Self::Baseline];
        let widest = all.iter().position(|&s| s == Self::detected()).unwrap_or(2);
        all[widest..].to_vec()
    }
}

/// `$name` calls `$body` compiled for the widest instruction set the CPU has; `$on` for the
/// set given, which must be one the CPU has (at most [`Isa::detected`]).
macro_rules! dispatch {
    ($name:ident, $on:ident($($arg:ident: $ty:ty),*) => $body:ident) => {
        #[allow(clippy::too_many_arguments)]
        pub fn $name($($arg: $ty),*) {
            $on(Isa::detected(), $($arg),*)
        }

        #[allow(clippy::too_many_arguments)]
        fn $on(isa: Isa, $($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                fn widest($($arg: $ty),*) {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                fn wide($($arg: $ty),*) {
                    $body($($arg),*)
                }
                match isa {
                    // SAFETY: callers pass only sets the CPU has (see the macro's contract).
                    Isa::Avx512 => return unsafe { widest($($arg),*) },
                    // SAFETY: as above.
                    Isa::Avx2Fma => return unsafe { wide($($arg),*) },
                    Isa::Baseline => {}
                }
            }
            let _ = isa;
            $body($($arg),*)
        }
    };
}

/// One time step of `m` rows: activates the pre-activations `gates` (`m × 4H`, blocks i, f,
/// o, g) in place, then writes the cell state `c = f ⊙ c_prev + i ⊙ g`, its `tanh` and the
/// hidden state `h = o ⊙ tanh(c)` (each `m × H`).
#[inline(always)]
fn cell_forward_rows(
    gates: &mut [f32],
    c_prev: &[f32],
    c: &mut [f32],
    tanh_c: &mut [f32],
    h: &mut [f32],
    hidden: usize,
) {
    let rows = gates
        .chunks_exact_mut(4 * hidden)
        .zip(c_prev.chunks_exact(hidden))
        .zip(c.chunks_exact_mut(hidden))
        .zip(tanh_c.chunks_exact_mut(hidden))
        .zip(h.chunks_exact_mut(hidden));
    for ((((g, cp), c), tc), h) in rows {
        let (sig, cand) = g.split_at_mut(3 * hidden);
        sig.iter_mut().for_each(|v| *v = sigmoid(*v));
        cand.iter_mut().for_each(|v| *v = tanh(*v));
        let (i, rest) = sig.split_at(hidden);
        let (f, o) = rest.split_at(hidden);
        for ((((&i, &f), &g), &cp), c) in i.iter().zip(f).zip(&*cand).zip(cp).zip(&mut *c) {
            *c = f * cp + i * g;
        }
        for (((&c, tc), h), &o) in c.iter().zip(tc.iter_mut()).zip(h.iter_mut()).zip(o) {
            *tc = tanh(c);
            *h = o * *tc;
        }
    }
}

/// Back-propagation through one time step of `m` rows, from the saved activated `gates`,
/// `c_prev` and `tanh_c`: `dh_next` holds dL/dh_t from the later step on entry, `dc_next`
/// dL/dc_t from the later step on entry and dL/dc_{t−1} on exit; `dz` receives dL/dz_t
/// (the pre-activation gradient, `m × 4H`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn cell_backward_rows(
    gates: &[f32],
    c_prev: &[f32],
    tanh_c: &[f32],
    dh_out: &[f32],
    dh_next: &[f32],
    dc_next: &mut [f32],
    dz: &mut [f32],
    hidden: usize,
) {
    let rows = gates
        .chunks_exact(4 * hidden)
        .zip(dz.chunks_exact_mut(4 * hidden))
        .zip(c_prev.chunks_exact(hidden))
        .zip(tanh_c.chunks_exact(hidden))
        .zip(dh_out.chunks_exact(hidden))
        .zip(dh_next.chunks_exact(hidden))
        .zip(dc_next.chunks_exact_mut(hidden));
    for ((((((g, dz), cp), tc), dho), dhn), dcn) in rows {
        let (i, rest) = g.split_at(hidden);
        let (f, rest) = rest.split_at(hidden);
        let (o, gg) = rest.split_at(hidden);
        let (dzi, rest) = dz.split_at_mut(hidden);
        let (dzf, rest) = rest.split_at_mut(hidden);
        let (dzo, dzg) = rest.split_at_mut(hidden);
        for j in 0..hidden {
            let (i, f, o, g, tc) = (i[j], f[j], o[j], gg[j], tc[j]);
            let dh = dho[j] + dhn[j];
            let dc = dcn[j] + dh * o * (1.0 - tc * tc);
            dzi[j] = dc * g * i * (1.0 - i);
            dzf[j] = dc * cp[j] * f * (1.0 - f);
            dzo[j] = dh * tc * o * (1.0 - o);
            dzg[j] = dc * i * (1.0 - g * g);
            dcn[j] = dc * f;
        }
    }
}

dispatch!(cell_forward, cell_forward_on(gates: &mut [f32], c_prev: &[f32], c: &mut [f32], tanh_c: &mut [f32], h: &mut [f32], hidden: usize) => cell_forward_rows);
dispatch!(cell_backward, cell_backward_on(gates: &[f32], c_prev: &[f32], tanh_c: &[f32], dh_out: &[f32], dh_next: &[f32], dc_next: &mut [f32], dz: &mut [f32], hidden: usize) => cell_backward_rows);

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> impl Iterator<Item = f32> {
        (-40_000..=40_000).map(|k| k as f32 * 5e-4)
    }

    #[test]
    fn exp_sigmoid_and_tanh_are_accurate() {
        for x in grid() {
            let (e, want) = (exp(x), f64::from(x).exp());
            assert!(((f64::from(e) - want) / want).abs() < 3e-7, "exp({x})");
            let s = f64::from(sigmoid(x)) - 1.0 / (1.0 + (-f64::from(x)).exp());
            assert!(s.abs() < 2e-7, "sigmoid({x})");
            let (t, want) = (f64::from(tanh(x)), f64::from(x).tanh());
            assert!((t - want).abs() <= 2e-7 * want.abs().max(1e-3), "tanh({x})");
        }
        assert_eq!(exp(-200.0), exp(-87.336_54));
        assert!(exp(200.0).is_finite());
        assert_eq!(sigmoid(-200.0), sigmoid(-88.0));
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
        assert_eq!(tanh(0.0), 0.0);
    }

    #[test]
    fn every_instruction_set_gives_the_baseline_bits() {
        let hidden = 5;
        let m = 3;
        let gates: Vec<f32> = (0..m * 4 * hidden)
            .map(|k| (k as f32 * 0.37).sin() * 4.0)
            .collect();
        let c_prev: Vec<f32> = (0..m * hidden).map(|k| (k as f32 * 0.11).cos()).collect();
        let dh: Vec<f32> = (0..m * hidden).map(|k| k as f32 * 0.1 - 0.5).collect();
        let tanh_c: Vec<f32> = c_prev.iter().map(|&c| tanh(c)).collect();
        let run = |isa: Isa| {
            let mut activated = gates.clone();
            let mut out = vec![vec![0f32; m * hidden]; 3];
            let [c, tc, h] = &mut out[..] else {
                unreachable!()
            };
            cell_forward_on(isa, &mut activated, &c_prev, c, tc, h, hidden);
            let mut dc = dh.clone();
            let mut dz = vec![0f32; m * 4 * hidden];
            cell_backward_on(
                isa, &activated, &c_prev, &tanh_c, &dh, &dh, &mut dc, &mut dz, hidden,
            );
            (activated, out, dc, dz)
        };
        let mut baseline = gates.clone();
        let mut out = vec![vec![0f32; m * hidden]; 3];
        let [c, tc, h] = &mut out[..] else {
            unreachable!()
        };
        cell_forward_rows(&mut baseline, &c_prev, c, tc, h, hidden);
        let mut dc = dh.clone();
        let mut dz = vec![0f32; m * 4 * hidden];
        cell_backward_rows(
            &baseline, &c_prev, &tanh_c, &dh, &dh, &mut dc, &mut dz, hidden,
        );
        let expected = (baseline, out, dc, dz);
        let sets = Isa::available();
        assert_eq!(sets.last(), Some(&Isa::Baseline));
        for isa in sets {
            assert_eq!(run(isa), expected, "{isa:?}");
        }
        let mut dispatched = gates.clone();
        let mut out = vec![vec![0f32; m * hidden]; 3];
        let [c, tc, h] = &mut out[..] else {
            unreachable!()
        };
        cell_forward(&mut dispatched, &c_prev, c, tc, h, hidden);
        assert_eq!((dispatched, out), (expected.0, expected.1));
    }
}
