/* Cortex-M firmware entry: the portable core on the MCU port, polled from the main loop. */
#include <string.h>

#include "fin_device.h"
#include "mcu_fault.h"
#include "mcu_fault_event.h"
#include "mcu_port.h"

int main(void);

static fin_device_t device; /* the whole controller state, statically allocated */
static fin_port_t g_port;

/* A CPU fault: actuators off first, then the protocol's EVENT FAULT; the CPU then waits (no hardware watchdog yet). */
static void on_fault(const mcu_fault_t *f)
{
    (void)f;
    mcu_port_safe();
    mcu_fault_event_send(&device, g_port.now_us(g_port.ctx));
}

int main(void)
{
    fin_device_config_t cfg;
    mcu_fault_enable();
    mcu_port_init(&g_port);
    mcu_fault_set_hook(on_fault);
    fin_device_config_default(&cfg);
#ifdef FIN_BUILD_ID
    strncpy(cfg.build_id, FIN_BUILD_ID, sizeof cfg.build_id - 1);
#endif
    if (fin_device_init(&device, &cfg, &g_port) != FIN_OK)
        for (;;) mcu_port_idle();
    for (;;) {
        fin_device_poll(&device);
        mcu_port_service(); /* TX drained by polling TXE as well as by its interrupt */
        fin_device_info_t info;
        fin_device_get_info(&device, &info);
        if (g_port.now_us(g_port.ctx) + 50u < info.next_due_us) mcu_port_idle(); /* SysTick or UART wakes us */
    }
}
