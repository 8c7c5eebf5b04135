"""The HTTP edge: the FastAPI app, its REST routes and the operator WebSocket protocol."""

from server.api.app import create_app as create_app
