/* Cortex-M firmware entry: the portable core on the MCU port, polled from the main loop. */
#include "fin_device.h"
#include "mcu_port.h"

int main(void);

static fin_device_t device; /* the whole controller state, statically allocated */

int main(void)
{
    fin_port_t port;
    fin_device_config_t cfg;
    mcu_port_init(&port);
    fin_device_config_default(&cfg);
    if (fin_device_init(&device, &cfg, &port) != FIN_OK)
        for (;;) mcu_port_idle();
    for (;;) {
        fin_device_poll(&device);
        fin_device_info_t info;
        fin_device_get_info(&device, &info);
        if (port.now_us(port.ctx) + 50u < info.next_due_us) mcu_port_idle(); /* SysTick or UART wakes us */
    }
}
