"""Test session set-up: a fresh numba cache for the core (see mc/core/models.py, drop_stale_caches)."""

from mc.core.models import drop_stale_caches

drop_stale_caches()
