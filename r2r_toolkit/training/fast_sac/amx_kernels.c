/* bf16 matmuls of the fast SAC's hidden layers on Intel AMX, with the layer's elementwise step fused in.
 *
 * torch's bf16 bmm reaches oneDNN's AMX kernel through ~20 us of per-call set-up on this kind of
 * machine (descriptors, attributes, allocations), about a third of a 256 x 256 x 256 product; these
 * kernels call the tile instructions directly and apply the step that follows the matmul while its
 * 32 x 32 block of fp32 accumulators is in L1:
 *
 *   amx_linear_elu        h = bf16(elu(bf16(x W) + b))            (a hidden layer's forward)
 *   amx_linear_t_elu_bwd  dz = bf16(bf16(g W^T) * elu'(h)),        (the input gradient of a layer
 *                         db += dz summed over rows in row order    and the ELU backward below it)
 *
 * Each result is rounded to bf16 where torch's bmm rounds it, and the accumulation over K runs in
 * 32-wide steps from k = 0 as oneDNN's does, so the outputs are bit for bit those of torch.bmm followed by
 * elu_kernel.c's bias_elu_bf16 / elu_backward_bf16 (tests/test_fast_sac.py checks it).
 *
 * The weights are read pre-packed in AMX's pair-interleaved ("VNNI") layout: amx_pack writes W's
 * (for x W) and W^T's (for g W^T) from the bf16 copy after every optimiser step. Shapes: rows a
 * multiple of 32, K and N multiples of 32 (kernels.py checks; other layers keep torch.bmm).
 * Compiled separately (-mamx-tile -mamx-bf16) and used only where amx_available() says so.
 */
#include <cpuid.h>
#include <immintrin.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "bf16.h"
#include "elu_avx512.h"
#ifndef R2R_HAVE_ELU16
#error "amx_kernels.c needs AVX-512 (every AMX CPU has it): built with -march=native on such a CPU"
#endif

#define ARCH_REQ_XCOMP_PERM 0x1023
#define XFEATURE_XTILEDATA 18

/* 1 where the CPU has AMX-TILE and AMX-BF16 and the kernel lets this process use the tile data */
int amx_available(void) {
    unsigned a, b, c, d;
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return 0;
    if (!((d >> 22) & 1u) || !((d >> 24) & 1u)) return 0;  /* AMX-BF16, AMX-TILE */
    return syscall(SYS_arch_prctl, ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) == 0;
}

typedef struct {
    uint8_t palette_id, start_row, reserved[14];
    uint16_t colsb[16];
    uint8_t rows[16];
} tilecfg_t;

/* tiles 0-3: a 2 x 2 block of 16 x 16 fp32 accumulators; 4-5: two 16 x 32 bf16 A tiles; 6-7: two
 * 16-pair x 16 bf16 B tiles */
static void tile_config(void) {
    tilecfg_t c;
    memset(&c, 0, sizeof c);
    c.palette_id = 1;
    for (int t = 0; t < 8; ++t) { c.colsb[t] = 64; c.rows[t] = 16; }
    _tile_loadconfig(&c);
}

/* acc (32 x 32 fp32, row stride 32) <- A[m0:m0+32, :K] (row stride lda) times the VNNI-packed B's
 * columns n0:n0+32 (B: K/2 pair rows of N columns) */
static inline void block_product(const uint16_t *A, int64_t lda, const uint16_t *Bv, int64_t N, int64_t K,
                                 int64_t n0, float *acc) {
    _tile_zero(0);
    _tile_zero(1);
    _tile_zero(2);
    _tile_zero(3);
    for (int64_t k = 0; k < K; k += 32) {
        _tile_loadd(4, A + k, lda * 2);
        _tile_loadd(5, A + 16 * lda + k, lda * 2);
        _tile_loadd(6, Bv + (k / 2) * N * 2 + n0 * 2, N * 4);
        _tile_loadd(7, Bv + (k / 2) * N * 2 + (n0 + 16) * 2, N * 4);
        _tile_dpbf16ps(0, 4, 6);
        _tile_dpbf16ps(1, 4, 7);
        _tile_dpbf16ps(2, 5, 6);
        _tile_dpbf16ps(3, 5, 7);
    }
    _tile_stored(0, acc, 128);
    _tile_stored(1, acc + 16, 128);
    _tile_stored(2, acc + 16 * 32, 128);
    _tile_stored(3, acc + 16 * 32 + 16, 128);
}

