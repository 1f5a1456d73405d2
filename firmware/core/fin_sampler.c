/* Sampler: takes samples at the configured rate and packs them into SAMPLES blocks, counting dropped samples. */
#include "fin_sampler.h"

#include <stddef.h>
#include <string.h>

static uint64_t sample_time(const fin_sampler_t *s, uint32_t index)
{
    uint64_t k = (uint64_t)(index - s->base_index);
    return s->base_t_us + (k * 1000000u) / s->rate_hz;
}

fin_status_t fin_sampler_init(fin_sampler_t *s, uint16_t rate_hz, uint8_t block_samples, uint16_t channels,
                              uint64_t t0_us, uint32_t first_index)
{
    if (s == NULL) return FIN_ERR_ARG;
    if (rate_hz < FIN_LIMIT_CONFIGURE_SAMPLE_RATE_HZ_MIN || rate_hz > FIN_LIMIT_CONFIGURE_SAMPLE_RATE_HZ_MAX ||
        block_samples < FIN_LIMIT_CONFIGURE_BLOCK_SAMPLES_MIN || block_samples > FIN_LIMIT_CONFIGURE_BLOCK_SAMPLES_MAX)
        return FIN_ERR_RANGE;
    uint32_t dropped = s->dropped, blocks = s->blocks;
    memset(s, 0, sizeof *s);
    s->dropped = dropped;
    s->blocks = blocks;
    s->block.type = FIN_MSG_SAMPLES;
    s->base_t_us = t0_us;
    s->base_index = first_index;
    s->next_index = first_index;
    s->rate_hz = rate_hz;
    s->block_samples = block_samples;
    s->channels = channels;
    s->block.as.samples.period_us = (uint32_t)((1000000u + rate_hz / 2u) / rate_hz);
    return FIN_OK;
}

fin_status_t fin_sampler_next_us(const fin_sampler_t *s, uint64_t *t_us)
{
    if (s == NULL || t_us == NULL || s->rate_hz == 0) return FIN_ERR_ARG;
    *t_us = sample_time(s, s->next_index);
    return FIN_OK;
}

static uint16_t channel(const fin_sampler_t *s, unsigned bit, uint16_t value)
{
    return (s->channels & bit) ? value : 0u;
}

fin_status_t fin_sampler_take(fin_sampler_t *s, const uint16_t adc[FIN_PORT_ADC_CHANNELS], int16_t cmd_stroke_cdeg,
                              int16_t cmd_pitch_cdeg, uint16_t cycle, bool stream, bool *ready)
{
    if (s == NULL || adc == NULL || ready == NULL || s->rate_hz == 0) return FIN_ERR_ARG;
    *ready = false;
    uint32_t index = s->next_index++;
    if (!stream) return FIN_OK;
    fin_msg_samples_t *b = &s->block.as.samples;
    if (b->count == 0) {
        b->first_index = index;
        b->t0_us = sample_time(s, index);
    }
    fin_sample_t *x = &b->samples[b->count++];
    x->stroke_pot = channel(s, FIN_CHANNEL_STROKE_POT, adc[FIN_PORT_ADC_STROKE_POT]);
    x->pitch_pot = channel(s, FIN_CHANNEL_PITCH_POT, adc[FIN_PORT_ADC_PITCH_POT]);
    x->load_x = channel(s, FIN_CHANNEL_LOAD_X, adc[FIN_PORT_ADC_LOAD_X]);
    x->load_y = channel(s, FIN_CHANNEL_LOAD_Y, adc[FIN_PORT_ADC_LOAD_Y]);
    x->load_z = channel(s, FIN_CHANNEL_LOAD_Z, adc[FIN_PORT_ADC_LOAD_Z]);
    x->stroke_current = channel(s, FIN_CHANNEL_STROKE_CURRENT, adc[FIN_PORT_ADC_STROKE_CURRENT]);
    x->pitch_current = channel(s, FIN_CHANNEL_PITCH_CURRENT, adc[FIN_PORT_ADC_PITCH_CURRENT]);
    x->supply = channel(s, FIN_CHANNEL_SUPPLY, adc[FIN_PORT_ADC_SUPPLY]);
    x->cmd_stroke = cmd_stroke_cdeg;
    x->cmd_pitch = cmd_pitch_cdeg;
    x->cycle = cycle;
    if (b->count >= s->block_samples) {
        *ready = true;
        s->blocks++;
    }
    return FIN_OK;
}

fin_status_t fin_sampler_done(fin_sampler_t *s, bool sent)
{
    if (s == NULL) return FIN_ERR_ARG;
    if (!sent) s->dropped += s->block.as.samples.count;
    s->block.as.samples.count = 0;
    return FIN_OK;
}
