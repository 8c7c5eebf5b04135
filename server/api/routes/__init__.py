"""One ``APIRouter`` per REST resource, assembled by ``server.api.app``."""
