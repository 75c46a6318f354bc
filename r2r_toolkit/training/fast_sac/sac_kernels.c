/* Fused small steps of the fast SAC's manual engine (built with elu_kernel.c by kernels.py).
 *
 * Each function replaces a chain of small eager ops (5 to 30 ATen calls of a few microseconds
 * each, on a few hundred to a few thousand numbers) with one pass. Shapes: G groups (runs, or
 * critics 2 e + c), R batch rows, A action size, H hidden width. Unless a group stride is
 * passed, tensors are contiguous. "bf16" pointers hold bfloat16 bit patterns (uint16_t); a
 * flag says whether a buffer is bf16 or fp32. Arithmetic is fp32, sums in row order.
 */
#include <stdint.h>
#include <string.h>
#include <math.h>
#include <stdlib.h>

#include "bf16.h"

static inline float load(const void *p, int is_bf16, int64_t i) {
    return is_bf16 ? bf(((const uint16_t *)p)[i]) : ((const float *)p)[i];
}

static inline void store(void *p, int is_bf16, int64_t i, float v) {
    if (is_bf16) ((uint16_t *)p)[i] = to_bf(v);
    else ((float *)p)[i] = v;
}

#define LOG_STD_MIN (-20.0f)
#define LOG_STD_MAX 2.0f
#define HALF_LOG_2PI 0.91893853320467274178f
#define TANH_EPS 1e-6f

/* The tanh-squashed Gaussian head (SB3's): out (G, R, 2A) mean then raw log-std, rows 2A apart,
 * groups out_gs apart; eps (G, R, A), groups eps_gs apart. Writes action (G, R, A),
 * log_prob (G, R) and, where not NULL, std and in_range (G, R, A; 1 where the raw log-std is
 * inside the clamp) and lp_mean (G) = mean over rows of log_prob. */
void squashed_gaussian_fwd(const float *out, int64_t out_gs, const float *eps, int64_t eps_gs,
                           int64_t G, int64_t R, int64_t A, float *action, float *log_prob,
                           float *std_out, float *in_range, float *lp_mean) {
    for (int64_t g = 0; g < G; ++g) {
        double acc = 0.0;
        for (int64_t r = 0; r < R; ++r) {
            const float *o = out + g * out_gs + r * 2 * A;
            const float *e = eps + g * eps_gs + r * A;
            int64_t k = (g * R + r) * A;
            float gauss = 0.0f, squash = 0.0f;
            for (int64_t i = 0; i < A; ++i) {
                float raw = o[A + i];
                float ls = raw < LOG_STD_MIN ? LOG_STD_MIN : (raw > LOG_STD_MAX ? LOG_STD_MAX : raw);
                float s = expf(ls);
                float a = tanhf(o[i] + s * e[i]);
                action[k + i] = a;
                gauss += -0.5f * e[i] * e[i] - ls - HALF_LOG_2PI;
                squash += logf(1.0f - a * a + TANH_EPS);
                if (std_out) std_out[k + i] = s;
                if (in_range) in_range[k + i] = (raw >= LOG_STD_MIN && raw <= LOG_STD_MAX) ? 1.0f : 0.0f;
            }
            float lp = gauss - squash;
            log_prob[g * R + r] = lp;
            acc += lp;
        }
        if (lp_mean) lp_mean[g] = (float)(acc / (double)R);
    }
}

/* Its backward: dL/d out (G, R, 2A) fp32 for dL/d action = sum over the two critics c of the
 * last A columns of g_x (2G, R, D) (bf16 or fp32: the critics' input gradient) and
 * dL/d log_prob = glp[g] (per group). */
