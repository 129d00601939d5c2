"""Deployment beyond one machine: the nodes' certificates (``rehab certs``), the
Zenoh routers with mutual TLS and access control (``rehab router``), the reverse
proxy in front of a site's backends."""