/* One output block's epilogue, row by row: the fused kernels below run rows of the previous block's
 * epilogue between the tile products of the next block, so the vector units and the tile unit work
 * at once (the AVX-512 work after a product is about twice the product's time). */
typedef struct {
    const float *acc;   /* 32 x 32 fp32 accumulators of the block */
    uint16_t *out;      /* its first output element; rows ldo apart */
    int64_t ldo;
    const float *bias;  /* elu forward: the block's 32 bias values */
    const uint16_t *h;  /* elu backward: the block's first h element; rows ldo apart */
    float *bias_grad;   /* elu backward: the block's 32 bias gradient sums, or NULL */
} block_t;

static inline void elu_rows(const block_t *blk, int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
        const float *a = blk->acc + r * 32;
        uint16_t *o = blk->out + r * blk->ldo;
        for (int c = 0; c < 32; c += 16) {  /* x W rounded to bf16 as torch.bmm's output, then bias + ELU */
            __m512 v = _mm512_add_ps(bf16x16_to_ps(ps_to_bf16x16(_mm512_load_ps(a + c))), _mm512_loadu_ps(blk->bias + c));
            _mm256_storeu_si256((__m256i *)(o + c), ps_to_bf16x16(elu16_ps(v)));
        }
    }
}

static inline void elu_backward_rows(const block_t *blk, int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
        const float *a = blk->acc + r * 32;
        const uint16_t *hr = blk->h + r * blk->ldo;
        uint16_t *o = blk->out + r * blk->ldo;
        for (int c = 0; c < 32; c += 16) {  /* g W^T rounded to bf16 as torch.bmm's, times elu'(h) */
            __m512 v = bf16x16_to_ps(ps_to_bf16x16(_mm512_load_ps(a + c)));
            __m512 hv = bf16x16_to_ps(_mm256_loadu_si256((const __m256i *)(hr + c)));
            __mmask16 neg = _mm512_cmp_ps_mask(hv, _mm512_setzero_ps(), _CMP_LE_OQ);
            __m256i ob = ps_to_bf16x16(_mm512_mask_mul_ps(v, neg, v, _mm512_add_ps(hv, _mm512_set1_ps(1.0f))));
            _mm256_storeu_si256((__m256i *)(o + c), ob);
            if (blk->bias_grad)
                _mm512_storeu_ps(blk->bias_grad + c, _mm512_add_ps(_mm512_loadu_ps(blk->bias_grad + c), bf16x16_to_ps(ob)));
        }
    }
}

/* Products of all 32 x 32 output blocks of C (M x N) = A (M x K, rows lda apart) B (packed, K/2 x N x 2),
 * block by block (m outer), each block's epilogue spread over the k steps of the next block's product
 * (and finished, in row order, before the next one's starts). set(j, m, n, acc, &blk) describes the
 * epilogue of block j. K a multiple of 32. */
