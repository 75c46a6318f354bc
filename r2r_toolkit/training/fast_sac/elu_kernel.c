/* Fused in-place bias + ELU (alpha 1) for the fast SAC's manual engine.
 *
 * One pass over a layer's output instead of eager PyTorch's bias copy / cast / clamp / exp /
 * subtract / maximum / cast: each element is read once, computed in fp32 and written once. The loops are plain C
 * that the compiler vectorises (-O3 -march=native).
 *
 * exp is Cephes' expf (range reduction by ln 2 split in two, degree-5 polynomial, relative
 * error ~1e-7 on the reduced range), evaluated only for z <= 0 where ELU needs it:
 *   elu(z) = z for z > 0, exp(z) - 1 otherwise (as the eager kernel computes it).
 * bf16 <-> fp32: bf16 is the top half of an fp32; rounding to bf16 is round-to-nearest-even,
 * NaN stays NaN. Built and loaded by kernels.py.
 */
#include <stdint.h>
#include <string.h>
#include <math.h>

static inline float exp_nonpositive(float x) {
    x = x < -87.0f ? -87.0f : x;                   /* exp(-87) ~ 1.6e-38, still normal */
    float k = floorf(x * 1.44269504088896341f + 0.5f);
    float r = x - k * 0.693359375f;
    r = r - k * -2.12194440e-4f;
    float p = 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    p = p * r * r + r + 1.0f;
    int32_t n = (int32_t)k;                        /* in [-126, 0] */
    uint32_t bits = (uint32_t)(n + 127) << 23;
    float s;
    memcpy(&s, &bits, sizeof s);
    return p * s;
}

static inline float elu1(float z) {
    float e = exp_nonpositive(z < 0.0f ? z : 0.0f) - 1.0f;
    return z > 0.0f ? z : (z == z ? e : z);        /* z == z: keep NaN */
}

static inline float bf16_to_f32(uint16_t h) {
    uint32_t u = (uint32_t)h << 16;
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint16_t f32_to_bf16(float f) {
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
    uint32_t nan = ((u >> 16) | 0x40u);
    return (uint16_t)(((u & 0x7FFFFFFFu) > 0x7F800000u) ? nan : rounded);
}

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__)
/* AVX-512 paths, 16 lanes at a time with masked tails: the same arithmetic as the scalar code
 * (Cephes expf, 2^k by scalef, round-to-nearest-even bf16 with NaN kept); gcc's own
 * vectorisation of the scalar loops is about half as fast. */
#include <immintrin.h>
#define R2R_AVX512 1

static inline __mmask16 tail_mask(int64_t left) {
    return left >= 16 ? (__mmask16)0xFFFF : (__mmask16)((1u << left) - 1u);
}

static inline __m512 v_exp_nonpositive(__m512 x) {
    x = _mm512_max_ps(x, _mm512_set1_ps(-87.0f));
    __m512 k = _mm512_roundscale_ps(_mm512_fmadd_ps(x, _mm512_set1_ps(1.44269504088896341f), _mm512_set1_ps(0.5f)),
                                    _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512 r = _mm512_fnmadd_ps(k, _mm512_set1_ps(0.693359375f), x);
    r = _mm512_fnmadd_ps(k, _mm512_set1_ps(-2.12194440e-4f), r);
    __m512 p = _mm512_set1_ps(1.9875691500e-4f);
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
    p = _mm512_add_ps(_mm512_fmadd_ps(_mm512_mul_ps(p, r), r, r), _mm512_set1_ps(1.0f));
    return _mm512_scalef_ps(p, k);
}

static inline __m512 v_elu1(__m512 z) {
    __m512 e = _mm512_sub_ps(v_exp_nonpositive(_mm512_min_ps(z, _mm512_setzero_ps())), _mm512_set1_ps(1.0f));
    __mmask16 keep = _mm512_cmp_ps_mask(z, _mm512_setzero_ps(), _CMP_NLE_UQ);  /* z > 0 or NaN */
    return _mm512_mask_blend_ps(keep, e, z);
}

static inline __m512 v_load_bf16(const uint16_t *p, __mmask16 m) {
    __m256i h = _mm256_maskz_loadu_epi16(m, p);
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
}

static inline void v_store_bf16(uint16_t *p, __m512 v, __mmask16 m) {
    __m512i u = _mm512_castps_si512(v);
    __m512i lsb = _mm512_and_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(1));
    __m512i rounded = _mm512_srli_epi32(_mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7FFF)), lsb), 16);
    __m512i nan = _mm512_or_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(0x40));
    __mmask16 is_nan = _mm512_cmp_epu32_mask(_mm512_and_si512(u, _mm512_set1_epi32(0x7FFFFFFF)),
                                             _mm512_set1_epi32(0x7F800000), _MM_CMPINT_NLE);
    _mm256_mask_storeu_epi16(p, m, _mm512_cvtepi32_epi16(_mm512_mask_blend_epi32(is_nan, rounded, nan)));
}
#endif

/* z (groups, rows, cols) <- elu(z + bias[group]), bias (groups, cols) fp32 */
void bias_elu_f32(float *z, const float *bias, int64_t groups, int64_t rows, int64_t cols) {
    for (int64_t g = 0; g < groups; ++g) {
        const float *b = bias + g * cols;
        for (int64_t r = 0; r < rows; ++r) {
            float *zr = z + (g * rows + r) * cols;
#ifdef R2R_AVX512
            for (int64_t c = 0; c < cols; c += 16) {
                __mmask16 m = tail_mask(cols - c);
                __m512 v = _mm512_add_ps(_mm512_maskz_loadu_ps(m, zr + c), _mm512_maskz_loadu_ps(m, b + c));
                _mm512_mask_storeu_ps(zr + c, m, v_elu1(v));
            }
#else
            for (int64_t c = 0; c < cols; ++c) zr[c] = elu1(zr[c] + b[c]);
#endif
        }
    }
}

