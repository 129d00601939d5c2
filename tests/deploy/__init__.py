"""Deployment beyond one machine: the reverse proxy, routers, several backends."""