#define PIPELINED_BLOCKS(M, N, K, A, lda, Bv, SET_BLOCK, ROWS)                                          \
    do {                                                                                                \
        float acc_[2][32 * 32] __attribute__((aligned(64)));                                            \
        block_t prev_ = {0}, cur_;                                                                      \
        int have_prev_ = 0, which_ = 0;                                                                 \
        int64_t steps_ = (K) / 32;                                                                      \
        int per_ = (int)((32 + steps_ - 1) / steps_);                                                   \
        for (int64_t m_ = 0; m_ < (M); m_ += 32) {                                                      \
            for (int64_t n_ = 0; n_ < (N); n_ += 32) {                                                  \
                _tile_zero(0); _tile_zero(1); _tile_zero(2); _tile_zero(3);                             \
                int done_ = 0;                                                                          \
                for (int64_t s_ = 0; s_ < steps_; ++s_) {                                               \
                    int64_t k_ = s_ * 32;                                                               \
                    _tile_loadd(4, (A) + m_ * (lda) + k_, (lda) * 2);                                   \
                    _tile_loadd(5, (A) + (m_ + 16) * (lda) + k_, (lda) * 2);                            \
                    _tile_loadd(6, (Bv) + (k_ / 2) * (N) * 2 + n_ * 2, (N) * 4);                        \
                    _tile_loadd(7, (Bv) + (k_ / 2) * (N) * 2 + (n_ + 16) * 2, (N) * 4);                 \
                    _tile_dpbf16ps(0, 4, 6); _tile_dpbf16ps(1, 4, 7);                                   \
                    _tile_dpbf16ps(2, 5, 6); _tile_dpbf16ps(3, 5, 7);                                   \
                    if (have_prev_ && done_ < 32) {                                                     \
                        int e_ = done_ + per_ < 32 ? done_ + per_ : 32;                                 \
                        ROWS(&prev_, done_, e_);                                                        \
                        done_ = e_;                                                                     \
                    }                                                                                   \
                }                                                                                       \
                if (have_prev_ && done_ < 32) ROWS(&prev_, done_, 32);                                  \
                float *a_ = acc_[which_];                                                               \
                _tile_stored(0, a_, 128); _tile_stored(1, a_ + 16, 128);                                \
                _tile_stored(2, a_ + 16 * 32, 128); _tile_stored(3, a_ + 16 * 32 + 16, 128);            \
                SET_BLOCK(m_, n_, a_, &cur_);                                                           \
                prev_ = cur_;                                                                           \
                have_prev_ = 1;                                                                         \
                which_ ^= 1;                                                                            \
            }                                                                                           \
        }                                                                                               \
        if (have_prev_) ROWS(&prev_, 0, 32);                                                            \
    } while (0)

/* out (G, R, N) <- bf16(elu(bf16(x W) + bias)): x (G, R, K) bf16 with contiguous rows, groups x_gs
 * apart (any K: a K that is not a multiple of 32 is staged zero-padded; nothing is written if that
 * buffer cannot be allocated);
 * wv (G, Kp/2, N, 2) W packed by amx_pack (Kp: K rounded up to 32); bias (G, N) fp32; R, N multiples of 32. */
void amx_linear_elu(const uint16_t *x, int64_t x_gs, const uint16_t *wv, const float *bias, int64_t G,
                    int64_t R, int64_t K, int64_t N, uint16_t *out) {
    int64_t Kp = (K + 31) / 32 * 32;
    uint16_t *stage = 0;
    if (K != Kp && !(stage = (uint16_t *)calloc((size_t)(R * Kp), sizeof(uint16_t)))) return;
    tile_config();
    for (int64_t g = 0; g < G; ++g) {
        const uint16_t *xg = x + g * x_gs, *wg = wv + g * Kp * N;
        const float *bg = bias + g * N;
        uint16_t *og = out + g * R * N;
        if (stage)  /* the narrow input layer: x zero-padded to Kp columns (the pad stays zero) */
            for (int64_t r = 0; r < R; ++r) memcpy(stage + r * Kp, xg + r * K, (size_t)K * sizeof(uint16_t));
        const uint16_t *a = stage ? stage : xg;
#define SET_FWD(m, n, ac, blk) \
        do { (blk)->acc = (ac); (blk)->out = og + (m) * N + (n); (blk)->ldo = N; (blk)->bias = bg + (n); } while (0)
        PIPELINED_BLOCKS(R, N, Kp, a, Kp, wg, SET_FWD, elu_rows);
#undef SET_FWD
    }
    _tile_release();
    free(stage);
}

/* out (G, R, K) <- bf16(bf16(g W^T) * (h > 0 ? 1 : h + 1)), and where bias_grad (G, K) is not NULL
 * bias_grad = sum over rows (in row order, fp32) of the bf16 out. g (G, R, N) bf16 contiguous;
 * wtv (G, N/2, K, 2) W^T packed by amx_pack; h (G, R, K) bf16, rows contiguous, groups h_gs apart. */
