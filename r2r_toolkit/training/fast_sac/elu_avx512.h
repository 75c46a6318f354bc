/* ELU (alpha 1) and the bf16 <-> fp32 conversions on 16 fp32 lanes (AVX-512), shared by
 * elu_kernel.c and amx_kernels.c so that both give the same bits.
 *
 * exp is Cephes' expf as in elu_kernel.c's scalar code (x clamped at -87, k = floor(x log2 e + 1/2),
 * r = x - k ln 2 in two parts, degree-5 polynomial, times 2^k), here with the power of two applied
 * by vscalefps and the selects as masks: about 20 vector ops per 16 values. bf16 rounding is
 * round-to-nearest-even with NaN kept quiet, as torch's (and elu_kernel.c's to_bf16): vcvtneps2bf16
 * where the CPU has AVX512-BF16 (it differs only on denormal inputs, which take the bit path).
 */
#ifndef R2R_ELU_AVX512_H
#define R2R_ELU_AVX512_H
#if defined(__AVX512F__) && defined(__AVX512BW__)
#include <immintrin.h>
#include <stdint.h>

#define R2R_HAVE_ELU16 1

static inline __m512 elu16_ps(__m512 z) {
    const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
    __m512 x = _mm512_max_ps(_mm512_min_ps(z, zero), _mm512_set1_ps(-87.0f));  /* NaN -> 0, fixed below */
    __m512 k = _mm512_roundscale_ps(_mm512_fmadd_ps(x, _mm512_set1_ps(1.44269504088896341f), _mm512_set1_ps(0.5f)),
                                    _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512 r = _mm512_fnmadd_ps(k, _mm512_set1_ps(0.693359375f), x);
    r = _mm512_fnmadd_ps(k, _mm512_set1_ps(-2.12194440e-4f), r);
    __m512 p = _mm512_fmadd_ps(_mm512_set1_ps(1.9875691500e-4f), r, _mm512_set1_ps(1.3981999507e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
    p = _mm512_add_ps(_mm512_fmadd_ps(p, _mm512_mul_ps(r, r), r), one);
    __m512 e = _mm512_sub_ps(_mm512_scalef_ps(p, k), one);
    __mmask16 keep = _mm512_cmp_ps_mask(z, zero, _CMP_GT_OQ) | _mm512_cmp_ps_mask(z, z, _CMP_UNORD_Q);
    return _mm512_mask_mov_ps(e, keep, z);  /* z where z > 0 or NaN */
}

static inline __m512 bf16x16_to_ps(__m256i h) {
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
}

/* bf16 rounding on the bits (round to nearest even, NaN kept quiet): torch's, for every input */
static inline __m256i ps_to_bf16x16_bits(__m512 v) {
    __m512i u = _mm512_castps_si512(v);
    __m512i hi = _mm512_srli_epi32(u, 16);
    __m512i r = _mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7FFF)),
                                 _mm512_and_si512(hi, _mm512_set1_epi32(1)));
    r = _mm512_srli_epi32(r, 16);
    r = _mm512_mask_or_epi32(r, _mm512_cmp_ps_mask(v, v, _CMP_UNORD_Q), hi, _mm512_set1_epi32(0x40));
    return _mm512_cvtepi32_epi16(r);
}

#if defined(__AVX512BF16__)
/* vcvtneps2bf16 gives the same bits except that it flushes denormal inputs to zero: those (rare)
 * vectors take the bit path */
static inline __m256i ps_to_bf16x16(__m512 v) {
    if (__builtin_expect(_mm512_fpclass_ps_mask(v, 0x20) != 0, 0)) return ps_to_bf16x16_bits(v);
    return (__m256i)_mm512_cvtneps_pbh(v);
}
#else
static inline __m256i ps_to_bf16x16(__m512 v) { return ps_to_bf16x16_bits(v); }
#endif

/* z[0:n] (bf16) <- bf16(elu(z + b)), n <= 16, masked at the tail */
static inline void bias_elu16_bf16(uint16_t *z, const float *b, int n) {
    __mmask16 m = (__mmask16)(n >= 16 ? 0xFFFF : (1u << n) - 1u);
    __m512 v = _mm512_add_ps(bf16x16_to_ps(_mm256_maskz_loadu_epi16(m, z)), _mm512_maskz_loadu_ps(m, b));
    _mm256_mask_storeu_epi16(z, m, ps_to_bf16x16(elu16_ps(v)));
}

/* z[0:n] (fp32) <- elu(z + b), n <= 16 */
static inline void bias_elu16_f32(float *z, const float *b, int n) {
    __mmask16 m = (__mmask16)(n >= 16 ? 0xFFFF : (1u << n) - 1u);
    __m512 v = _mm512_add_ps(_mm512_maskz_loadu_ps(m, z), _mm512_maskz_loadu_ps(m, b));
    _mm512_mask_storeu_ps(z, m, elu16_ps(v));
}
#endif
#endif
