"""The cable robot's live 3-D view (viser): scene computation, viewer process, its supervisor and route."""

__all__: list[str] = []