/* the same for bf16 z (fp32 arithmetic, rounded once to bf16), in blocks of at most 1024 */
void bias_elu_bf16(uint16_t *z, const float *bias, int64_t groups, int64_t rows, int64_t cols) {
#ifndef R2R_AVX512
    float buf[1024];
#endif
    for (int64_t g = 0; g < groups; ++g) {
        const float *b = bias + g * cols;
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *zr = z + (g * rows + r) * cols;
#ifdef R2R_AVX512
            for (int64_t c = 0; c < cols; c += 16) {
                __mmask16 m = tail_mask(cols - c);
                __m512 v = _mm512_add_ps(v_load_bf16(zr + c, m), _mm512_maskz_loadu_ps(m, b + c));
                v_store_bf16(zr + c, v_elu1(v), m);
            }
#else
            for (int64_t start = 0; start < cols; start += 1024) {
                int64_t m = cols - start < 1024 ? cols - start : 1024;
                for (int64_t c = 0; c < m; ++c) buf[c] = bf16_to_f32(zr[start + c]) + b[start + c];
                for (int64_t c = 0; c < m; ++c) buf[c] = elu1(buf[c]);
                for (int64_t c = 0; c < m; ++c) zr[start + c] = f32_to_bf16(buf[c]);
            }
#endif
        }
    }
}

/* dtype casts of contiguous buffers (the bf16 weight copies and the bf16 weight gradients) */
void cast_f32_to_bf16(const float *src, uint16_t *dst, int64_t n) {
#ifdef R2R_AVX512
    for (int64_t i = 0; i < n; i += 16) {
        __mmask16 m = tail_mask(n - i);
        v_store_bf16(dst + i, _mm512_maskz_loadu_ps(m, src + i), m);
    }
#else
    for (int64_t i = 0; i < n; ++i) dst[i] = f32_to_bf16(src[i]);
#endif
}

void cast_bf16_to_f32(const uint16_t *src, float *dst, int64_t n) {
#ifdef R2R_AVX512
    for (int64_t i = 0; i < n; i += 16) {
        __mmask16 m = tail_mask(n - i);
        _mm512_mask_storeu_ps(dst + i, m, v_load_bf16(src + i, m));
    }
#else
    for (int64_t i = 0; i < n; ++i) dst[i] = bf16_to_f32(src[i]);
#endif
}

/* ELU backward from the saved output h, in place on the gradient g (groups, rows, cols):
 * g <- g * (h > 0 ? 1 : h + 1) (torch's elu_backward with is_result, alpha 1), and, where
 * bias_grad (groups, cols) is not NULL, bias_grad[group] = sum over rows of the new g (fp32,
 * of the values as stored). h's groups lie h_group_stride elements apart (rows contiguous), so
 * h may be the first rows of a longer tape. */
void elu_backward_f32(float *g, const float *h, int64_t h_group_stride, float *bias_grad,
                      int64_t groups, int64_t rows, int64_t cols) {
    for (int64_t k = 0; k < groups; ++k) {
        float *bg = bias_grad ? bias_grad + k * cols : 0;
        if (bg) for (int64_t c = 0; c < cols; ++c) bg[c] = 0.0f;
        for (int64_t r = 0; r < rows; ++r) {
            float *gr = g + (k * rows + r) * cols;
            const float *hr = h + k * h_group_stride + r * cols;
            for (int64_t c = 0; c < cols; ++c) gr[c] = hr[c] <= 0.0f ? gr[c] * (hr[c] + 1.0f) : gr[c];
            if (bg) for (int64_t c = 0; c < cols; ++c) bg[c] += gr[c];
        }
    }
}

void elu_backward_bf16(uint16_t *g, const uint16_t *h, int64_t h_group_stride, float *bias_grad,
                       int64_t groups, int64_t rows, int64_t cols) {
#ifndef R2R_AVX512
    float buf[1024];
#endif
    for (int64_t k = 0; k < groups; ++k) {
        float *bg = bias_grad ? bias_grad + k * cols : 0;
        if (bg) for (int64_t c = 0; c < cols; ++c) bg[c] = 0.0f;
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *gr = g + (k * rows + r) * cols;
            const uint16_t *hr = h + k * h_group_stride + r * cols;
#ifdef R2R_AVX512
            for (int64_t c = 0; c < cols; c += 16) {
                __mmask16 m = tail_mask(cols - c);
                __m512 hv = v_load_bf16(hr + c, m), gv = v_load_bf16(gr + c, m);
                __mmask16 neg = _mm512_cmp_ps_mask(hv, _mm512_setzero_ps(), _CMP_LE_OQ);
                gv = _mm512_mask_mul_ps(gv, neg, gv, _mm512_add_ps(hv, _mm512_set1_ps(1.0f)));
                v_store_bf16(gr + c, gv, m);
                if (bg) _mm512_mask_storeu_ps(bg + c, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, bg + c),
                                                                       v_load_bf16(gr + c, m)));
            }
#else
            for (int64_t start = 0; start < cols; start += 1024) {
                int64_t m = cols - start < 1024 ? cols - start : 1024;
                for (int64_t c = 0; c < m; ++c) {
                    float hv = bf16_to_f32(hr[start + c]), gv = bf16_to_f32(gr[start + c]);
                    buf[c] = hv <= 0.0f ? gv * (hv + 1.0f) : gv;
                }
                for (int64_t c = 0; c < m; ++c) gr[start + c] = f32_to_bf16(buf[c]);
                if (bg) for (int64_t c = 0; c < m; ++c) bg[start + c] += bf16_to_f32(gr[start + c]);
            }
#endif
        }
    }
}
