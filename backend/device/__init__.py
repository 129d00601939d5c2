"""Devices known to this backend, tracked by Zenoh liveliness."""