void amx_linear_t_elu_bwd(const uint16_t *g, const uint16_t *wtv, const uint16_t *h, int64_t h_gs,
                          float *bias_grad, int64_t G, int64_t R, int64_t N, int64_t K, uint16_t *out) {
    tile_config();
    for (int64_t q = 0; q < G; ++q) {
        const uint16_t *gq = g + q * R * N, *wq = wtv + q * N * K, *hq = h + q * h_gs;
        float *bq = bias_grad ? bias_grad + q * K : 0;
        uint16_t *oq = out + q * R * K;
        if (bq) memset(bq, 0, (size_t)K * sizeof(float));
#define SET_BWD(m, n, a, blk)                                                                           \
        do { (blk)->acc = (a); (blk)->out = oq + (m) * K + (n); (blk)->ldo = K; (blk)->h = hq + (m) * K + (n); \
             (blk)->bias_grad = bq ? bq + (n) : 0; } while (0)
        PIPELINED_BLOCKS(R, K, N, gq, N, wq, SET_BWD, elu_backward_rows);
#undef SET_BWD
    }
    _tile_release();
}

/* 16 x 16 transpose of 32-bit values: dst[i * ld_dst + j] = src[j * ld_src + i] */
static inline void transpose16x16_u32(const uint32_t *src, int64_t ld_src, uint32_t *dst, int64_t ld_dst) {
    __m512i r[16], t[16];
    for (int i = 0; i < 16; ++i) r[i] = _mm512_loadu_si512((const void *)(src + i * ld_src));
    for (int i = 0; i < 16; i += 2) {
        t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
        t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
    }
    for (int i = 0; i < 16; i += 4) {
        r[i] = _mm512_unpacklo_epi64(t[i], t[i + 2]);
        r[i + 1] = _mm512_unpackhi_epi64(t[i], t[i + 2]);
        r[i + 2] = _mm512_unpacklo_epi64(t[i + 1], t[i + 3]);
        r[i + 3] = _mm512_unpackhi_epi64(t[i + 1], t[i + 3]);
    }
    /* r[4b + q] now holds, in each 128-bit lane L, rows 4b..4b+3 of column 4L + q */
    for (int i = 0; i < 16; i += 8)
        for (int q = 0; q < 4; ++q) {
            t[i + q] = _mm512_shuffle_i32x4(r[i + q], r[i + 4 + q], 0x88);      /* lanes 0, 2 | 0, 2 */
            t[i + 4 + q] = _mm512_shuffle_i32x4(r[i + q], r[i + 4 + q], 0xDD);  /* lanes 1, 3 | 1, 3 */
        }
    for (int q = 0; q < 4; ++q) {
        __m512i a0 = _mm512_shuffle_i32x4(t[q], t[8 + q], 0x88), a1 = _mm512_shuffle_i32x4(t[q], t[8 + q], 0xDD);
        __m512i b0 = _mm512_shuffle_i32x4(t[4 + q], t[12 + q], 0x88), b1 = _mm512_shuffle_i32x4(t[4 + q], t[12 + q], 0xDD);
        _mm512_storeu_si512((void *)(dst + (q + 0) * ld_dst), a0);
        _mm512_storeu_si512((void *)(dst + (q + 8) * ld_dst), a1);
        _mm512_storeu_si512((void *)(dst + (q + 4) * ld_dst), b0);
        _mm512_storeu_si512((void *)(dst + (q + 12) * ld_dst), b1);
    }
}

/* From w (G, K, N) bf16 (contiguous), with Kp and Np: K and N rounded up to 32 and the padding zero:
 *   wv  (G, Kp/2, Np, 2), wv[g][p][n][t] = w[g][2p + t][n]   (W for x W), and
 *   wtv (G, Np/2, Kp, 2), wtv[g][p][j][t] = w[g][j][2p + t]  (W^T for g W^T);
 * either may be NULL. Vectorised where K and N are multiples of 32 (the hidden layers). */
