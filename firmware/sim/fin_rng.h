/* Seeded pseudo-random numbers for the plant (xoshiro256** seeded by splitmix64); no global state. */
#ifndef FIN_RNG_H
#define FIN_RNG_H

#include <stdint.h>

typedef struct {
    uint64_t s[4];
    double spare;        /* second Box-Muller deviate */
    int has_spare;
} fin_rng_t;

void fin_rng_seed(fin_rng_t *r, uint64_t seed);
uint64_t fin_rng_next(fin_rng_t *r);
double fin_rng_uniform(fin_rng_t *r);   /* [0, 1) */
double fin_rng_normal(fin_rng_t *r);    /* N(0, 1) */

#endif /* FIN_RNG_H */
