/* Compile-time check: the plant's ADC channels (FIN_ADC_*) are the port's (FIN_PORT_ADC_*) and the domain's. */
/* The simulated board fills the port's ADC array directly (fin_plant_read_adc is the host port's read_adc), so the
   two enums must agree index by index; both follow the domain's channel order (FIN_DOMAIN_ADC_*, generated from
   domain/channels.toml into core/generated/fin_domain.h). A mismatch stops every sim build here. Only the sim sees
   both headers: core/ compiles with core/, its generated/ dir and port/port.h alone. */
#include "fin_domain.h"
#include "fin_plant.h"
#include "port.h"

#define FIN_ADC_CHECK(ch)                                                                                      \
    _Static_assert((int)FIN_ADC_##ch == (int)FIN_PORT_ADC_##ch,                                                \
                   "FIN_ADC_" #ch " (sim/fin_plant.h) differs from FIN_PORT_ADC_" #ch " (port/port.h)");       \
    _Static_assert((int)FIN_ADC_##ch == FIN_DOMAIN_ADC_##ch,                                                   \
                   "FIN_ADC_" #ch " (sim/fin_plant.h) differs from FIN_DOMAIN_ADC_" #ch " (domain/channels.toml)");
FIN_DOMAIN_ADC_LIST(FIN_ADC_CHECK)
#undef FIN_ADC_CHECK

_Static_assert((int)FIN_ADC_CHANNELS == (int)FIN_PORT_ADC_CHANNELS,
               "FIN_ADC_CHANNELS (sim/fin_plant.h) differs from FIN_PORT_ADC_CHANNELS (port/port.h)");
_Static_assert((int)FIN_ADC_CHANNELS == FIN_DOMAIN_ADC_CHANNELS,
               "FIN_ADC_CHANNELS (sim/fin_plant.h) differs from FIN_DOMAIN_ADC_CHANNELS (domain/channels.toml)");
