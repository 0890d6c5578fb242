"""The campaign's settings (vsrun/campaign/params.py) and the generator ranges they hold."""

import pytest

from vsrun.campaign.params import CAMPAIGN_PRESETS, CampaignParams
from vsrun.campaign.passes import GeneratorParams
from vsrun.errors import ConfigError


def test_defaults_are_case1_with_every_controller_of_the_paper_and_the_evade_reference():
    c = CampaignParams()
    assert (c.n, c.seed, c.preset, c.reference, c.sensing) == (100, 0, "case1", "evade", ("oracle",))
    assert c.controllers == ("paper", "ibvs", "abandon", "additive", "extended")
    assert c.generator == GeneratorParams() and "case1" in CAMPAIGN_PRESETS


@pytest.mark.parametrize(("make", "message"), [
    (lambda: CampaignParams(preset="case3"), r"campaign\.preset: unknown preset 'case3'"),
    (lambda: CampaignParams(worst=-1), r"campaign\.worst: must be >= 0"),
    (lambda: CampaignParams(sensing=("oracle", "sonar")), r"campaign\.sensing \(--sensing\): unknown sensing 'sonar'"),
    (lambda: GeneratorParams(speed_mps=(1.0,)), r"campaign\.generator\.speed_mps: needs \[low, high\], got \[1\.0\]"),
    (lambda: GeneratorParams(radius_m=(0.1, 0.05)), r"campaign\.generator\.radius_m: needs \[low, high\] with low"),
])
def test_bad_settings_name_their_key(make, message):
    with pytest.raises(ConfigError, match=message):
        make()