void amx_pack(const uint16_t *w, int64_t G, int64_t K, int64_t N, uint16_t *wv, uint16_t *wtv) {
    const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8,
                                        39, 7, 38, 6, 37, 5, 36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
    const __m512i hi = _mm512_set_epi16(63, 31, 62, 30, 61, 29, 60, 28, 59, 27, 58, 26, 57, 25, 56, 24,
                                        55, 23, 54, 22, 53, 21, 52, 20, 51, 19, 50, 18, 49, 17, 48, 16);
    int64_t Kp = (K + 31) / 32 * 32, Np = (N + 31) / 32 * 32;
    for (int64_t g = 0; g < G; ++g) {
        const uint16_t *wg = w + g * K * N;
        if (wv && N == Np) {
            uint16_t *o = wv + g * Kp * N;
            for (int64_t p = 0; p < Kp / 2; ++p) {
                uint16_t *op = o + p * N * 2;
                for (int64_t n = 0; n < N; n += 32) {
                    __m512i a = 2 * p < K ? _mm512_loadu_si512((const void *)(wg + 2 * p * N + n)) : _mm512_setzero_si512();
                    __m512i b = 2 * p + 1 < K ? _mm512_loadu_si512((const void *)(wg + (2 * p + 1) * N + n))
                                              : _mm512_setzero_si512();
                    _mm512_storeu_si512((void *)(op + 2 * n), _mm512_permutex2var_epi16(a, lo, b));
                    _mm512_storeu_si512((void *)(op + 2 * n + 32), _mm512_permutex2var_epi16(a, hi, b));
                }
            }
        } else if (wv) {  /* a narrow output layer: plainly */
            uint16_t *o = wv + g * Kp * Np;
            for (int64_t k = 0; k < Kp; ++k)
                for (int64_t n = 0; n < Np; ++n) o[((k / 2) * Np + n) * 2 + (k & 1)] = k < K && n < N ? wg[k * N + n] : 0;
        }
        if (wtv && K == Kp && N == Np) {  /* a transpose of 32-bit pairs: (K, N/2) -> (N/2, K) */
            const uint32_t *src = (const uint32_t *)wg;
            uint32_t *dst = (uint32_t *)(wtv + g * K * N);
            int64_t P = N / 2;
            for (int64_t j0 = 0; j0 < K; j0 += 16)
                for (int64_t p0 = 0; p0 < P; p0 += 16) transpose16x16_u32(src + j0 * P + p0, P, dst + p0 * K + j0, K);
        } else if (wtv) {  /* a narrow input layer: plainly */
            uint16_t *o = wtv + g * Kp * Np;
            for (int64_t n = 0; n < Np; ++n)
                for (int64_t j = 0; j < Kp; ++j) o[((n / 2) * Kp + j) * 2 + (n & 1)] = j < K && n < N ? wg[j * N + n] : 0;
        }
    }
}

/* out (G, R, N) fp32 <- bf16(x W + b) (torch.baddbmm's bf16 result: one rounding of the sum) as fp32:
 * an output layer. x (G, R, K) bf16, K a multiple of 32, rows contiguous, groups x_gs apart; wv packed
 * by amx_pack (Np: N rounded up to 32); b (G, N) bf16; R a multiple of 32. */
void amx_linear_out(const uint16_t *x, int64_t x_gs, const uint16_t *wv, const uint16_t *b, int64_t G, int64_t R,
                    int64_t K, int64_t N, float *out) {
    float acc[32 * 32] __attribute__((aligned(64)));
    int64_t Np = (N + 31) / 32 * 32;
    tile_config();
    for (int64_t g = 0; g < G; ++g) {
        const uint16_t *xg = x + g * x_gs, *wg = wv + g * K * Np, *bg = b + g * N;
        for (int64_t m = 0; m < R; m += 32)
            for (int64_t n = 0; n < Np; n += 32) {
                block_product(xg + m * K, K, wg, Np, K, n, acc);
                int64_t w = N - n < 32 ? N - n : 32;
                for (int r = 0; r < 32; ++r) {
                    float *o = out + (g * R + m + r) * N + n;
                    for (int64_t c = 0; c < w; ++c) o[c] = bf(to_bf(acc[r * 32 + c] + bf(bg[n + c])));
                }
            }
    }
    _tile_release();
}

/* out (G, R, K) bf16 <- bf16(g W^T) (torch.bmm's): the input gradient of a first layer. g (G, R, N) bf16
 * contiguous, N and R multiples of 32; wtv W^T packed by amx_pack (Kp: K rounded up to 32). */
