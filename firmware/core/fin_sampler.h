/* Sampler: takes samples at the configured rate and packs them into SAMPLES blocks, counting dropped samples. */
#ifndef FIN_SAMPLER_H
#define FIN_SAMPLER_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_messages.h"
#include "fin_status.h"
#include "port.h"

#define FIN_SAMPLER_DEFAULT_RATE_HZ 1000u
#define FIN_SAMPLER_DEFAULT_BLOCK 40u
#define FIN_SAMPLER_ALL_CHANNELS FIN_CHANNEL_ALL /* every bit of the protocol's channel enum (fin_messages.h) */

typedef struct {
    fin_msg_t block;            /* the SAMPLES block being filled (block.as.samples.count samples so far) */
    uint64_t base_t_us;         /* time of sample base_index; sample i is at base + (i - base_index) * 1e6 / rate */
    uint32_t base_index;
    uint32_t next_index;        /* index (since boot) of the next sample */
    uint16_t rate_hz;
    uint8_t block_samples;
    uint16_t channels;          /* FIN_CHANNEL_* bits; unmeasured fields are sent as 0 */
    uint32_t dropped;           /* samples that could not be queued (output full) */
    uint32_t blocks;            /* blocks handed out as ready */
} fin_sampler_t;

/* Starts sampling at t0_us (first sample then) with index first_index. FIN_ERR_RANGE for limits outside
   FIN_LIMIT_CONFIGURE_*. */
fin_status_t fin_sampler_init(fin_sampler_t *s, uint16_t rate_hz, uint8_t block_samples, uint16_t channels,
                              uint64_t t0_us, uint32_t first_index);
/* Time of the next sample. */
fin_status_t fin_sampler_next_us(const fin_sampler_t *s, uint64_t *t_us);
/* Takes the sample due now from raw ADC counts and the commanded angles; when `stream`, appends it to the block
   and sets *ready when the block is full (send block, then fin_sampler_done). */
fin_status_t fin_sampler_take(fin_sampler_t *s, const uint16_t adc[FIN_PORT_ADC_CHANNELS], int16_t cmd_stroke_cdeg,
                              int16_t cmd_pitch_cdeg, uint16_t cycle, bool stream, bool *ready);
/* Clears the block after an attempt to send it; sent = false counts its samples as dropped. */
fin_status_t fin_sampler_done(fin_sampler_t *s, bool sent);

#endif /* FIN_SAMPLER_H */
