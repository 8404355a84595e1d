"""The HTTP service: ``app.create_app`` builds the FastAPI app, ``server.serve`` runs it (docs/http.md)."""
