/* bf16 <-> fp32 for one value, shared by the fast SAC's C sources: bf16 is the top half of an
 * fp32; rounding to bf16 is round-to-nearest-even on the bits with NaN kept quiet, as torch's. */
#ifndef R2R_BF16_H
#define R2R_BF16_H
#include <stdint.h>
#include <string.h>

static inline float bf(uint16_t h) {
    uint32_t u = (uint32_t)h << 16;
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint16_t to_bf(float f) {
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
    return (uint16_t)(((u & 0x7FFFFFFFu) > 0x7F800000u) ? ((u >> 16) | 0x40u) : rounded);
}
#endif