void squashed_gaussian_bwd(const float *action, const float *std_, const float *eps, int64_t eps_gs,
                           const float *in_range, const void *g_x, int gx_bf16, int64_t D,
                           const float *glp, int64_t G, int64_t R, int64_t A, float *g_out) {
    for (int64_t g = 0; g < G; ++g) {
        for (int64_t r = 0; r < R; ++r) {
            int64_t k = (g * R + r) * A;
            const float *e = eps + g * eps_gs + r * A;
            int64_t x0 = ((2 * g) * R + r) * D + D - A, x1 = ((2 * g + 1) * R + r) * D + D - A;
            float *go = g_out + (g * R + r) * 2 * A;
            for (int64_t i = 0; i < A; ++i) {
                float a = action[k + i];
                float one_minus_a2 = 1.0f - a * a;
                float g_a = load(g_x, gx_bf16, x0 + i) + load(g_x, gx_bf16, x1 + i);
                float g_u = (g_a + glp[g] * (2.0f * a / (one_minus_a2 + TANH_EPS))) * one_minus_a2;
                go[i] = g_u;
                go[A + i] = (g_u * std_[k + i] * e[i] - glp[g]) * in_range[k + i];
            }
        }
    }
}

/* concat(obs, act) along features, written for both critics of each run: dst (2G, R, D + A)
 * (bf16 or fp32) from obs (G, R, D) and act (G, R, A), groups obs_gs and act_gs apart. */
void critic_input(const float *obs, int64_t obs_gs, const float *act, int64_t act_gs, int64_t G,
                  int64_t R, int64_t D, int64_t A, void *dst, int dst_bf16) {
    int64_t W = D + A;
    for (int64_t g = 0; g < G; ++g)
        for (int64_t r = 0; r < R; ++r) {
            const float *o = obs + g * obs_gs + r * D, *a = act + g * act_gs + r * A;
            for (int64_t c = 0; c < 2; ++c) {
                int64_t base = ((2 * g + c) * R + r) * W;
                for (int64_t i = 0; i < D; ++i) store(dst, dst_bf16, base + i, o[i]);
                for (int64_t i = 0; i < A; ++i) store(dst, dst_bf16, base + D + i, a[i]);
            }
        }
}

/* The actor's input: obs then next_obs stacked along rows, dst (G, 2R, D) (bf16 or fp32). */
void actor_input(const float *obs, const float *next_obs, int64_t G, int64_t R, int64_t D, void *dst,
                 int dst_bf16) {
    for (int64_t g = 0; g < G; ++g) {
        for (int64_t i = 0; i < R * D; ++i) store(dst, dst_bf16, g * 2 * R * D + i, obs[g * R * D + i]);
        for (int64_t i = 0; i < R * D; ++i) store(dst, dst_bf16, g * 2 * R * D + R * D + i, next_obs[g * R * D + i]);
    }
}

/* SAC target y = r + (1 - done) gamma (min_c Q'_c - alpha log pi(a'|s')): nq (2G, R) (G runs x 2
 * critics), nlp, reward, done (G, R), alpha (G) -> target (G, R). */
void sac_target(const float *nq, const float *nlp, const float *alpha, const float *reward,
                const float *done, float gamma, int64_t G, int64_t R, float *target) {
    for (int64_t g = 0; g < G; ++g)
        for (int64_t r = 0; r < R; ++r) {
            float q0 = nq[(2 * g) * R + r], q1 = nq[(2 * g + 1) * R + r];
            float m = q1 < q0 ? q1 : q0;
            float v = m - alpha[g] * nlp[g * R + r];
            target[g * R + r] = reward[g * R + r] + (1.0f - done[g * R + r]) * gamma * v;
        }
}

/* Critic loss 0.5 sum_c mean_r (q - y)^2 per run (loss (G)) and its gradient (q - y) / R per
 * critic and row, gq (2G, R); q (2G, R), target (G, R). */
void critic_loss_grad(const float *q, const float *target, int64_t G, int64_t R, float *loss, float *gq) {
    for (int64_t g = 0; g < G; ++g) {
        double total = 0.0;
        for (int64_t c = 0; c < 2; ++c) {
            double s = 0.0;
            for (int64_t r = 0; r < R; ++r) {
                float d = q[(2 * g + c) * R + r] - target[g * R + r];
                s += (double)d * d;
                gq[(2 * g + c) * R + r] = d / (float)R;
            }
            total += s / (double)R;
        }
        loss[g] = (float)(0.5 * total);
    }
}

