/*
 * Random numbers (core, liblk.a; header only): the one splitmix64 and the one
 * xoshiro256** of the project, so that every seeded stream (candidate starts, CMA-ES
 * samples, robustness trials, the run layer's step-size probe) comes from the same code.
 *
 * - splitmix64 (Steele, Lea and Flood; Vigna's reference constants): one 64-bit state,
 *   advanced by the golden-ratio increment 0x9E3779B97F4A7C15 and mixed. Cheap to seed
 *   from any integer, fine for short streams.
 * - xoshiro256** (Blackman and Vigna): four 64-bit words of state, seeded by four
 *   splitmix64 steps from one integer; the generator of CMA-ES.
 *
 * A stream is fixed by its seed: changing any of these functions changes every seeded
 * result (the CMA-ES reference counts, candidate lists, checkpoints), so they do not
 * change. The state is the caller's; nothing is global.
 *
 * Thread-safety: safe from any thread on distinct states.
 */
#ifndef LK_RNG_H
#define LK_RNG_H

#include <stdint.h>

/* Advance `state` by one splitmix64 step and return the mixed 64-bit output. */
static inline uint64_t lk_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* The top 53 bits of one splitmix64 step as a double, uniform in [0, 1). */
static inline double lk_splitmix64_unit(uint64_t *state)
{
    return (double)(lk_splitmix64(state) >> 11) * 0x1p-53;
}

/* Fill the xoshiro256** state `s` from `seed` (four splitmix64 steps). */
static inline void lk_xoshiro256_seed(uint64_t s[4], uint64_t seed)
{
    for (int i = 0; i < 4; i++)
        s[i] = lk_splitmix64(&seed);
}

static inline uint64_t lk__rotl64(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

/* One xoshiro256** step: the next 64-bit output, `s` advanced. */
static inline uint64_t lk_xoshiro256_next(uint64_t s[4])
{
    uint64_t r = lk__rotl64(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = lk__rotl64(s[3], 45);
    return r;
}

#endif
