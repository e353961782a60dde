//! AVX2 versions of the fast ψ walk's inner loop (`super::psi::walk`): four cells at a time, their
//! target cells computed in 64-bit lanes and their distances and ω codes gathered. Chosen at
//! run time ([`available`]); elsewhere the scalar loop runs. Each lane adds into one of the
//! scalar loop's four partial sums, and sums of f32 distances in f64 are exact, so the result
//! is bit-identical to the scalar loop's (tested in `psi`).

/// Whether this CPU runs [`gather_sum`] (x86-64 with AVX2), and [`simd_enabled`].
pub(super) fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        simd_enabled() && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the SIMD code paths (AVX2, chosen at run time where the CPU has it) may run: yes
/// unless the environment variable `MAPMERGE_NO_SIMD` is set when first asked, which runs the
/// portable paths everywhere (they give the same bits: what `tests/determinism.rs` checks).
pub fn simd_enabled() -> bool {
    static ENABLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ENABLED.get_or_init(|| std::env::var_os("MAPMERGE_NO_SIMD").is_none())
}

/// Where a walk starts and how it moves: padded fixed-point position of its first step and
/// the step, both 32.32.
#[derive(Debug, Clone, Copy)]
pub(super) struct Steps {
    pub(super) start: [i64; 2],
    pub(super) step: [i64; 2],
}

/// What the lanes add into: the four partial sums of all distances and of the occupied
/// cells' distances, and the ω codes' sum.
pub(super) struct Lanes<'a> {
    pub(super) all: &'a mut [f64; 4],
    pub(super) occupied: &'a mut [f64; 4],
    pub(super) code: &'a mut u32,
}

/// Sums the first `4·⌊count / 4⌋` steps of a walk: step k looks up entry
/// `((y + k·sy) >> 32)·w + ((x + k·sx) >> 32)` of `dist` (plus `n` when `KNOWN` and
/// `class[k]` is 1), adds it to lane `k mod 4` of `all` (and, times `mask[k]`, of
/// `occupied`, when `KNOWN`), and with `OMEGA` the same entry of `codes` to `code`. Returns
/// the number of steps done; the caller walks the rest.
///
/// # Safety
/// The CPU has AVX2 ([`available`]); every step's position lies in `[0, w·2³²)` ×
/// `[0, h·2³²)` for the `w × h` grid whose `n = w·h` entries (twice that when `KNOWN`)
/// `dist` and, with `OMEGA`, `codes` hold; `class` and `mask` (when `KNOWN`) have at least
/// `count` entries, each class 0 or 1.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn gather_sum<const OMEGA: bool, const KNOWN: bool>(
    walk: Steps,
    count: usize,
    (w, n): (usize, usize),
    (dist, codes): (&[f64], &[u32]),
    (class, mask): (&[u8], &[f64]),
    lanes: Lanes<'_>,
) -> usize {
    use std::arch::x86_64::*;
    let [x, y] = walk.start;
    let [sx, sy] = walk.step;
    let quads = count / 4;
    // SAFETY (whole body): the caller's contract; the gathers read entries the contract
    // keeps in bounds, the loads read `class` and `mask` within `count`.
    unsafe {
        let mut ux = _mm256_set_epi64x(x + 3 * sx, x + 2 * sx, x + sx, x);
        let mut uy = _mm256_set_epi64x(y + 3 * sy, y + 2 * sy, y + sy, y);
        let (dx, dy) = (_mm256_set1_epi64x(4 * sx), _mm256_set1_epi64x(4 * sy));
        let width = _mm256_set1_epi64x(w as i64);
        let offset = _mm256_set1_epi64x(n as i64);
        let one = _mm256_set1_epi64x(1);
        let mut all = _mm256_loadu_pd(lanes.all.as_ptr());
        let mut occupied = _mm256_loadu_pd(lanes.occupied.as_ptr());
        let mut code = _mm_setzero_si128();
        for q in 0..quads {
            let k = 4 * q;
            let cell = _mm256_add_epi64(
                _mm256_mul_epu32(_mm256_srli_epi64::<32>(uy), width),
                _mm256_srli_epi64::<32>(ux),
            );
            let index = if KNOWN {
                let bytes = std::ptr::read_unaligned(class.as_ptr().add(k) as *const u32);
                let c =
                    _mm256_and_si256(_mm256_cvtepu8_epi64(_mm_cvtsi32_si128(bytes as i32)), one);
                _mm256_add_epi64(cell, _mm256_mul_epu32(c, offset))
            } else {
                cell
            };
            let v = _mm256_i64gather_pd::<8>(dist.as_ptr(), index);
            all = _mm256_add_pd(all, v);
            if KNOWN {
                let m = _mm256_loadu_pd(mask.as_ptr().add(k));
                occupied = _mm256_add_pd(occupied, _mm256_mul_pd(v, m));
            }
            if OMEGA {
                let g = _mm256_i64gather_epi32::<4>(codes.as_ptr() as *const i32, index);
                code = _mm_add_epi32(code, g);
            }
            ux = _mm256_add_epi64(ux, dx);
            uy = _mm256_add_epi64(uy, dy);
        }
        _mm256_storeu_pd(lanes.all.as_mut_ptr(), all);
        _mm256_storeu_pd(lanes.occupied.as_mut_ptr(), occupied);
        let mut c = [0u32; 4];
        _mm_storeu_si128(c.as_mut_ptr() as *mut __m128i, code);
        *lanes.code = c.iter().fold(*lanes.code, |s, &v| s.wrapping_add(v));
    }
    4 * quads
}

/// The stand-in where AVX2 cannot exist: does nothing, so the scalar loop walks every step.
///
/// # Safety
/// None needed; `unsafe` for the same signature.
#[cfg(not(target_arch = "x86_64"))]
pub(super) unsafe fn gather_sum<const OMEGA: bool, const KNOWN: bool>(
    _walk: Steps,
    _count: usize,
    _sizes: (usize, usize),
    _tables: (&[f64], &[u32]),
    _cells: (&[u8], &[f64]),
    _lanes: Lanes<'_>,
) -> usize {
    0
}