/* Actor loss mean_r(alpha log_prob - min_c Q_c) per run (loss (G)) and its gradient with respect
 * to each critic's output, -1 / R shared equally among the critics at the minimum (amin's rule),
 * gq (2G, R); q (2G, R), log_prob (G, R), alpha (G). */
void actor_loss_grad(const float *q, const float *log_prob, const float *alpha, int64_t G, int64_t R,
                     float *loss, float *gq) {
    for (int64_t g = 0; g < G; ++g) {
        double s = 0.0;
        for (int64_t r = 0; r < R; ++r) {
            float q0 = q[(2 * g) * R + r], q1 = q[(2 * g + 1) * R + r];
            float m = q1 < q0 ? q1 : q0;
            s += (double)(alpha[g] * log_prob[g * R + r] - m);
            float t0 = q0 == m ? 1.0f : 0.0f, t1 = q1 == m ? 1.0f : 0.0f;
            float share = -1.0f / ((t0 + t1) * (float)R);
            gq[(2 * g) * R + r] = t0 * share;
            gq[(2 * g + 1) * R + r] = t1 * share;
        }
        loss[g] = (float)(s / (double)R);
    }
}

/* A narrow output layer (N <= 16 outputs: the critics' 1, the actor's 2A): out (G, R, N) =
 * h (G, R, H) w (G, H, N) + b (G, N), h bf16 or fp32 (groups h_gs apart, rows contiguous), w, b,
 * out fp32. The dot products keep 16 partial sums (lane j sums the elements i = j mod 16), so
 * the compiler vectorises them without reassociating; the partial sums are added in a fixed order. */
static inline float dot16(const float *x, const float *w, int64_t n) {
    float acc[16] = {0};
    int64_t i = 0;
    for (; i + 16 <= n; i += 16)
        for (int j = 0; j < 16; ++j) acc[j] += x[i + j] * w[i + j];
    for (int j = 0; i < n; ++i, ++j) acc[j] += x[i] * w[i];
    for (int step = 8; step > 0; step /= 2)
        for (int j = 0; j < step; ++j) acc[j] += acc[j + step];
    return acc[0];
}

#define DENSE_MAX_N 16

/* row (H) of h as fp32: a pointer into h itself, or into buf after conversion */
static inline const float *row_f32(const void *h, int is_bf16, int64_t at, int64_t H, float *buf) {
    if (!is_bf16) return (const float *)h + at;
    const uint16_t *hb = (const uint16_t *)h + at;
    for (int64_t i = 0; i < H; ++i) buf[i] = bf(hb[i]);
    return buf;
}

/* returns 0, or -1 where N > DENSE_MAX_N or the scratch memory cannot be had */
int dense_forward(const void *h, int h_bf16, int64_t h_gs, const float *w, const float *b, int64_t G, int64_t R,
                  int64_t H, int64_t N, float *out) {
    float *wt = N <= DENSE_MAX_N ? malloc(sizeof(float) * (size_t)((N + 1) * H)) : 0;
    if (!wt) return -1;
    float *buf = wt + N * H;
    for (int64_t g = 0; g < G; ++g) {
        const float *wg = w + g * H * N;
        for (int64_t n = 0; n < N; ++n)
            for (int64_t i = 0; i < H; ++i) wt[n * H + i] = wg[i * N + n];
        for (int64_t r = 0; r < R; ++r) {
            const float *x = row_f32(h, h_bf16, g * h_gs + r * H, H, buf);
            for (int64_t n = 0; n < N; ++n) out[(g * R + r) * N + n] = dot16(x, wt + n * H, H) + b[g * N + n];
        }
    }
    free(wt);
    return 0;
}

