"""Camera models, one module each (the module's name with ``-`` for ``_`` is the model's name).

Shared by them: :func:`slowest_speed`, the u_cmin of (27).
"""

from __future__ import annotations

from vsmpc.models.spec import Camera


def slowest_speed(camera: Camera) -> float:
    """u_cmin = min(|u_cx⁻|, |u_cy⁻|, |u_cx⁺|, |u_cy⁺|) [m/s], eq. (27)."""
    return min(abs(v) for v in (*camera.velocity_min, *camera.velocity_max))
