# @package _global_
# The safety campaign (`vsrun campaign`): seeded random obstacle passes on a preset's scene, every pass run
# with each controller. Every key, its type and its default: vsrun/campaign/params.py:CampaignParams (and
# vsrun/campaign/passes.py:GeneratorParams for campaign.generator.*; schema `campaign_schema`); override a key with
# `vsrun campaign campaign.generator.speed_mps=[0.2,0.5]`. See docs/campaign.md.
defaults:
  - /campaign_schema
  - _self_