/* Backward of that layer and the ELU before it, from dL/d out = go (G, R, N) fp32:
 * g_z (G, R, H) = (go w^T) * elu'(h) in h's dtype (elu' = 1 where h > 0, h + 1 elsewhere), and
 * where gw is not NULL: gw (G, H, N) = h^T go, gb (G, N) = sum_r go, gb_hidden (G, H) = sum_r g_z
 * (of the values as stored). Returns 0, or -1 where N > DENSE_MAX_N or no scratch memory. */
int dense_elu_backward(const void *h, int is_bf16, int64_t h_gs, const float *w, const float *go, int64_t G,
                       int64_t R, int64_t H, int64_t N, void *g_z, float *gw, float *gb, float *gb_hidden) {
    float *wt = N <= DENSE_MAX_N ? malloc(sizeof(float) * (size_t)((2 * N + 2) * H)) : 0;
    if (!wt) return -1;
    float *gwt = wt + N * H, *buf = gwt + N * H, *v = buf + H;
    for (int64_t g = 0; g < G; ++g) {
        const float *wg = w + g * H * N;
        for (int64_t n = 0; n < N; ++n)
            for (int64_t i = 0; i < H; ++i) wt[n * H + i] = wg[i * N + n], gwt[n * H + i] = 0.0f;
        float *gbh = gw ? gb_hidden + g * H : 0;
        if (gw) {
            for (int64_t i = 0; i < H; ++i) gbh[i] = 0.0f;
            for (int64_t n = 0; n < N; ++n) gb[g * N + n] = 0.0f;
        }
        for (int64_t r = 0; r < R; ++r) {
            const float *hr = row_f32(h, is_bf16, g * h_gs + r * H, H, buf);
            const float *d = go + (g * R + r) * N;
            for (int64_t i = 0; i < H; ++i) v[i] = 0.0f;
            for (int64_t n = 0; n < N; ++n)
                for (int64_t i = 0; i < H; ++i) v[i] += d[n] * wt[n * H + i];
            for (int64_t i = 0; i < H; ++i) v[i] = hr[i] <= 0.0f ? v[i] * (hr[i] + 1.0f) : v[i];
            int64_t zb = (g * R + r) * H;
            if (is_bf16) {
                uint16_t *zr = (uint16_t *)g_z + zb;
                for (int64_t i = 0; i < H; ++i) zr[i] = to_bf(v[i]);
                if (gw) for (int64_t i = 0; i < H; ++i) gbh[i] += bf(zr[i]);
            } else {
                float *zr = (float *)g_z + zb;
                for (int64_t i = 0; i < H; ++i) zr[i] = v[i];
                if (gw) for (int64_t i = 0; i < H; ++i) gbh[i] += v[i];
            }
            if (gw) {
                for (int64_t n = 0; n < N; ++n) {
                    for (int64_t i = 0; i < H; ++i) gwt[n * H + i] += hr[i] * d[n];
                    gb[g * N + n] += d[n];
                }
            }
        }
        if (gw)
            for (int64_t n = 0; n < N; ++n)
                for (int64_t i = 0; i < H; ++i) gw[g * H * N + i * N + n] = gwt[n * H + i];
    }
    free(wt);
    return 0;
}

/* Polyak update of the target parameters and, where dst_bf16 is not NULL, their bf16 copy in
 * the same pass: t <- (1 - tau) t + tau src, rounded as torch (t * (1 - tau), then one fma with tau src;
 * the compiler's own contraction would round tau src instead, 1 ulp off in a quarter of the values). */
__attribute__((optimize("fp-contract=off")))  /* torch's roundings: t * (1 - tau) rounded, then one fma */
void polyak_cast(float *t, const float *src, float tau, uint16_t *dst_bf16, int64_t n) {
    float keep = 1.0f - tau;
    for (int64_t i = 0; i < n; ++i) {
        float v = fmaf(tau, src[i], t[i] * keep);
        t[i] = v;
        if (dst_bf16) dst_bf16[i] = to_bf(v);
    }
}

