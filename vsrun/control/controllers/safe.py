"""``safe``: vsrun's extension of eq. (24) (anticipation, pivot repulsion, posture and joint-limit terms)."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.paper import PaperController


@register
class SafeController(PaperController):
    name = "safe"
