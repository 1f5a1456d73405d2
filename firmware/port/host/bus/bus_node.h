/* One simulated fin node on fin-bus: the real core + its own plant, on a CAN port, paced in lockstep. */
#ifndef BUS_NODE_H
#define BUS_NODE_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_can_link.h"
#include "fin_device.h"
#include "fin_plant.h"
#include "host_truth.h"

#define BUS_RXQ 8192u    /* host frames queued for a node, released to its core in lockstep */
#define BUS_TXQ 2048u    /* frames a node has sent that the bus has not yet put on the wire */
#define BUS_TX_ROOM 160u /* a node advances time only with room for a full classic SAMPLES block (114 frames) */

typedef enum { NODE_RUN, NODE_PRE, NODE_HORIZON } bus_phase_t;

typedef struct {
    uint8_t id;
    char material[48];
    uint64_t t_us;
    fin_plant_t plant;
    fin_material_t mat;
    fin_device_t dev;
    fin_can_link_t link;
    host_truth_t truth;
    fin_port_can_frame_t rxq[BUS_RXQ];
    uint32_t rx_head, rx_len, rx_released, rx_scanned; /* released/scanned count from rx_head */
    uint32_t rx_overflow;
    fin_port_can_frame_t txq[BUS_TXQ];
    uint32_t tx_head, tx_len;
    bus_phase_t phase;
    bool lockstep, had_session;
    int credit, window_opt, grace_ms;
    uint32_t blocks_seen, hb_seen;
    int64_t wait_since_ms;       /* wall clock (ms) when the current wait for a frame began; -1 not waiting */
    double speed;                /* sim s per wall s; 0 as fast as lockstep allows (real time when free running) */
    bool paced;
    int64_t pace_wall_us;
    uint64_t pace_t_us;
} bus_node_t;

/* Loads the material, builds the device on the node's CAN link (FD segments when fd). 0 or -1 (message printed). */
int bus_node_init(bus_node_t *n, uint8_t id, const char *materials_dir, const char *material, uint64_t seed,
                  bool fd, double speed, int grace_ms, int window_blocks);
/* A host frame for this node (or broadcast); false when its queue is full (the frame is lost, and counted). */
bool bus_node_deliver(bus_node_t *n, const fin_port_can_frame_t *f);
/* Runs the node as far as it can without waiting, at most max_steps time steps. now_ms: wall clock.
   Returns whether anything happened. */
bool bus_node_run(bus_node_t *n, int max_steps, int64_t now_ms);
/* The node's oldest unsent frame (NULL if none) and its removal. */
const fin_port_can_frame_t *bus_node_tx_peek(const bus_node_t *n);
void bus_node_tx_pop(bus_node_t *n);

#endif /* BUS_NODE_H */