/* One Adam step (torch.optim.Adam's arithmetic: no weight decay, no amsgrad) of n_tensors
 * parameter tensors, and, where copy[k] is not NULL, tensor k's bf16 copy in the same pass:
 *   m <- m + (1 - beta1) (g - m);  v <- beta2 v + (1 - beta2) g^2;
 *   p <- p - step_size m / (sqrt(v) / bc2_sqrt + eps),
 * step_size = lr / (1 - beta1^t), bc2_sqrt = sqrt(1 - beta2^t), c1 = 1 - beta1 and c2 = 1 - beta2
 * computed by the caller in double and rounded once (as torch: 1.0f - (float)0.999 is 1.3e-5 off).
 * grad[k] is bf16 where grad_bf16[k], else fp32. torch's fused CPU Adam runs each tensor in vectors of
 * `vec` (8) values and the last numel % vec one by one, where its compiled code rounds v differently,
 * v <- fma(beta2, v, (1 - beta2) g g); this does the same, so both give the same bits everywhere.
 * Where target (and target[k]) is not NULL, the
 * Polyak step of tensor k's target follows in the same pass, as polyak_cast computes it from the new
 * p: t <- fma(tau, p, t (1 - tau)), and its bf16 copy where target_copy[k] is not NULL. */
#define ADAM_ELEMENT(G, V)                                                                     \
    do {                                                                                       \
        float g = (G), mi = fmaf(c1, g - m[i], m[i]), vi = (V);                                \
        float pi = p[i] - step_size * mi / (sqrtf(vi) / bc2_sqrt + eps);                       \
        m[i] = mi; v[i] = vi; p[i] = pi;                                                       \
        if (cp) cp[i] = to_bf(pi);                                                             \
    } while (0)
#define V_BODY fmaf(c2 * g, g, v[i] * beta2)
#define V_TAIL fmaf(beta2, v[i], (c2 * g) * g)

__attribute__((optimize("fp-contract=off")))  /* torch's roundings, bit for bit: its fmas, no others */
void adam_step(int64_t n_tensors, float *const *param, const void *const *grad, const int32_t *grad_bf16,
               float *const *exp_avg, float *const *exp_avg_sq, uint16_t *const *copy, const int64_t *numel,
               float c1, float beta2, float c2, float step_size, float bc2_sqrt, float eps,
               float *const *target, uint16_t *const *target_copy, float tau, int64_t vec) {
    float keep = 1.0f - tau;
    for (int64_t k = 0; k < n_tensors; ++k) {
        float *p = param[k], *m = exp_avg[k], *v = exp_avg_sq[k];
        uint16_t *cp = copy[k];
        int64_t n = numel[k], body = vec > 1 ? n - n % vec : n, i;
        if (grad_bf16[k]) {  /* one loop per gradient dtype and part, so each vectorises */
            const uint16_t *g16 = (const uint16_t *)grad[k];
            for (i = 0; i < body; ++i) ADAM_ELEMENT(bf(g16[i]), V_BODY);
            for (; i < n; ++i) ADAM_ELEMENT(bf(g16[i]), V_TAIL);
        } else {
            const float *g32 = (const float *)grad[k];
            for (i = 0; i < body; ++i) ADAM_ELEMENT(g32[i], V_BODY);
            for (; i < n; ++i) ADAM_ELEMENT(g32[i], V_TAIL);
        }
        float *tg = target ? target[k] : 0;
        if (tg) {  /* the Polyak step on the new p while it is in cache, rounded as polyak_cast */
            uint16_t *tc = target_copy ? target_copy[k] : 0;
            for (i = 0; i < n; ++i) {
                float ti = fmaf(tau, p[i], tg[i] * keep);
                tg[i] = ti;
                if (tc) tc[i] = to_bf(ti);
            }
        }
    }
}
#undef V_BODY
#undef V_TAIL
#undef ADAM_ELEMENT
