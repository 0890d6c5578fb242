"""The safety campaign's settings (``conf/campaign/``), validated on construction."""

from __future__ import annotations

from dataclasses import dataclass, field

from vsrun.campaign.passes import GeneratorParams
from vsrun.errors import ConfigError
from vsrun.sensing.params import SENSING_KINDS

__all__ = ["CAMPAIGN_PRESETS", "CampaignParams"]

CAMPAIGN_PRESETS = ("case1", "case2", "none")


@dataclass(frozen=True, slots=True)
class CampaignParams:
    """``n`` passes drawn from ``seed`` on the scene, start and goal of ``preset`` (``none``: the default
    episode), each run with every controller of ``controllers`` under each ``sensing``; ``reference`` runs first
    on every pass (where it breaks ρ2 the pass is unavoidable); the passes aim at the configurations of an
    obstacle-free run of ``dry_run_controller``; ``worst`` passes per controller are recorded again."""

    n: int = 100
    seed: int = 0
    preset: str = "case1"
    controllers: tuple[str, ...] = ("paper", "ibvs", "abandon", "additive", "extended")
    reference: str = "evade"
    dry_run_controller: str = "ibvs"
    worst: int = 2
    sensing: tuple[str, ...] = ("oracle",)
    generator: GeneratorParams = field(default_factory=GeneratorParams)

    def __post_init__(self) -> None:
        if self.preset not in CAMPAIGN_PRESETS:
            raise ConfigError(f"campaign.preset: unknown preset {self.preset!r} (valid: {', '.join(CAMPAIGN_PRESETS)})")
        if self.worst < 0:
            raise ConfigError(f"campaign.worst: must be >= 0, got {self.worst}")
        for s in self.sensing:
            if s not in SENSING_KINDS:
                raise ConfigError(f"campaign.sensing (--sensing): unknown sensing {s!r} "
                                  f"(valid: {', '.join(SENSING_KINDS)})")
