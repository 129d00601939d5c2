"""Device-node runtime: one process per device, simulated or real."""
