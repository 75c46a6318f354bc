/* Fused in-place bias + ELU (alpha 1) for the fast SAC's manual engine.
 *
 * One pass over a layer's output instead of eager PyTorch's bias copy / cast / clamp / exp /
 * subtract / maximum / cast: each element is read once, computed in fp32 and written once. The loops are plain C
 * that the compiler vectorises (-O3 -march=native).
 *
 * exp is Cephes' expf (range reduction by ln 2 split in two, degree-5 polynomial, relative
 * error ~1e-7 on the reduced range), evaluated only for z <= 0 where ELU needs it:
 *   elu(z) = z for z > 0, exp(z) - 1 otherwise (as the eager kernel computes it).
 * bf16 <-> fp32: bf16.h. Built and loaded by kernels.py.
 */
#include <stdint.h>
#include <string.h>
#include <math.h>

#include "bf16.h"
#include "elu_avx512.h"  /* the same ELU on 16 lanes where AVX-512 is there (R2R_HAVE_ELU16) */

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

/* z (groups, rows, cols) <- elu(z + bias[group]), bias (groups, cols) fp32 */
void bias_elu_f32(float *z, const float *bias, int64_t groups, int64_t rows, int64_t cols) {
    for (int64_t g = 0; g < groups; ++g) {
        const float *b = bias + g * cols;
        for (int64_t r = 0; r < rows; ++r) {
            float *zr = z + (g * rows + r) * cols;
#ifdef R2R_HAVE_ELU16
            for (int64_t c = 0; c < cols; c += 16) bias_elu16_f32(zr + c, b + c, (int)(cols - c < 16 ? cols - c : 16));
#else
            for (int64_t c = 0; c < cols; ++c) zr[c] = elu1(zr[c] + b[c]);
#endif
        }
    }
}

/* the same for bf16 z (fp32 arithmetic, rounded once to bf16), in blocks of at most 1024 */
void bias_elu_bf16(uint16_t *z, const float *bias, int64_t groups, int64_t rows, int64_t cols) {
#ifdef R2R_HAVE_ELU16
    for (int64_t g = 0; g < groups; ++g)
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *zr = z + (g * rows + r) * cols;
            for (int64_t c = 0; c < cols; c += 16)
                bias_elu16_bf16(zr + c, bias + g * cols + c, (int)(cols - c < 16 ? cols - c : 16));
        }
    return;
#endif
    float buf[1024];
    for (int64_t g = 0; g < groups; ++g) {
        const float *b = bias + g * cols;
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *zr = z + (g * rows + r) * cols;
            for (int64_t start = 0; start < cols; start += 1024) {
                int64_t m = cols - start < 1024 ? cols - start : 1024;
                for (int64_t c = 0; c < m; ++c) buf[c] = bf(zr[start + c]) + b[start + c];
                for (int64_t c = 0; c < m; ++c) buf[c] = elu1(buf[c]);
                for (int64_t c = 0; c < m; ++c) zr[start + c] = to_bf(buf[c]);
            }
        }
    }
}

/* dtype casts of contiguous buffers (the bf16 weight copies and the bf16 weight gradients) */
void cast_f32_to_bf16(const float *src, uint16_t *dst, int64_t n) {
    for (int64_t i = 0; i < n; ++i) dst[i] = to_bf(src[i]);
}

void cast_bf16_to_f32(const uint16_t *src, float *dst, int64_t n) {
    for (int64_t i = 0; i < n; ++i) dst[i] = bf(src[i]);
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
#ifdef R2R_HAVE_ELU16
    for (int64_t k = 0; k < groups; ++k) {
        float *bg = bias_grad ? bias_grad + k * cols : 0;
        if (bg) for (int64_t c = 0; c < cols; ++c) bg[c] = 0.0f;
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *gr = g + (k * rows + r) * cols;
            const uint16_t *hr = h + k * h_group_stride + r * cols;
            for (int64_t c = 0; c < cols; c += 16) {
                __mmask16 m = (__mmask16)(cols - c >= 16 ? 0xFFFF : (1u << (cols - c)) - 1u);
                __m512 gv = bf16x16_to_ps(_mm256_maskz_loadu_epi16(m, gr + c));
                __m512 hv = bf16x16_to_ps(_mm256_maskz_loadu_epi16(m, hr + c));
                __mmask16 neg = _mm512_cmp_ps_mask(hv, _mm512_setzero_ps(), _CMP_LE_OQ);
                __m256i ob = ps_to_bf16x16(_mm512_mask_mul_ps(gv, neg, gv, _mm512_add_ps(hv, _mm512_set1_ps(1.0f))));
                _mm256_mask_storeu_epi16(gr + c, m, ob);
                if (bg) _mm512_mask_storeu_ps(bg + c, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, bg + c), bf16x16_to_ps(ob)));
            }
        }
    }
    return;
#endif
    float buf[1024];
    for (int64_t k = 0; k < groups; ++k) {
        float *bg = bias_grad ? bias_grad + k * cols : 0;
        if (bg) for (int64_t c = 0; c < cols; ++c) bg[c] = 0.0f;
        for (int64_t r = 0; r < rows; ++r) {
            uint16_t *gr = g + (k * rows + r) * cols;
            const uint16_t *hr = h + k * h_group_stride + r * cols;
            for (int64_t start = 0; start < cols; start += 1024) {
                int64_t m = cols - start < 1024 ? cols - start : 1024;
                for (int64_t c = 0; c < m; ++c) {
                    float hv = bf(hr[start + c]), gv = bf(gr[start + c]);
                    buf[c] = hv <= 0.0f ? gv * (hv + 1.0f) : gv;
                }
                for (int64_t c = 0; c < m; ++c) gr[start + c] = to_bf(buf[c]);
                if (bg) for (int64_t c = 0; c < m; ++c) bg[start + c] += bf(gr[start + c]);
            }
        }
    }
}