void amx_linear_t(const uint16_t *g, const uint16_t *wtv, int64_t G, int64_t R, int64_t N, int64_t K, uint16_t *out) {
    float acc[32 * 32] __attribute__((aligned(64)));
    int64_t Kp = (K + 31) / 32 * 32;
    tile_config();
    for (int64_t q = 0; q < G; ++q) {
        const uint16_t *gq = g + q * R * N, *wq = wtv + q * N * Kp;
        for (int64_t m = 0; m < R; m += 32)
            for (int64_t n = 0; n < Kp; n += 32) {
                block_product(gq + m * N, N, wq, Kp, N, n, acc);
                int64_t w = K - n < 32 ? K - n : 32;
                for (int r = 0; r < 32; ++r) {
                    uint16_t *o = out + (q * R + m + r) * K + n;
                    for (int64_t c = 0; c < w; ++c) o[c] = to_bf(acc[r * 32 + c]);
                }
            }
    }
    _tile_release();
}

/* rows r, r + 1 of x (R, K) interleaved: out (R/2, K, 2); K a multiple of 32, R even */
static void interleave_rows(const uint16_t *x, int64_t R, int64_t K, uint16_t *out) {
    const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8,
                                        39, 7, 38, 6, 37, 5, 36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
    const __m512i hi = _mm512_set_epi16(63, 31, 62, 30, 61, 29, 60, 28, 59, 27, 58, 26, 57, 25, 56, 24,
                                        55, 23, 54, 22, 53, 21, 52, 20, 51, 19, 50, 18, 49, 17, 48, 16);
    for (int64_t p = 0; p < R / 2; ++p) {
        const uint16_t *r0 = x + 2 * p * K, *r1 = r0 + K;
        uint16_t *op = out + p * K * 2;
        for (int64_t n = 0; n < K; n += 32) {
            __m512i a = _mm512_loadu_si512((const void *)(r0 + n)), b = _mm512_loadu_si512((const void *)(r1 + n));
            _mm512_storeu_si512((void *)(op + 2 * n), _mm512_permutex2var_epi16(a, lo, b));
            _mm512_storeu_si512((void *)(op + 2 * n + 32), _mm512_permutex2var_epi16(a, hi, b));
        }
    }
}

/* The weight gradient out (G, K, N) bf16 <- bf16(x^T g) (rounded as torch.bmm's bf16 output):
 * x (G, R, K) bf16 with contiguous rows, groups x_gs apart (any K); g (G, R, N) bf16 contiguous;
 * R and N multiples of 32. scratch: bf16, at least Kp R + R N + R Kp values (Kp: K rounded up to 32)
 * for x^T, g packed by row pairs, and a staging copy. */
void amx_weight_grad(const uint16_t *x, int64_t x_gs, const uint16_t *g, int64_t G, int64_t R, int64_t K,
                     int64_t N, uint16_t *scratch, uint16_t *out) {
    float acc[32 * 32] __attribute__((aligned(64)));
    int64_t Kp = (K + 31) / 32 * 32;
    uint16_t *xt = scratch, *gv = scratch + Kp * R, *tmp = gv + R * N;
    for (int64_t q = 0; q < G; ++q) {
        const uint16_t *xq = x + q * x_gs;
        if (K % 32 == 0) {  /* x^T: rows interleaved in pairs, then the 32-bit pairs transposed */
            interleave_rows(xq, R, K, tmp);
            for (int64_t p0 = 0; p0 < R / 2; p0 += 16)
                for (int64_t j0 = 0; j0 < K; j0 += 16)
                    transpose16x16_u32((const uint32_t *)tmp + p0 * K + j0, K, (uint32_t *)xt + j0 * (R / 2) + p0, R / 2);
        } else {  /* a narrow input layer: plainly, zero rows up to Kp */
            for (int64_t k = 0; k < Kp; ++k)
                for (int64_t r = 0; r < R; ++r) xt[k * R + r] = k < K ? xq[r * K + k] : 0;
        }
        interleave_rows(g + q * R * N, R, N, gv);
        tile_config();
        for (int64_t m = 0; m < Kp; m += 32) {
            for (int64_t n = 0; n < N; n += 32) {
                block_product(xt + m * R, R, gv, N, R, n, acc);
                for (int r = 0; r < 32 && m + r < K; ++r) {
                    uint16_t *o = out + (q * K + m + r) * N + n;
                    _mm256_storeu_si256((__m256i *)o, ps_to_bf16x16(_mm512_load_ps(acc + r * 32)));
                    _mm256_storeu_si256((__m256i *)(o + 16), ps_to_bf16x16(_mm512_load_ps(acc + r * 32 + 16)));
                }
            }
        }
        _tile_release();
    }
}
